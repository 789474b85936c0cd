"""Training on a second, larger trial set beside the Robot Pairs' train trials ("joint").

The Robot Pairs' train fold holds few targets (six for IN), so an egocentric model can learn
what those targets look like instead of where O_G came to rest. A large simulated set of
other pairs of the train fold's objects
(`docs/research/sim2sim-pretraining/allpairs-train-no-robot-pairs.csv`) adds targets without
touching dev or test: every one of its train pairs must keep clear of the dev and test pairs'
objects, else the set is refused. Its trials are labelled by their
own physics; the dev and test folds, and so every figure, stay the Robot Pairs'.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from inon.choices import RELATIONS, Relation
from inon.data import RobotPair, RobotPairs
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.spec import Row
from inon.experiments.tables.egocentric.examples import PreparedTrials, prepare_examples
from inon.experiments.tables.egocentric.matching import majority, trial_labels
from inon.objects import ObjectTable
from inon.train.loop import Examples
from inon.trials import TrialDataset
from inon.trials.index import IndexRow, row_label


def pairs_of_dataset(dataset: TrialDataset, objects: ObjectTable) -> RobotPairs:
    """Every pair the dataset holds (e.g. a simulated All Pairs set), labelled by its own
    trials (the majority of its trials' labels, a tie no: `relabel_from_trials`' rule), in the
    fold its two objects share; IN only for a container target. Pairs across folds, or naming
    an object the table lacks, are left out. Each trial trains on its own label."""
    fold_of = {info.name: info.fold for info in objects}
    container = {info.name: info.is_container for info in objects}
    rows_of_pair: dict[tuple[str, str], list[IndexRow]] = {}
    for row in dataset.index:
        rows_of_pair.setdefault((row["grasped"], row["target"]), []).append(row)
    pairs: list[RobotPair] = []
    for (grasped, target), rows in rows_of_pair.items():
        fold = fold_of.get(grasped)
        if fold is None or fold_of.get(target) != fold:
            continue
        labels: dict[str, int | None] = {}
        for relation in RELATIONS:
            values = [row_label(row, relation) for row in rows]
            if len(known := [v for v in values if v is not None]) < len(values):
                raise ExperimentError(
                    f"a trial of {grasped} + {target} has no {relation.upper()} label",
                    dataset.path,
                )
            labels[relation] = majority(known)
        label_in = labels["in"] if container[target] else None
        on = labels["on"]
        assert on is not None
        pairs.append(RobotPair(grasped, target, fold, label_in, on, "trials", "trials"))
    return RobotPairs(pairs)


def shared_objects(pretrain: PreparedTrials, finetune: PreparedTrials, relation: Relation) -> int:
    """How many of the pretraining set's train pairs name an object of the fine-tuning set's
    dev or test pairs (0 when the two sets' folds keep objects apart, as the paper's do)."""
    held_out = {
        name
        for fold in ("dev", "test")
        for grasped, target, _ in finetune.pairs[relation][fold]
        for name in (grasped, target)
    }
    return sum(
        grasped in held_out or target in held_out
        for grasped, target, _ in pretrain.pairs[relation]["train"]
    )


def joined(first: Examples, second: Examples) -> Examples:
    """The examples of both sets as one training set (the second's groups renumbered after
    the first's), e.g. a large simulated set and the fine-tuning pairs trained on together."""
    if set(first.inputs) != set(second.inputs):
        raise ExperimentError(
            f"the two sets have different inputs: {sorted(first.inputs)} and "
            f"{sorted(second.inputs)}"
        )
    if first.targets is not None or second.targets is not None:
        raise ExperimentError("sets with soft targets cannot be joined")
    offset = int(first.groups.max()) + 1 if len(first) else 0
    return Examples(
        {k: torch.cat([first.inputs[k], second.inputs[k]]) for k in first.inputs},
        torch.cat([first.labels, second.labels]),
        torch.cat([first.groups, second.groups + offset]),
    )


@dataclass(frozen=True)
class JointSet:
    """The train trials of a second set, ready to be joined to the Robot Pairs' own."""

    path: Path
    train: dict[Relation, Examples]  # one example per trial, labelled by its own outcome
    train_pairs: dict[Relation, int]

    def joined_to(self, relation: Relation, robot_train: Examples) -> Examples:
        """This set's train trials, then the Robot Pairs' (their groups renumbered after)."""
        return joined(self.train[relation], robot_train)

    def metadata(self) -> dict[str, object]:
        return {
            "dataset": str(self.path),
            "labels": "trials",
            "train_pairs": dict(self.train_pairs),
            "train_trials": {r: len(e.labels) for r, e in self.train.items()},
            "train_pairs_sharing_an_object_with_dev_or_test": dict.fromkeys(self.train, 0),
        }


def dataset_pair_examples(
    dataset: TrialDataset, ctx: ExperimentContext, relations: Sequence[Relation]
) -> PreparedTrials:
    """Examples of every pair the dataset holds (`pairs_of_dataset`), each trial labelled by
    its own outcome; only its train fold must hold pairs (a set of train pairs only)."""
    return prepare_examples(
        dataset,
        pairs_of_dataset(dataset, ctx.objects),
        ctx.embeddings,
        relations,
        own_labels=trial_labels(dataset),
        required_folds=("train",),
    )


def check_joint_rows(rows: Sequence[Row]) -> None:
    """A row that reads its pair's geometry G looks it up by the Robot Pairs' own order, which
    a joined set does not keep: refused."""
    refused = [row.label for row in rows if row.ego and row.geometry]
    if refused:
        raise ExperimentError(
            f"rows {', '.join(refused)} read the pair geometry G and cannot train on a joined "
            "set; choose rows without G (e.g. --row Ego --row 'Ego att')"
        )


def load_joint_set(
    path: str | Path,
    ctx: ExperimentContext,
    robot: PreparedTrials,
    relations: Sequence[Relation] = RELATIONS,
) -> JointSet:
    """The train pairs of the set at `path` (`pairs_of_dataset`), refused when any of them
    names an object of `robot`'s dev or test pairs (training on it would leak into the
    figures)."""
    dataset = TrialDataset.open(path)
    prepared = dataset_pair_examples(dataset, ctx, relations)
    for relation in relations:
        shared = shared_objects(prepared, robot, relation)
        if shared:
            raise ExperimentError(
                f"{shared} of its train pairs for {relation.upper()} name an object of the "
                "dev or test Robot Pairs: training on them would leak into the figures",
                dataset.path,
            )
    train = {relation: prepared.examples[relation]["train"] for relation in relations}
    return JointSet(
        Path(path),
        train,
        {r: len(torch.unique(e.groups)) for r, e in train.items()},
    )
