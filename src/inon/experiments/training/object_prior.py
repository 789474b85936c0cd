"""The object-data prior that `inon experiment train-model` saves beside the egocentric models:
M_obj (Table A2's rows without egocentric input) trained on the same train pairs with the same
labels, its epoch chosen on dev, temperature-scaled on dev. It answers with no scan at all.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from inon.choices import FOLDS, Relation
from inon.data.pairs import RobotPairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.models import row_model
from inon.experiments.engine.spec import ROBOT_NO_EGO_ROWS
from inon.experiments.tables.objectdata import pair_examples
from inon.features.objects import ObjectEmbeddings
from inon.models.object_data import ObjectDataClassifier
from inon.records import Calibration, KeptModel, PriorSummary
from inon.train.calibration import calibrate
from inon.train.loop import Examples

PRIOR_ROWS = {row.label: row for row in ROBOT_NO_EGO_ROWS}


def train_prior(
    embeddings: ObjectEmbeddings,
    pairs: RobotPairs,
    *,
    row_label: str,
    seed: int,
    config: TrainConfig,
    pretrained_dir: Path | None,
    relations: Sequence[Relation],
) -> tuple[dict[str, ObjectDataClassifier], PriorSummary]:
    """One seed of a Table A2 object-data row per relation, trained on `pairs`' train fold
    (one example per pair), kept at its best dev epoch and calibrated on dev. Returns the
    models and their summary (row, seed, per relation the epoch, dev and test accuracy,
    calibration; the temperatures)."""
    if row_label not in PRIOR_ROWS:
        raise ExperimentError(f"unknown prior row {row_label!r}; choose from {list(PRIOR_ROWS)}")
    row = PRIOR_ROWS[row_label]
    models: dict[str, ObjectDataClassifier] = {}
    summary: dict[str, KeptModel] = {}
    for relation in relations:
        folds = {
            fold: pair_examples(pairs.get(fold, relation), embeddings, relation, row)
            for fold in FOLDS
        }
        spec = row_model(row, relation, embeddings, config, pretrained_dir, egocentric=False)
        model, kept = spec.kept(
            config,
            seed,
            folds["train"],
            {"dev": folds["dev"], "test": folds["test"]},
            ObjectDataClassifier,
            what=f"the {relation.upper()} prior (row {row.label!r})",
        )
        models[relation] = model
        summary[relation] = KeptModel(
            kept,
            _calibration(model, folds["dev"], folds["test"]),
            train_pairs=len(folds["train"].labels),
        )
    trained_on = "the train pairs with trials, one example per pair, the labels in use"
    return models, PriorSummary(row.label, seed, trained_on, summary)


def _calibration(model: ObjectDataClassifier, dev: Examples, test: Examples) -> Calibration:
    """Temperature scaling on the dev pairs, unless they are all of one class: then no
    temperature fits (the NLL falls as T goes to 0 and every answer would read 0 or 1), and
    the prior keeps its raw probabilities (T = 1), saying so."""
    if len(set(dev.labels.tolist())) < 2:
        return Calibration(1.0, None, note="not calibrated: the dev pairs are all of one class")
    return calibrate(model, dev, test)
