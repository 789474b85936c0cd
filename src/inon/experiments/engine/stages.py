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
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypedDict

from inon._io import write_json
from inon.choices import RELATIONS, LabelSource
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.keys import dataset_stamp, stage_key
from inon.experiments.engine.results_writer import TITLES, write_results
from inon.experiments.engine.spec import attention_training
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


def attention_inputs() -> dict[str, object]:
    """What a stage that trains M_att depends on beyond the table's training: M_att's own
    settings per relation (a change to them re-runs the stage)."""
    return {"attention_training": {r: attention_training(r) for r in RELATIONS}}


def base_inputs(ctx: ExperimentContext, config: TrainConfig) -> dict[str, object]:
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

    def inputs(self) -> dict[str, object]:
        return base_inputs(self.ctx, self.config)

    def trials_inputs(self, trials: Path, labels: LabelSource) -> dict[str, object]:
        """What the trial experiments depend on: `inputs`, the dataset's content, the labels."""
        return self.inputs() | {"trials": dataset_stamp(trials), "labels": labels}


def results_stage(
    name: str,
    setting: Setting,
    inputs: Mapping[str, object],
    records: Callable[[], list[Record]],
    *,
    title: str,
    skipped: str,
) -> Stage:
    """A table whose `records` are written as OUT/<name>.json and .md."""

    def run(key: str) -> None:
        start = time.perf_counter()
        made = records()
        meta = {**inputs, "stage_key": key, "seconds": time.perf_counter() - start}
        write_results(setting.out, name, made, meta, TITLES[name])

    path = setting.out / f"{name}.json"
    return Stage(name, run, path, inputs, title=title, skipped=skipped)


class StageDocument(TypedDict):
    """What a document stage writes: a results document with its meta (the stage stamps its
    key there) and what the experiment holds beside it."""

    meta: dict[str, object]


def document_stage(
    name: str,
    setting: Setting,
    inputs: Mapping[str, object],
    document: Callable[[], StageDocument],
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
