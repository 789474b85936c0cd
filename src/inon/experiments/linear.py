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
from typing import Any

import numpy as np

from inon.choices import EVAL_FOLDS, Relation
from inon.data.pairs import LabelledPair, RobotPair
from inon.experiments.physical import PhysicalData, PhysicalDataError
from inon.experiments.spec import LINEAR_ROW, paper_value
from inon.models.linear import fit_logistic
from inon.records import Record, Stats

L2_GRID = (0.001, 0.01, 0.03, 0.1, 0.3, 1.0)
WEIGHTINGS = (False, True)  # balanced class weights or not: chosen on dev with the penalty
LINEAR_FEATURES = ("geometry (33)", "physics prior, 2 x share - 1 (2)")

Pairs = Sequence[LabelledPair | RobotPair]


def linear_features(physical: PhysicalData, pairs: Pairs) -> np.ndarray:
    """(N, 35): G of each pair, then its prior's IN and ON shares as 2 * share - 1."""
    if physical.geometry is None or physical.prior is None:
        raise PhysicalDataError(f"row {LINEAR_ROW!r} needs geometry features and the prior")
    grasped, target = [p.grasped for p in pairs], [p.target for p in pairs]
    geometry = physical.geometry.pairs(grasped, target).astype(np.float64)
    prior = physical.prior.features(grasped, target).astype(np.float64) * 2.0 - 1.0
    return np.concatenate([geometry, prior], axis=1)


def _labels(pairs: Pairs, relation: str) -> np.ndarray:
    values = [p.label if isinstance(p, LabelledPair) else p.label(relation) for p in pairs]
    return np.array([int(v or 0) for v in values], dtype=np.int64)


def linear_records(
    table: str,
    physical: PhysicalData,
    relation: Relation,
    folds: Mapping[str, Pairs],
    l2_grid: Sequence[float] = L2_GRID,
    weightings: Sequence[bool] = WEIGHTINGS,
) -> list[dict[str, Any]]:
    """The "G+P linear" row of `table` for `relation`: fitted on `folds["train"]`, its
    penalty and class weighting chosen on `folds["dev"]`, then read on dev and test."""
    if not l2_grid or not weightings:
        raise ValueError("at least one L2 penalty and one weighting to choose from")
    data = {f: (linear_features(physical, folds[f]), _labels(folds[f], relation)) for f in folds}
    train_x, train_y = data["train"]
    dev_x, dev_y = data["dev"]
    tried = []
    for balanced in weightings:
        for l2 in l2_grid:
            model = fit_logistic(train_x, train_y, l2, balanced=balanced)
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
            "features": list(LINEAR_FEATURES),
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
            LINEAR_ROW,
            relation,
            stats,
            stats,
            paper_value(table, fold, LINEAR_ROW, relation),
            pairs=listed,
            predictions=(tuple(predicted.tolist()),),
            details={"train_accuracy": train_accuracy, "linear": chosen},
        )
        out.append(record.to_json())
    return out
