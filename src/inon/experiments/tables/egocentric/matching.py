"""Trials -> Robot Pairs: which trials of a dataset belong to each fold's Robot Pairs, how
much of each fold the dataset covers, and the pairs relabelled from their own trials."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from inon.choices import FOLDS, RELATIONS, Fold, Relation
from inon.data import RobotPair, RobotPairs
from inon.experiments.engine.errors import ExperimentError
from inon.records import FoldCoverage
from inon.trials import TrialDataset
from inon.trials.index import IndexRow, row_label


@dataclass(frozen=True)
class MatchedPair:
    """A Robot Pair and the keys of its trials in the dataset (in trial order)."""

    pair: RobotPair
    keys: tuple[str, ...]

    def label(self, relation: Relation) -> int:
        label = self.pair.label(relation)
        if label is None:
            raise ExperimentError(
                f"{self.pair.grasped} + {self.pair.target} is not an {relation.upper()} pair"
            )
        return label


def match_robot_pairs(
    dataset: TrialDataset, robot_pairs: RobotPairs, relation: Relation
) -> tuple[dict[Fold, list[MatchedPair]], dict[Fold, FoldCoverage]]:
    """The dataset's trials of each fold's Robot Pairs for `relation`, and the coverage."""
    if relation not in RELATIONS:
        raise ExperimentError(f"unknown relation {relation!r}; expected one of {RELATIONS}")
    trials_of_pair = dataset.pairs()
    matched: dict[Fold, list[MatchedPair]] = {}
    coverage: dict[Fold, FoldCoverage] = {}
    for fold in FOLDS:
        found: list[MatchedPair] = []
        missing: list[str] = []
        for pair in robot_pairs.get(fold, relation):
            keys = trials_of_pair.get((pair.grasped, pair.target))
            if keys:
                found.append(MatchedPair(pair, tuple(keys)))
            else:
                missing.append(f"{pair.grasped} + {pair.target}")
        matched[fold] = found
        coverage[fold] = FoldCoverage(
            relation=relation,
            fold=fold,
            expected=len(found) + len(missing),
            found=len(found),
            trials=sum(len(m.keys) for m in found),
            missing=tuple(missing),
        )
    return matched, coverage


def majority(values: Sequence[int]) -> int:
    """The majority of binary labels; a tie is no (the rule of `inon.train.loop.vote`)."""
    return int(2 * sum(values) > len(values))


def trial_labels(dataset: TrialDataset) -> dict[str, dict[Relation, int | None]]:
    """Each trial's own labels (the simulator's physics, or a user's annotation), by key."""
    return {
        row["key"]: {relation: row_label(row, relation) for relation in RELATIONS}
        for row in dataset.index
    }


def relabel_from_trials(dataset: TrialDataset, robot_pairs: RobotPairs) -> RobotPairs:
    """The Robot Pairs with each pair's labels taken from its trials in the dataset (a
    simulator's outcomes, or a user's per-trial annotations) instead of the robot's: the
    majority of its trials' labels, a tie no. This is the rule by which a pair's prediction is
    the majority vote of its trials' predictions (`inon.train.loop.vote`), so labels and
    predictions are aggregated alike and a detector that reads every trial right scores 1.0.
    (The paper's robot labels round mixed outcomes to no, `inon.data.pairs`; with trials that
    disagree, that rule caps a voting detector below 1.0.) Pairs the dataset lacks keep the
    robot's label (they are reported missing and not used anyway)."""
    rows_of_pair: dict[tuple[str, str], list[IndexRow]] = {}
    for row in dataset.index:
        rows_of_pair.setdefault((row["grasped"], row["target"]), []).append(row)
    relabelled = []
    for pair in robot_pairs.pairs:
        rows = rows_of_pair.get((pair.grasped, pair.target))
        if not rows:
            relabelled.append(pair)
            continue
        labels = {}
        for relation in RELATIONS:
            if pair.label(relation) is None:
                continue  # not an IN pair (the target is no container)
            values = [row_label(row, relation) for row in rows]
            if len(known := [v for v in values if v is not None]) < len(values):
                raise ExperimentError(
                    f"--labels trials: a trial of {pair.grasped} + {pair.target} has no "
                    f"{relation.upper()} label",
                    dataset.path,
                )
            labels[relation] = majority(known)
        relabelled.append(
            replace(
                pair,
                label_in=labels.get("in"),
                label_on=labels["on"],
            )
        )
    return RobotPairs(relabelled, list(robot_pairs.skipped), robot_pairs.keep_maybe)
