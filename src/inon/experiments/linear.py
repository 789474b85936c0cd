"""The "G+P linear" row: a logistic regression on geometry G and the physics prior P alone.

Why a row of its own: with 196 train Robot Pairs the paper's two-layer encoders reach .99 on
train and fall back to about the majority class on ON, while P read as an answer (no training)
already beats them on dev. This row keeps the physical inputs and drops the capacity: one
weight per feature (the pair's 33 geometry columns, `inon.features.geometry`, and the two
shares of the prior, centred to [-1, 1]), with an L2 penalty from `L2_GRID` and the class
weighting (none, or balanced: the train folds' yes shares differ from dev's) chosen together on
dev (best dev accuracy; on ties the stronger penalty, then no weighting). No seeds and no
epochs, so both protocols give one figure; test is read once, at the chosen setting.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from inon.choices import EVAL_FOLDS, Fold, Relation
from inon.data.pairs import LabelledPair, RobotPair
from inon.experiments.errors import ExperimentError
from inon.experiments.physical import PhysicalData, PhysicalDataError
from inon.experiments.spec import LINEAR_ROW, paper_value
from inon.models.linear import fit_logistic
from inon.records import Record, Stats

L2_GRID = (0.001, 0.01, 0.03, 0.1, 0.3, 1.0)
WEIGHTINGS = (False, True)  # balanced class weights or not: chosen on dev with the penalty
LINEAR_FEATURES = ("geometry (33)", "physics prior, 2 x share - 1 (2)")
# The inputs a linear row may take (the ablation, `inon experiment ablation`, fits each).
FeatureSet = Literal["G", "P", "G+P"]
FEATURE_SETS: tuple[FeatureSet, ...] = ("G", "P", "G+P")

Pairs = Sequence[LabelledPair | RobotPair]


def linear_row_name(features: FeatureSet = "G+P", soft: bool = False) -> str:
    """ "G+P linear" (the row of Tables A1 and A2), "G linear", "P linear", "... soft"."""
    name = LINEAR_ROW if features == "G+P" else f"{features} linear"
    return name + (" soft" if soft else "")


def linear_features(
    physical: PhysicalData, pairs: Pairs, features: FeatureSet = "G+P"
) -> np.ndarray:
    """(N, 35) for G+P: G of each pair, then its prior's IN and ON shares as 2 * share - 1;
    (N, 33) for G alone, (N, 2) for P alone."""
    if features not in FEATURE_SETS:
        raise ExperimentError(f"features must be one of {FEATURE_SETS}, got {features!r}")
    need_g, need_p = "G" in features, "P" in features
    if (need_g and physical.geometry is None) or (need_p and physical.prior is None):
        name = linear_row_name(features)
        raise PhysicalDataError(f"row {name!r} needs geometry features and the prior")
    grasped, target = [p.grasped for p in pairs], [p.target for p in pairs]
    parts = []
    if need_g:
        parts.append(physical.geometry.pairs(grasped, target).astype(np.float64))  # type: ignore[union-attr]
    if need_p:
        prior = physical.prior.features(grasped, target).astype(np.float64)  # type: ignore[union-attr]
        parts.append(prior * 2.0 - 1.0)
    return np.concatenate(parts, axis=1)


def _labels(pairs: Pairs, relation: str) -> np.ndarray:
    values = [p.label if isinstance(p, LabelledPair) else p.label(relation) for p in pairs]
    return np.array([int(v or 0) for v in values], dtype=np.int64)


def linear_records(
    table: str,
    physical: PhysicalData,
    relation: Relation,
    folds: Mapping[Fold, Pairs],
    l2_grid: Sequence[float] = L2_GRID,
    weightings: Sequence[bool] = WEIGHTINGS,
    *,
    features: FeatureSet = "G+P",
    soft: bool = False,
) -> list[dict[str, Any]]:
    """The "G+P linear" row of `table` for `relation` (or the row of other `features`):
    fitted on `folds["train"]`, its penalty and class weighting chosen on `folds["dev"]`, then
    read on dev and test. With `soft` (All Pairs), it fits the crowd's vote shares of the
    train pairs (`physical.votes`) instead of their rounded labels; accuracy is always on the
    labels."""
    if not l2_grid or not weightings:
        raise ExperimentError("at least one L2 penalty and one weighting to choose from")
    data = {
        f: (linear_features(physical, folds[f], features), _labels(folds[f], relation))
        for f in folds
    }
    train_x, train_y = data["train"]
    dev_x, dev_y = data["dev"]
    targets = train_y.astype(np.float64)
    if soft:
        train_pairs = folds["train"]
        if not all(isinstance(p, LabelledPair) for p in train_pairs):
            raise ExperimentError("soft targets are the crowd's votes of All Pairs pairs")
        targets = physical.soft_targets(train_pairs, relation).numpy().astype(np.float64)  # type: ignore[arg-type]
    row = linear_row_name(features, soft)
    tried = []
    for balanced in weightings:
        for l2 in l2_grid:
            model = fit_logistic(train_x, targets, l2, balanced=balanced)
            tried.append((float(np.mean(model.predict(dev_x) == dev_y)), float(l2), model))
    # Best dev accuracy; on ties the stronger penalty (the simpler model), then no weighting.
    _, chosen_l2, model = max(tried, key=lambda t: (t[0], t[1], not t[2].balanced))
    train_accuracy = float(np.mean(model.predict(train_x) == train_y))
    out = []
    for fold in EVAL_FOLDS:
        x, y = data[fold]
        listed = tuple((p.grasped, p.target, int(v)) for p, v in zip(folds[fold], y, strict=True))
        predicted = model.predict(x)
        stats = Stats.single(float(np.mean(predicted == y)))
        chosen = {
            "features": [f for f in LINEAR_FEATURES if f[0] in features],
            "targets": "crowd vote shares" if soft else "labels",
            "l2": chosen_l2,
            "balanced": model.balanced,
            "chosen_on": "dev",
            "dev_accuracy_by_l2": {str(l2): acc for acc, l2, m in tried if not m.balanced},
            "dev_accuracy_by_l2_balanced": {str(l2): acc for acc, l2, m in tried if m.balanced},
            "yes_rate": float(predicted.mean()),
        }
        record = Record(
            table,
            fold,
            row,
            relation,
            stats,
            stats,
            paper_value(table, fold, row, relation),
            pairs=listed,
            predictions=(tuple(predicted.tolist()),),
            details={"train_accuracy": train_accuracy, "linear": chosen},
        )
        out.append(record.to_json())
    return out
