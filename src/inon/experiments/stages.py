"""Stages of a run, driven by one loop: resume, skip, timing and progress in one place.

A `Stage` names its output (a results JSON), the inputs that key it, and how it runs. The loop
skips a stage whose output was written for the same key (an interrupted or repeated run picks
up where it stopped), runs the stages it needs first when it does run, times it and logs it.
`inon reproduce` runs the whole list; the `inon experiment` commands run the stages they need.

Stages are taken from an iterable one at a time, so a generator can key a stage on what the
stages before it made (the simulated trial dataset, say).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

from inon._io import write_json
from inon.choices import RELATIONS, LabelSource, Relation
from inon.data.readings import DEFAULT_ON_READING, ON_READINGS
from inon.experiments.config import TrainConfig
from inon.experiments.context import ExperimentContext
from inon.experiments.egocentric import (
    EGO_TABLE_ROWS,
    run_egocentric_experiment,
    train_predictor,
    write_egocentric_results,
)
from inon.experiments.keys import dataset_stamp, stage_key
from inon.experiments.learning_curve import DEFAULT_SIZES, run_learning_curve
from inon.experiments.objectdata_jobs import run_allpairs_table, run_robot_no_ego_table
from inon.experiments.pretraining import pretrained_ready
from inon.experiments.results import TITLES, write_results
from inon.experiments.spec import ATTENTION_ROW, Row, attention_training
from inon.parallel import ExecutorConfig
from inon.records import Record

Say = Callable[[str], None]
Progress = Callable[[str], None]


def finished(path: Path, key: str) -> bool:
    """True when `path` is a results file written by the same stage settings."""
    try:
        return json.loads(path.read_text())["meta"].get("stage_key") == key
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False


@dataclass(frozen=True)
class Stage:
    name: str  # in the log
    run: Callable[[str], object]  # does the work; gets the key to stamp into its output's meta
    output: Path | None = None  # done when this results file holds the same stage_key
    inputs: Any = None  # JSON-able: what the output depends on (a change re-runs the stage)
    title: str = ""  # said when it runs ("": the stage speaks for itself)
    skipped: str = ""  # said when it is skipped
    ready: Callable[[], bool] | None = None  # what else "done" needs (e.g. checkpoints)
    needs: tuple[Stage, ...] = ()  # run just before this stage, and only when it runs

    @property
    def key(self) -> str:
        return stage_key(self.name, self.inputs)

    def done(self) -> bool:
        if self.output is None and self.ready is None:
            return False
        if self.output is not None and not finished(self.output, self.key):
            return False
        return self.ready is None or self.ready()


@dataclass
class StageLog:
    done: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)


def run_stages(
    stages: Iterable[Stage], say: Say, log: StageLog | None = None, *, resume: bool = True
) -> StageLog:
    """Run each stage in order, skipping (with `resume`) those already done; one line per
    stage run, when it is done, with its time."""
    log = log if log is not None else StageLog()
    for stage in stages:
        if resume and stage.done():
            log.skipped.append(stage.name)
            say(stage.skipped or f"{stage.name}: already done")
            continue
        run_stages(stage.needs, say, log, resume=resume)
        start = time.perf_counter()
        stage.run(stage.key)
        seconds = log.seconds[stage.name] = time.perf_counter() - start
        log.done.append(stage.name)
        say(f"{stage.title or stage.name}: {seconds:.1f} s")
    return log


def attention_inputs() -> dict[str, Any]:
    """What a stage that trains M_att depends on beyond the table's training: M_att's own
    settings per relation (a change to them re-runs the stage)."""
    return {"attention_training": {r: attention_training(r) for r in RELATIONS}}


def base_inputs(ctx: ExperimentContext, config: TrainConfig) -> dict[str, Any]:
    """What every experiment's output depends on: the data, the encoders, the training."""
    return ctx.metadata() | {"train_config": config.as_dict()}


@dataclass(frozen=True)
class Setting:
    """What every experiment stage shares: the data and embeddings, the training settings,
    the results folder (its pretrained/ holds the All Pairs pretraining) and where the jobs
    run."""

    ctx: ExperimentContext
    config: TrainConfig
    out: Path
    workers: int | ExecutorConfig = 1

    @property
    def pretrained(self) -> Path:
        return self.out / "pretrained"

    def inputs(self) -> dict[str, Any]:
        return base_inputs(self.ctx, self.config)

    def trials_inputs(self, trials: Path, labels: LabelSource) -> dict[str, Any]:
        """What the trial experiments depend on: `inputs`, the dataset's content, the labels."""
        return self.inputs() | {"trials": dataset_stamp(trials), "labels": labels}


def _results_stage(
    name: str,
    setting: Setting,
    inputs: dict[str, Any],
    records: Callable[[], list[Record]],
    *,
    title: str,
    skipped: str,
) -> Stage:
    """A table whose `records` are written as OUT/<name>.json and .md."""

    def run(key: str) -> None:
        start = time.perf_counter()
        made = records()
        meta = inputs | {"stage_key": key, "seconds": time.perf_counter() - start}
        write_results(setting.out, name, made, meta, TITLES[name])

    path = setting.out / f"{name}.json"
    return Stage(name, run, path, inputs, title=title, skipped=skipped)


def _document_stage(
    name: str,
    setting: Setting,
    inputs: dict[str, Any],
    document: Callable[[], dict[str, Any]],
    *,
    title: str,
    skipped: str,
    needs: tuple[Stage, ...] = (),
) -> Stage:
    """A stage whose output is the results document `document` makes, its meta stamped with
    the stage key, written as OUT/<name>.json."""
    path = setting.out / f"{name}.json"

    def run(key: str) -> None:
        made = document()
        made["meta"]["stage_key"] = key
        write_json(path, made)

    return Stage(name, run, path, inputs, title=title, skipped=skipped, needs=needs)


def allpairs_stage(setting: Setting, on_row: Progress | None = None) -> Stage:
    """Table A1, which also saves the All Pairs pretraining (OUT/pretrained): done when its
    results and the pretraining checkpoints are there for the same settings."""
    ctx, config, pretrained = setting.ctx, setting.config, setting.pretrained
    stage = _results_stage(
        "allpairs",
        setting,
        setting.inputs(),
        partial(run_allpairs_table, ctx, config, pretrained, setting.workers, on_row),
        title="Table A1 (All Pairs) and the All Pairs pretraining",
        skipped="Table A1 (All Pairs): already done",
    )
    return replace(stage, ready=lambda: pretrained_ready(ctx, config, pretrained))


def robot_no_ego_stage(
    setting: Setting, on_row: Progress | None = None, on_readings: Sequence[str] = ON_READINGS
) -> Stage:
    """Table A2's rows without egocentric input, on the robot's labels (ON under each of
    `on_readings`, side by side)."""
    table = partial(
        run_robot_no_ego_table,
        setting.ctx,
        setting.config,
        setting.pretrained,
        setting.workers,
        on_row,
        on_readings,
    )
    return _results_stage(
        "robotpairs_no_ego",
        setting,
        setting.inputs() | {"on_readings": list(on_readings)},
        table,
        title="Table A2 without egocentric input (Robot Pairs, robot labels)",
        skipped="Table A2 without egocentric input: already done",
    )


def robot_ego_stage(
    setting: Setting,
    trials: Path,
    labels: LabelSource,
    *,
    rows: Sequence[Row] = EGO_TABLE_ROWS,
    on_reading: str = DEFAULT_ON_READING,
    on_trial: Progress | None = None,
    on_row: Progress | None = None,
    train_accuracy: bool = False,
    joint_with: Path | None = None,
) -> Stage:
    """Table II and Table A2 (`rows`) from the RGB-D trials of `trials` (the robot's ON labels
    under `on_reading` when `labels` is "robot"; with `train_accuracy`, the egocentric rows
    evaluated on train too; with `joint_with`, they train on that set's train trials too)."""
    inputs = setting.trials_inputs(trials, labels) | {"rows": [row.label for row in rows]}
    if any(row.detector == ATTENTION_ROW.detector for row in rows):
        inputs |= attention_inputs()
    if on_reading != DEFAULT_ON_READING or train_accuracy:
        inputs |= {"on_reading": on_reading, "train_accuracy": train_accuracy}
    if joint_with is not None:
        inputs |= {"joint_with": dataset_stamp(joint_with)}
    experiment = partial(
        run_egocentric_experiment,
        trials,
        ctx=setting.ctx,
        config=setting.config,
        pretrained_dir=setting.pretrained,
        workers=setting.workers,
        labels=labels,
        on_reading=on_reading,
        rows=rows,
        on_trial=on_trial,
        on_done=on_row,
        train_accuracy=train_accuracy,
        joint_with=joint_with,
    )

    def run(key: str) -> None:
        made = experiment()
        write_egocentric_results(setting.out, replace(made, meta=made.meta | {"stage_key": key}))

    return Stage(
        "robotpairs_ego",
        run,
        setting.out / "robotpairs_ego.json",
        inputs,
        title=f"Table II and Table A2 from the RGB-D trials of {trials} ({labels} labels)",
        skipped="Table II and Table A2 from the RGB-D trials: already done",
    )


def calibration_stage(
    setting: Setting,
    trials: Path,
    labels: LabelSource,
    row_label: str,
    joint_with: Path | None = None,
) -> Stage:
    """The calibrated model of row `row_label` (seed 1) for `inon predict` (OUT/model); with
    `joint_with`, trained on that set's train trials too."""
    model = setting.out / "model"

    def calibrated() -> dict[str, Any]:
        summary = train_predictor(
            trials,
            model,
            ctx=setting.ctx,
            row_label=row_label,
            config=TrainConfig(seeds=(1,), epochs=setting.config.epochs),
            pretrained_dir=setting.pretrained,
            labels=labels,
            joint_with=joint_with,
        )
        return {
            "experiment": "calibration",
            "meta": setting.ctx.metadata() | {"model": str(model)},
            "relations": summary.to_json()["relations"],
        }

    inputs = setting.trials_inputs(trials, labels)
    if row_label == ATTENTION_ROW.label:
        inputs |= attention_inputs()
    if joint_with is not None:
        inputs |= {"joint_with": dataset_stamp(joint_with)}
    return _document_stage(
        "calibration",
        setting,
        inputs,
        calibrated,
        title=f"training the calibrated {row_label} model for `inon predict` (seed 1)",
        skipped="calibrated model: already done",
    )


@dataclass(frozen=True)
class CurveOptions:
    """How the learning curve pretrains and fine-tunes (`run_learning_curve`'s options);
    the defaults are `inon reproduce`'s."""

    sizes: tuple[int, ...] = DEFAULT_SIZES
    pretrain_labels: LabelSource = "trials"
    finetune_labels: LabelSource = "robot"
    on_reading: str = DEFAULT_ON_READING
    pretrain_pairs: str = "robot"
    relations: tuple[Relation, ...] = RELATIONS
    seeds_per_run: int | None = None  # None: every seed in one stacked run
    joint: bool = False  # also train on the pretraining set and the fine-tuning pairs together
    row: str = "Ego"  # the model: 'Ego' (M_ego) or 'Ego att' (M_att)


def learning_curve_stage(
    setting: Setting,
    simulated: Path,
    trials: Path,
    options: CurveOptions = CurveOptions(),
    *,
    needs: tuple[Stage, ...] = (),
    on_step: Progress | None = None,
) -> Stage:
    """M_ego pretrained on `simulated` (the pretraining set), fine-tuned on n pairs of the
    user's `trials` for each n of `options.sizes` (`needs`: the stages that make the
    pretraining set, run only when the curve is)."""
    inputs = setting.trials_inputs(trials, options.finetune_labels)
    if options != CurveOptions():
        # `inon reproduce`'s curve keeps its key; another curve is keyed on how it differs.
        # (An M_ego curve's key does not name its row: it keeps the key it had before rows.)
        named = {k: v for k, v in asdict(options).items() if k != "row" or v != "Ego"}
        inputs |= {"pretrain": str(simulated), "options": named}
    curve = partial(
        run_learning_curve,
        simulated,
        trials,
        ctx=setting.ctx,
        config=setting.config,
        on_step=on_step,
        parts=setting.out / "learning_curve.parts",
        **asdict(options),
    )
    return _document_stage(
        "learning_curve",
        setting,
        inputs,
        lambda: curve().to_json(),  # written by the stage, which stamps its key
        title=f"learning curve: {options.row} pretrained on {simulated}, fine-tuned on {trials}",
        skipped="learning curve: already done",
        needs=needs,
    )
