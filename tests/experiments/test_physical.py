"""Rows beyond the paper: geometry G, the physics prior P, soft crowd targets, and the
physics prior read without training, on the real data (few seeds, epochs and pairs)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pytest
import torch

from inon.choices import EVAL_FOLDS, FOLDS
from inon.data import AllPairs, RobotPairs, load_all_pairs, load_robot_pairs
from inon.data.readings import read_on
from inon.data.votes import load_vote_shares
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.physical import PhysicalData, PhysicalDataError
from inon.experiments.engine.pretraining import pretrained_path
from inon.experiments.engine.spec import (
    ALLPAIRS_PHYSICAL_ROWS,
    PHYSICS_ROW,
    ROBOT_PHYSICAL_ROWS,
    Row,
)
from inon.experiments.tables.objectdata import allpairs_row, pair_examples, robot_no_ego_row
from inon.experiments.tables.physics_row import physics_records
from inon.features import ObjectEmbeddings
from inon.features.geometry import GEOMETRY_DIM
from inon.objects import ObjectTable

QUICK = TrainConfig(seeds=(1, 2), epochs=2)


def _row(rows: Sequence[Row], label: str) -> Row:
    return next(r for r in rows if r.label == label)


@pytest.fixture(scope="module")
def prior_pairs(ycb_root: Path, objects: ObjectTable) -> RobotPairs:
    """Four container-target Robot Pairs of every fold (a prior of every Robot Pair would be
    a minute of physics)."""
    robot = load_robot_pairs(ycb_root, objects=objects)
    kept = []
    for fold in ("train", "dev", "test"):
        kept += [p for p in robot.pairs if p.fold == fold and p.label_in is not None][:4]
    return RobotPairs(kept, [], robot.keep_maybe)


def test_vote_shares_round_to_the_three_way_labels(ycb_root: Path) -> None:
    votes = load_vote_shares(ycb_root)
    three = load_all_pairs(ycb_root, three_class=True)
    for relation in ("in", "on"):
        for pair in three.get("dev", relation):
            share = votes[(relation, pair.grasped, pair.target)]
            assert pair.label == (2 if share == 1 else 0 if share == 0 else 1)


def test_soft_and_geometry_all_pairs_rows_train_and_pretrain(
    embeddings: ObjectEmbeddings, ycb_root: Path, physical: PhysicalData, tmp_path: Path
) -> None:
    all_pairs: AllPairs = load_all_pairs(ycb_root)
    soft = _row(ALLPAIRS_PHYSICAL_ROWS, "L+V soft")
    train = pair_examples(all_pairs.get("train", "in"), embeddings, "in", soft, physical, True)
    assert train.targets is not None and 0 < float(train.targets.mean()) < 1
    hard = train.labels.float()
    assert torch.all((train.targets == 1) <= (hard == 1))  # unanimous yes is the label yes
    records = allpairs_row(embeddings, all_pairs, "in", soft, QUICK, tmp_path, {}, physical)
    test = next(r for r in records if r.fold == "test")
    assert test.honest is not None
    assert 0.5 < test.honest.mean <= 1 and "train_accuracy" in test.details
    lvg = _row(ALLPAIRS_PHYSICAL_ROWS, "L+V+G")
    examples = pair_examples(all_pairs.get("dev", "on"), embeddings, "on", lvg, physical)
    assert examples.inputs["geometry"].shape == (400, GEOMETRY_DIM)
    allpairs_row(embeddings, all_pairs, "in", lvg, QUICK, tmp_path, {}, physical)
    assert pretrained_path(tmp_path, "in", lvg).is_file()


def test_geometry_and_prior_robot_rows_under_both_readings(
    embeddings: ObjectEmbeddings,
    prior_pairs: RobotPairs,
    physical: PhysicalData,
    ycb_root: Path,
    tmp_path: Path,
) -> None:
    row = _row(ROBOT_PHYSICAL_ROWS, "L+V+G+P")
    for reading in ("labelled", "paper"):
        records = robot_no_ego_row(
            embeddings, read_on(prior_pairs, reading), "on", row, QUICK, None, physical
        )
        assert {r.on_reading for r in records} == {reading}
        assert all(r.paper is None for r in records)  # the paper has no such row
    with pytest.raises(PhysicalDataError, match="physics prior"):
        no_prior = PhysicalData(physical.geometry, None, physical.votes)
        robot_no_ego_row(embeddings, prior_pairs, "in", row, QUICK, None, no_prior)


def test_physics_row_chooses_its_rule_on_train(
    prior_pairs: RobotPairs, physical: PhysicalData
) -> None:
    assert physical.prior is not None
    folds = {f: prior_pairs.get(f, "in") for f in FOLDS}
    records = physics_records("robotpairs", physical.prior, "in", folds)
    assert [r.fold for r in records] == ["dev", "test"]
    for record in records:
        assert record.row == PHYSICS_ROW and record.details["physics_rule"]["chosen_on"] == "train"
        assert record.honest == record.paper_protocol
        assert record.honest is not None
        assert 0 <= record.honest.mean <= 1


def test_people_row_is_the_majority_of_three_people(ycb_root: Path, objects: ObjectTable) -> None:
    from inon.data import load_human_judgements
    from inon.experiments.tables.people import people_answers, people_records

    judgements = load_human_judgements(ycb_root, objects=objects)
    robot = load_robot_pairs(ycb_root, objects=objects)
    answers = people_answers(judgements, "in")
    votes = [
        j for j in judgements if (j.fold, j.grasped, j.target) == ("dev", "062_dice", "065-d_cups")
    ]
    if votes:
        yes = sum(j.answer == "in" for j in votes)
        assert answers[("dev", "062_dice", "065-d_cups")] == int(2 * yes > len(votes))
    folds = {f: robot.get(f, "on") for f in EVAL_FOLDS}
    records = people_records("robotpairs", judgements, folds, "on")
    assert [r.fold for r in records] == ["dev", "test"]
    for record in records:
        answered = record.details["people"]
        assert answered["pairs_answered"] == answered["pairs"]  # all answered
        assert record.honest is not None
        assert 0.5 < record.honest.mean < 1


def test_linear_row_chooses_its_penalty_on_dev(
    prior_pairs: RobotPairs, physical: PhysicalData
) -> None:
    from inon.experiments.engine.spec import LINEAR_ROW
    from inon.experiments.tables.linear import L2_GRID, linear_features, linear_records

    folds = {f: prior_pairs.get(f, "in") for f in FOLDS}
    features = linear_features(physical, folds["train"])
    assert features.shape == (len(folds["train"]), GEOMETRY_DIM + 2)
    assert features[:, -2:].min() >= -1 and features[:, -2:].max() <= 1  # 2 x share - 1
    records = linear_records("robotpairs", physical, "in", folds)
    assert [r.fold for r in records] == ["dev", "test"]
    dev = records[0]
    chosen = dev.details["linear"]
    assert dev.row == LINEAR_ROW and chosen["chosen_on"] == "dev"
    grid = {
        (balanced, float(k)): v
        for balanced, key in ((False, "dev_accuracy_by_l2"), (True, "dev_accuracy_by_l2_balanced"))
        for k, v in chosen[key].items()
    }
    assert {l2 for _, l2 in grid} == set(L2_GRID) and len(grid) == 2 * len(L2_GRID)
    best = max(grid.values())
    assert dev.honest is not None
    assert dev.honest.mean == best  # the chosen setting has the best dev accuracy
    # ties: the stronger penalty, then no weighting
    assert (chosen["l2"], not chosen["balanced"]) == max(
        (l2, not balanced) for (balanced, l2), v in grid.items() if v == best
    )
    for record in records:
        assert record.honest == record.paper_protocol
        assert record.honest is not None
        assert record.pairs is not None and record.predictions is not None
        labels = [p[2] for p in record.pairs]
        hits = [int(a == b) for a, b in zip(record.predictions[0], labels, strict=True)]
        assert record.honest.mean == sum(hits) / len(hits)
    with pytest.raises(PhysicalDataError, match="geometry features and the prior"):
        linear_records("robotpairs", PhysicalData(physical.geometry), "in", folds)


def test_linear_rows_of_each_feature_set_and_the_ablation_table(
    ycb_root: Path, prior_pairs: RobotPairs, physical: PhysicalData
) -> None:
    from inon.experiments.tables.ablation_table import ablation_markdown
    from inon.experiments.tables.linear import FEATURE_SETS, linear_features, linear_records

    folds = {f: prior_pairs.get(f, "in") for f in FOLDS}
    widths = {f: linear_features(physical, folds["train"], f).shape[1] for f in FEATURE_SETS}
    assert widths == {"G": GEOMETRY_DIM, "P": 2, "G+P": GEOMETRY_DIM + 2}
    records = []
    for features in FEATURE_SETS:
        found = linear_records("robotpairs", physical, "in", folds, features=features)
        assert {r.row for r in found} == {
            "G+P linear" if features == "G+P" else f"{features} linear"
        }
        assert found[0].details["linear"]["targets"] == "labels"
        records += found
    with pytest.raises(PhysicalDataError, match="'P linear' needs"):
        linear_records("robotpairs", PhysicalData(physical.geometry), "in", folds, features="P")
    # Soft targets: the crowd's vote shares of All Pairs train pairs (a few of each fold;
    # G alone needs no prior).
    all_pairs = load_all_pairs(ycb_root)
    small = {f: all_pairs.get(f, "in")[:40] for f in FOLDS}
    soft = linear_records("allpairs", physical, "in", small, features="G", soft=True)
    assert soft[0].row == "G linear soft"
    assert soft[0].details["linear"]["targets"] == "crowd vote shares"
    text = ablation_markdown(records + soft, "inon experiment ablation")
    assert "| G linear | " in text and "| P linear | " in text and "| G linear soft | " in text
    assert "`inon experiment ablation`" in text


def test_a_context_can_leave_the_learned_physical_rows_out(
    ycb_root: Path,
    objects: ObjectTable,
    embeddings: ObjectEmbeddings,
    prior_pairs: RobotPairs,
    physical: PhysicalData,
) -> None:
    from dataclasses import replace

    from inon.experiments.engine.context import ExperimentContext
    from inon.experiments.engine.pretraining import allpairs_rows
    from inon.experiments.engine.spec import ALLPAIRS_ROWS, ROBOT_NO_EGO_ROWS
    from inon.experiments.tables.objectdata_jobs import robot_rows

    all_pairs = load_all_pairs(ycb_root)
    ctx = ExperimentContext(objects, all_pairs, prior_pairs, embeddings, "digest", physical)
    assert set(ALLPAIRS_PHYSICAL_ROWS) <= set(allpairs_rows(ctx))  # the data is there
    assert set(ROBOT_PHYSICAL_ROWS) <= set(robot_rows(ctx))
    assert "physical_rows" not in ctx.metadata()  # earlier results keep their stage keys
    paper_only = replace(ctx, physical_rows=False)
    assert allpairs_rows(paper_only) == ALLPAIRS_ROWS
    assert robot_rows(paper_only) == ROBOT_NO_EGO_ROWS
    assert paper_only.metadata()["physical_rows"] is False  # a new key: no stale resume
