"""Fine-tuning a saved detector on a lab's own trials (`inon experiment train-model
--finetune-from MODEL`): its egocentric models start from MODEL's weights instead of a random
initialisation and train under the honest protocol (the epoch chosen on the dataset's dev
fold). Before training, MODEL as loaded is scored on the dataset's dev and test folds (the
"before" figures); the fine-tuned models' figures on the same folds are the "after" ones,
beside each fold's majority class.

A MODEL whose row or architecture differs from the row being trained is refused with one
error naming its folder.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypedDict

import torch

from inon.choices import EVAL_FOLDS, Fold, Relation
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.models import RowModel
from inon.experiments.engine.spec import Row
from inon.features.objects import ObjectEmbeddings
from inon.modelfolder import ModelFolder, load_model_folder
from inon.models.ego import EgoModel, ModelError
from inon.train.loop import Examples, group_accuracy

SHIPPED = "shipped"  # --finetune-from's name for the detector shipped with inon


def load_start(source: str | Path | None) -> ModelFolder:
    """The model folder to fine-tune from: a folder, or None / "shipped" for the detector
    shipped with inon; loaded and verified (`inon.modelfolder`)."""
    shipped = source is None or str(source) == SHIPPED
    try:
        return load_model_folder(None if shipped else Path(str(source)))
    except ModelError as error:
        raise ExperimentError(f"cannot fine-tune from it: {error}") from None


def start_row(row: Row) -> Row:
    """The row whose layers a fine-tune builds: a "pre" row's All Pairs layers come from the
    model fine-tuned, not from pretraining files."""
    return replace(row, pretrained=False) if row.pretrained else row


class FoldMajorityJSON(TypedDict):
    """A fold's majority class: its more common pair label and the accuracy of giving it."""

    answer: str
    accuracy: float


def fold_majority(examples: Examples) -> FoldMajorityJSON:
    """A fold's own majority class: its more common pair label (a tie is yes) and the
    accuracy of always giving it."""
    truth = examples.group_labels().float()
    share = float(truth.mean()) if len(truth) else 0.0
    answer = "yes" if share >= 0.5 else "no"
    return {"answer": answer, "accuracy": share if answer == "yes" else 1.0 - share}


@dataclass(frozen=True)
class Start:
    """The model fine-tuned from, checked against the row trained."""

    folder: ModelFolder
    source: str  # "shipped" or the folder as given

    @property
    def models(self) -> dict[str, EgoModel]:
        return self.folder.ego.models

    def check(self, row: Row, spec: RowModel, embeddings: ObjectEmbeddings) -> None:
        """Refuse (one error naming the folder) a model of another row or architecture, or
        whose object-data layers read other encoders' embeddings."""
        where = self.folder.path
        saved_row = self.folder.manifest.row
        if saved_row is not None and saved_row != row.label:
            raise ExperimentError(
                f"its row is {saved_row!r}, not --row {row.label!r}: fine-tune it with "
                f"--row {saved_row!r}, or train {row.label!r} without --finetune-from",
                where,
            )
        built = spec.build(0)
        wanted = getattr(built, "config", None)
        saved = self.folder.ego.config
        if not isinstance(built, EgoModel) or wanted != saved:
            raise ExperimentError(
                f"its architecture ({saved.detector} detector, object data "
                f"{saved.object_data}, {saved.vision_dim}/{saved.language_dim}-d) does not "
                f"match row {row.label!r}'s ({getattr(wanted, 'detector', '?')} detector, object "
                f"data {getattr(wanted, 'object_data', '?')}, {getattr(wanted, 'vision_dim', '?')}"
                f"/{getattr(wanted, 'language_dim', '?')}-d)",
                where,
            )
        if saved.object_data and self.folder.ego.encoders != embeddings.encoders:
            raise ExperimentError(
                f"its object layers read {self.folder.ego.encoders} embeddings, these "
                f"trials are embedded with {embeddings.encoders}: give the same encoders",
                where,
            )

    def spec_for(self, spec: RowModel, relation: Relation) -> RowModel:
        """The row's model for `relation` with every seed starting from the saved weights."""
        if relation not in self.models:
            raise ExperimentError(f"it holds no {relation.upper()} model", self.folder.path)
        state = {k: v.detach().clone() for k, v in self.models[relation].state_dict().items()}
        config = self.folder.ego.config

        def from_saved(seed: int) -> torch.nn.Module:
            del seed  # every seed starts from the same weights; its shuffling differs
            model = EgoModel(config)
            model.load_state_dict(state)
            return model

        return replace(spec, build=from_saved)

    def before(self, relation: Relation, by_fold: Mapping[Fold, Examples]) -> dict[str, float]:
        """The saved model as loaded, scored on the dev and test folds (pair accuracy, each
        pair's answer the majority vote of its trials')."""
        return {fold: group_accuracy(self.models[relation], by_fold[fold]) for fold in EVAL_FOLDS}

    def record(
        self,
        before: Mapping[str, Mapping[str, float]],
        after: Mapping[str, Mapping[str, Any]],
        majority: Mapping[str, Mapping[str, FoldMajorityJSON]],
        folds: Mapping[str, Any] | None,
    ) -> dict[str, object]:
        """What the training summary keeps of a fine-tune."""
        return {
            "from": self.source,
            "model": self.folder.name,
            "model_id": self.folder.manifest.id,
            "row": self.folder.manifest.row,
            "folds": dict(folds) if folds else "the paper's Robot Pairs",
            "protocol": "honest: the fine-tuned weights from the epoch with the best dev "
            "accuracy; before: the model as loaded; pair accuracy (majority vote of trials)",
            "before": {r: dict(v) for r, v in before.items()},
            "after": {r: dict(v) for r, v in after.items()},
            "majority_class": {r: dict(v) for r, v in majority.items()},
        }


def start_from(source: str | Path | None) -> Start:
    """`load_start`, named as the summary names it."""
    shipped = source is None or str(source) == SHIPPED
    return Start(load_start(source), SHIPPED if shipped else str(source))


def figure_lines(record: Mapping[str, Any]) -> list[str]:
    """The before and after figures, one line per relation and fold."""
    lines = [f"fine-tuned from {record['from']} ({record['model']}), folds: {record['folds']}"]
    for relation, before in record["before"].items():
        after = record["after"].get(relation, {})
        for fold in EVAL_FOLDS:
            majority = record["majority_class"][relation][fold]
            lines.append(
                f"{relation.upper():<3}{fold:<5} before {before[fold]:.3f}  after "
                f"{after[fold]:.3f}  (majority class {majority['accuracy']:.3f}, "
                f"{majority['answer']})"
            )
    return lines
