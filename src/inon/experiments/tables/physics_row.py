"""The physics prior read as an answer without training ("physics, no training"): the rule and
threshold chosen on train, read on dev and test."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from inon.choices import EVAL_FOLDS, Fold, Relation
from inon.data.pairs import LabelledPair, RobotPair
from inon.experiments.engine.physics_prior import PhysicsPrior
from inon.experiments.engine.spec import PHYSICS_ROW, paper_value
from inon.records import Record, Stats

# The physics prior as an answer: yes when the share of drops is at least a threshold. For ON
# the rule may read ON as the simulator does (supported by O_T) or as "supported, not inside"
# (the train labels' reading of ON); which rule and which threshold is chosen on train.
_ON_RULES = ("on", "on-not-in")


def _rule_scores(prior: PhysicsPrior, pairs: Sequence[Any], relation: str, rule: str) -> np.ndarray:
    shares = prior.features([p.grasped for p in pairs], [p.target for p in pairs])
    if relation == "in":
        return shares[:, 0]
    return shares[:, 1] if rule == "on" else np.clip(shares[:, 1] - shares[:, 0], 0.0, 1.0)


def _labels(pairs: Sequence[Any], relation: str) -> np.ndarray:
    return np.array(
        [p.label if isinstance(p, LabelledPair) else p.label(relation) for p in pairs],
        dtype=np.int64,
    )


def physics_rule(
    prior: PhysicsPrior, train: Sequence[LabelledPair] | Sequence[RobotPair], relation: str
) -> tuple[str, float, float]:
    """(rule, threshold, train accuracy) with the best train accuracy (first on ties)."""
    labels = _labels(train, relation)
    drops = {prior.counts[(p.grasped, p.target)][2] for p in train}
    thresholds = sorted({k / n for n in drops for k in range(1, n + 1)})
    best: tuple[str, float, float] | None = None
    for rule in ("in",) if relation == "in" else _ON_RULES:
        scores = _rule_scores(prior, train, relation, rule)
        for threshold in thresholds:
            accuracy = float(np.mean((scores >= threshold - 1e-9) == labels))
            if best is None or accuracy > best[2]:
                best = (rule, threshold, accuracy)
    assert best is not None
    return best


def physics_records(
    table: str,
    prior: PhysicsPrior,
    relation: Relation,
    folds: Mapping[Fold, Sequence[LabelledPair] | Sequence[RobotPair]],
) -> list[Record]:
    """The "physics, no training" row: the rule and threshold chosen on `folds["train"]`,
    then read on dev and test (no epochs: both protocols give the same figure)."""
    rule, threshold, train_accuracy = physics_rule(prior, folds["train"], relation)
    out = []
    for fold in EVAL_FOLDS:
        pairs = folds[fold]
        predicted = _rule_scores(prior, pairs, relation, rule) >= threshold - 1e-9
        accuracy = float(np.mean(predicted == _labels(pairs, relation)))
        stats = Stats.single(accuracy)
        rule_chosen = {
            "rule": rule,
            "threshold": threshold,
            "chosen_on": "train",
            "drops_per_pair": sorted({prior.counts[(p.grasped, p.target)][2] for p in pairs}),
        }
        paper = paper_value(table, fold, PHYSICS_ROW, relation)
        details = {"train_accuracy": train_accuracy, "physics_rule": rule_chosen}
        out.append(Record(table, fold, PHYSICS_ROW, relation, stats, stats, paper, details=details))
    return out
