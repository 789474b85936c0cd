"""The object-data experiments on the real data (few seeds and epochs: the code path, the
baselines' exact figures, the pretraining hand-over, and the CLI)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from inon.cli import app
from inon.data import AllPairs, load_all_pairs, load_robot_pairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.pretraining import pretrained_path
from inon.experiments.engine.spec import ALLPAIRS_ROWS, ROBOT_NO_EGO_ROWS, ROBOT_PHYSICAL_ROWS
from inon.experiments.tables.objectdata import (
    allpairs_baselines,
    allpairs_row,
    robot_baselines,
    robot_no_ego_row,
)
from inon.features import ObjectEmbeddings
from inon.models.checkpoint import CheckpointError, load_checkpoint
from inon.objects import ObjectTable
from inon.records import Record, records_from_json

QUICK = TrainConfig(seeds=(1, 2), epochs=2)


@pytest.fixture(scope="module")
def all_pairs(ycb_root: Path) -> AllPairs:
    return load_all_pairs(ycb_root)


def _by(records: list[Record], fold: str, row: str, relation: str) -> Record:
    return next(r for r in records if (r.fold, r.row, r.relation) == (fold, row, relation))


def test_majority_baselines_equal_the_papers(
    all_pairs: AllPairs, ycb_root: Path, objects: ObjectTable
) -> None:
    records = allpairs_baselines(all_pairs, QUICK)
    for fold, relation, paper in [
        ("dev", "in", 0.87),
        ("dev", "on", 0.73),
        ("test", "in", 0.84),
        ("test", "on", 0.83),
    ]:
        assert round(_by(records, fold, "MC", relation).paper_protocol.mean, 2) == paper
    robot = robot_baselines(load_robot_pairs(ycb_root, objects=objects), QUICK)
    for fold, relation, paper in [("dev", "in", 0.32), ("dev", "on", 0.36), ("test", "in", 0.20)]:
        assert round(_by(robot, fold, "MC", relation).paper_protocol.mean, 2) == paper
    # test ON: 20 of our 61 pairs are "no" (.33); the paper's 60 pairs give .32
    assert _by(robot, "test", "MC", "on").paper_protocol.mean == pytest.approx(20 / 61)


def test_allpairs_row_then_pretrained_robot_row(
    embeddings: ObjectEmbeddings,
    all_pairs: AllPairs,
    ycb_root: Path,
    objects: ObjectTable,
    tmp_path: Path,
) -> None:
    lv = ALLPAIRS_ROWS[2]
    records = allpairs_row(embeddings, all_pairs, "in", lv, QUICK, tmp_path, {"note": "t"})
    test = _by(records, "test", "L+V", "in")
    assert test.paper_protocol.per_seed is not None and test.honest is not None
    assert len(test.paper_protocol.per_seed) == 2 and len(test.details["curves"]["dev"][0]) == 2
    assert test.paper == (0.87, 0.02)
    assert 0.5 < test.paper_protocol.mean <= 1.0
    assert test.honest.mean <= test.paper_protocol.mean + 1e-9
    path = pretrained_path(tmp_path, "in", lv)
    _, meta = load_checkpoint(path, expect={"encoders": embeddings.encoders})
    assert meta["seeds"] == [1, 2] and meta["relation"] == "in" and meta["note"] == "t"

    robot = load_robot_pairs(ycb_root, objects=objects)
    lv_pre = next(r for r in ROBOT_NO_EGO_ROWS if r.label == "L+V pre")
    pre = robot_no_ego_row(embeddings, robot, "in", lv_pre, QUICK, tmp_path)
    assert _by(pre, "test", "L+V pre", "in").paper == (0.79, 0.04)
    other = ObjectEmbeddings(
        embeddings.names, embeddings.vision, embeddings.language, "other-vision", "glove-6b-50d"
    )
    with pytest.raises(CheckpointError, match="encoders"):
        robot_no_ego_row(other, robot, "in", lv_pre, QUICK, tmp_path)


def test_cli_robotpairs_no_ego_pretrains_once(
    tmp_path: Path, ycb_root: Path, embeddings_cache_root: Path, embeddings: ObjectEmbeddings
) -> None:
    runner = CliRunner()
    cache = embeddings_cache_root  # the session's embeddings, already computed
    args = [
        "experiment",
        "robotpairs",
        "--no-ego",
        "--seeds",
        "1",
        "--epochs",
        "1",
        "--workers",
        "1",
        "--out",
        str(tmp_path),
        "--root",
        str(ycb_root),
        "--prior-drops",
        "0",  # the prior of all 3362 pairs is minutes of physics: tests/experiments/test_physical
    ]
    env = {"INON_CACHE": str(cache)}
    result = runner.invoke(app, args, env=env)
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "robotpairs_no_ego.json").read_text())
    records = records_from_json(doc["records"])
    geometry_rows = {r.label for r in ROBOT_PHYSICAL_ROWS if not r.prior}
    assert {r.row for r in records} == {r.label for r in ROBOT_NO_EGO_ROWS} | {
        "MC",
        "Random",
        "people",
    } | geometry_rows
    people = [r for r in records if r.row == "people" and r.relation == "in"]
    assert {r.fold for r in people} == {"dev", "test"}  # three people judged dev and test
    # ON under both readings side by side, IN once; the reading named in every record.
    readings = {(r.relation, r.on_reading) for r in records}
    assert readings == {("in", "both"), ("on", "labelled"), ("on", "paper")}
    md = (tmp_path / "robotpairs_no_ego.md").read_text()
    assert "ON as labelled (honest)" in md and "ON, paper's reading (honest)" in md
    train = [r for r in records if r.row == "L+V" and r.fold == "test"]
    assert all(0 <= r.details["train_accuracy"]["at_dev_epoch"]["mean"] <= 1 for r in train)
    assert doc["meta"]["encoders"]["vision"] == "efficientnet-lite0/full"
    assert len(doc["meta"]["data_manifest_sha256"]) == 64
    assert (tmp_path / "allpairs.md").exists() and "| test | L+V pre |" in (
        tmp_path / "robotpairs_no_ego.md"
    ).read_text()
    again = runner.invoke(app, args, env=env)
    assert again.exit_code == 0 and "using All Pairs pretraining" in again.output
    both = runner.invoke(app, ["experiment", "robotpairs", "--out", str(tmp_path)])
    assert both.exit_code == 2 and "exactly one of" in both.output
