"""Object-data experiments: Table A1 (All Pairs) and Table A2 without egocentric input.

Pretraining ("pre" rows) reuses the All Pairs runs: seed s of a Robot Pairs model starts from
the object layers of seed s's All Pairs model of the same modalities, taken at its best All
Pairs dev epoch. Those layers are saved as checkpoints.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from inon.choices import EVAL_FOLDS, RELATIONS, EvalFold, Relation
from inon.data.pairs import AllPairs, LabelledPair, RobotPair, RobotPairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.models import row_model
from inon.experiments.engine.physical import PhysicalData
from inon.experiments.engine.pretraining import pretrained_path, save_pretrained
from inon.experiments.engine.spec import Row, paper_value
from inon.features.objects import ObjectEmbeddings
from inon.models.baselines import majority_accuracy, random_accuracies
from inon.models.inputs import model_inputs
from inon.records import Record, Stats
from inon.train.loop import Examples
from inon.train.protocol import SeedRuns


def pair_examples(
    pairs: list[LabelledPair] | list[RobotPair],
    emb: ObjectEmbeddings,
    relation: Relation,
    row: Row,
    physical: PhysicalData | None = None,
    soft: bool = False,
) -> Examples:
    """One example per pair (O_G minus O_T per modality), ablated inputs zeroed; with a
    physical row, its geometry / prior inputs; with `soft`, the crowd's vote shares as
    targets (All Pairs)."""
    labels = [p.label if isinstance(p, LabelledPair) else p.label(relation) for p in pairs]
    grasped, target = [p.grasped for p in pairs], [p.target for p in pairs]
    vision, language = emb.pair_deltas(grasped, target)
    inputs = model_inputs(vision_delta=vision, language_delta=language)
    targets = None
    if row.physical or soft:
        physical = physical or PhysicalData()
        inputs |= physical.inputs(row, grasped, target)
        if soft:
            targets = physical.soft_targets(pairs, relation)  # type: ignore[arg-type]
    examples = Examples(
        inputs, torch.tensor(labels, dtype=torch.int64), torch.arange(len(pairs)), targets
    )
    return examples.zeroed(row.zeroed_inputs)


def train_accuracy(runs: SeedRuns, fold: str) -> dict[str, object]:
    """Train accuracy at the epoch each protocol picks for `fold` (the paper's footnote: every
    model >= .85 on train at the epoch of its best test / dev accuracy)."""
    honest = runs.per_seed_honest("train", "dev")
    at_fold = runs.per_seed_honest("train", fold)
    return {
        "at_dev_epoch": {"mean": float(np.mean(honest)), "per_seed": honest},
        f"at_best_{fold}_epoch": {"mean": float(np.mean(at_fold)), "per_seed": at_fold},
    }


def with_reading(records: Sequence[Record], robot_pairs: RobotPairs, relation: str) -> list[Record]:
    """The records with the reading of the robot's ON labels named ("both" for IN, whose labels
    are the same under either); the paper's figure only beside the labels as they are."""
    reading = "both" if relation == "in" else robot_pairs.on_reading
    # the paper reports ON as labelled only
    return [
        replace(r, on_reading=reading, paper=None if reading == "paper" else r.paper)
        for r in records
    ]


def summarise(
    table: str,
    row_label: str,
    relation: Relation,
    runs: SeedRuns,
    pairs: dict[str, list[tuple[str, str, int]]] | None = None,
    curves: bool = True,
) -> list[Record]:
    """The records of one row and relation: per fold, both protocols and the paper.

    With `pairs` (fold -> (grasped, target, label) in group order), each record also holds the
    pairs and every seed's predictions at its dev-chosen epoch (for confusion matrices and
    per-pair comparisons)."""
    out = []
    for fold in EVAL_FOLDS:
        mean, std = runs.paper(fold)
        paper_protocol = Stats(mean, std, tuple(runs.per_seed_paper(fold)))
        honest = paper_protocol
        if fold == "test":
            h_mean, h_std = runs.honest("test", "dev")
            per_seed = tuple(runs.per_seed_honest("test", "dev"))
            honest = Stats(h_mean, h_std, per_seed, tuple(runs.honest_epochs("dev")))
        details: dict[str, object] = {}
        if "train" in runs.histories[0].accuracy:
            details["train_accuracy"] = train_accuracy(runs, fold)
        if curves:
            details["curves"] = {"train_loss": [h.train_loss for h in runs.histories]} | {
                f: runs.curves(f) for f in EVAL_FOLDS
            }
        record = Record(
            table,
            fold,
            row_label,
            relation,
            paper_protocol,
            honest,
            paper_value(table, fold, row_label, relation),
            pairs=None if pairs is None else tuple(pairs[fold]),
            predictions=None if pairs is None else _tuples(runs.honest_predictions(fold, "dev")),
            details=details,
        )
        out.append(record)
    return out


def _tuples(rows: list[list[int]]) -> tuple[tuple[int, ...], ...]:
    return tuple(tuple(row) for row in rows)


def baseline_records(
    table: str,
    relation: Relation,
    train_labels: np.ndarray,
    fold_labels: dict[EvalFold, np.ndarray],
    seeds: tuple[int, ...],
) -> list[Record]:
    out = []
    for fold, labels in fold_labels.items():
        mc = majority_accuracy(train_labels, labels)
        rand = random_accuracies(labels, list(seeds))
        for name, values in (("MC", [mc]), ("Random", rand)):
            stats = Stats(float(np.mean(values)), float(np.std(values)), tuple(values))
            paper = paper_value(table, fold, name, relation)
            out.append(Record(table, fold, name, relation, stats, stats, paper))
    return out


def allpairs_row(
    emb: ObjectEmbeddings,
    all_pairs: AllPairs,
    relation: Relation,
    row: Row,
    config: TrainConfig,
    pretrained_dir: Path | None = None,
    metadata: dict[str, object] | None = None,
    physical: PhysicalData | None = None,
) -> list[Record]:
    """One row of Table A1 for one relation; with `pretrained_dir`, saves its object layers.
    A soft row trains on the share of crowd votes; accuracy is always on the rounded labels,
    and on train too (the paper's footnote)."""
    train = pair_examples(
        all_pairs.get("train", relation), emb, relation, row, physical, soft=row.soft
    )
    evals = {
        f: pair_examples(all_pairs.get(f, relation), emb, relation, row, physical)
        for f in EVAL_FOLDS
    }
    runs = row_model(row, relation, emb, config).run(
        config, train, evals | {"train": train}, keep_state_for="dev"
    )
    if pretrained_dir is not None:
        path = pretrained_path(pretrained_dir, relation, row)
        save_pretrained(path, runs, row, relation, emb, metadata or {})
    listed: dict[str, list[tuple[str, str, int]]] = {
        f: [(p.grasped, p.target, p.label) for p in all_pairs.get(f, relation)] for f in EVAL_FOLDS
    }
    return summarise("allpairs", row.label, relation, runs, listed)


def allpairs_baselines(all_pairs: AllPairs, config: TrainConfig) -> list[Record]:
    records: list[Record] = []
    for relation in RELATIONS:
        records += baseline_records(
            "allpairs",
            relation,
            np.array([p.label for p in all_pairs.get("train", relation)]),
            {f: np.array([p.label for p in all_pairs.get(f, relation)]) for f in EVAL_FOLDS},
            config.seeds,
        )
    return records


def robot_no_ego_row(
    emb: ObjectEmbeddings,
    robot_pairs: RobotPairs,
    relation: Relation,
    row: Row,
    config: TrainConfig,
    pretrained_dir: Path | None = None,
    physical: PhysicalData | None = None,
) -> list[Record]:
    """One Table A2 row without egocentric input, on the robot's labels (their ON reading
    named in the records)."""
    train = pair_examples(robot_pairs.get("train", relation), emb, relation, row, physical)
    evals = {
        f: pair_examples(robot_pairs.get(f, relation), emb, relation, row, physical)
        for f in EVAL_FOLDS
    }
    model = row_model(row, relation, emb, config, pretrained_dir)
    runs = model.run(config, train, evals | {"train": train}, keep_state_for="dev")
    listed: dict[str, list[tuple[str, str, int]]] = {
        f: [
            (p.grasped, p.target, int(p.label(relation) or 0)) for p in robot_pairs.get(f, relation)
        ]
        for f in EVAL_FOLDS
    }
    return with_reading(
        summarise("robotpairs", row.label, relation, runs, listed), robot_pairs, relation
    )


def robot_baselines(
    robot_pairs: RobotPairs, config: TrainConfig, relations: tuple[Relation, ...] = RELATIONS
) -> list[Record]:
    records: list[Record] = []
    for relation in relations:
        records += with_reading(
            baseline_records(
                "robotpairs",
                relation,
                np.array([p.label(relation) for p in robot_pairs.get("train", relation)]),
                {
                    f: np.array([p.label(relation) for p in robot_pairs.get(f, relation)])
                    for f in EVAL_FOLDS
                },
                config.seeds,
            ),
            robot_pairs,
            relation,
        )
    return records
