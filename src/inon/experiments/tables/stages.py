"""The stages of the paper's tables: Table A1 (with the All Pairs pretraining), Table A2
without egocentric input, and Table II with Table A2 from RGB-D trials."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path

from inon.choices import LabelSource
from inon.data.readings import DEFAULT_ON_READING, ON_READINGS
from inon.experiments.engine.keys import dataset_stamp
from inon.experiments.engine.pretraining import pretrained_ready
from inon.experiments.engine.spec import ATTENTION_ROW, Row
from inon.experiments.engine.stages import Progress, Setting, Stage, attention_inputs, results_stage
from inon.experiments.tables.egocentric import (
    EGO_TABLE_ROWS,
    run_egocentric_experiment,
    write_egocentric_results,
)
from inon.experiments.tables.objectdata_jobs import run_allpairs_table, run_robot_no_ego_table


def allpairs_stage(setting: Setting, on_row: Progress | None = None) -> Stage:
    """Table A1, which also saves the All Pairs pretraining (OUT/pretrained): done when its
    results and the pretraining checkpoints are there for the same settings."""
    ctx, config, pretrained = setting.ctx, setting.config, setting.pretrained
    stage = results_stage(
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
    return results_stage(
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
