"""The stage that trains the calibrated model `inon predict` serves."""

from __future__ import annotations

from pathlib import Path
from typing import TypedDict

from inon.choices import LabelSource
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.keys import dataset_stamp
from inon.experiments.engine.spec import ATTENTION_ROW
from inon.experiments.engine.stages import Setting, Stage, attention_inputs, document_stage
from inon.experiments.training.predictor import train_predictor
from inon.records import KeptModelJSON


class CalibrationDocument(TypedDict):
    """calibration.json: the run's meta and each relation's kept, calibrated model."""

    experiment: str
    meta: dict[str, object]
    relations: dict[str, KeptModelJSON]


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

    def calibrated() -> CalibrationDocument:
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
        return CalibrationDocument(
            experiment="calibration",
            meta=setting.ctx.metadata() | {"model": str(model)},
            relations=summary.to_json()["relations"],
        )

    inputs = setting.trials_inputs(trials, labels)
    if row_label == ATTENTION_ROW.label:
        inputs |= attention_inputs()
    if joint_with is not None:
        inputs |= {"joint_with": dataset_stamp(joint_with)}
    return document_stage(
        "calibration",
        setting,
        inputs,
        calibrated,
        title=f"training the calibrated {row_label} model for `inon predict` (seed 1)",
        skipped="calibrated model: already done",
    )
