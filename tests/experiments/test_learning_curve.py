"""The sim-to-real learning curve: pretrain M_ego on one trial set, fine-tune on n pairs of
another, beside training from scratch; and its report section."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from typer.testing import CliRunner

from inon.cli import app
from inon.data import ObjectTable, load_all_pairs, load_robot_pairs
from inon.experiments.config import TrainConfig
from inon.experiments.context import ExperimentContext
from inon.experiments.learning_curve import first_pairs, run_learning_curve
from inon.features import ObjectEmbeddings
from inon.report import build_report
from inon.train.loop import Examples


def test_first_pairs_keeps_whole_pairs_in_order() -> None:
    groups = torch.tensor([0, 0, 1, 1, 2, 2, 3])
    examples = Examples({"x": torch.arange(7.0)[:, None]}, torch.zeros(7, dtype=torch.long), groups)
    subset = first_pairs(examples, 2, order=torch.tensor([3, 1, 0, 2]).numpy())
    assert subset.groups.tolist() == [1, 1, 3]
    assert subset.inputs["x"].flatten().tolist() == [2.0, 3.0, 6.0]


def test_learning_curve_points_and_report(
    small_trials: Path,
    objects: ObjectTable,
    embeddings: ObjectEmbeddings,
    ycb_root: Path,
    tmp_path: Path,
) -> None:
    ctx = ExperimentContext(
        objects, load_all_pairs(ycb_root), load_robot_pairs(ycb_root), embeddings, "digest"
    )
    result = run_learning_curve(
        small_trials,
        small_trials,
        ctx=ctx,
        config=TrainConfig(seeds=(1, 2), epochs=2),
        sizes=(2, 4, 100),
        relations=("in",),
    )
    points = result["points"]
    assert [p["pairs"] for p in points] == [2, 4, 6]  # 100 is capped at the 6 train pairs
    for point in points:
        for key in ("scratch", "pretrained"):
            assert 0.0 <= point[key]["mean"] <= 1.0 and len(point[key]["per_seed"]) == 2
    out = tmp_path / "results"
    out.mkdir()
    (out / "learning_curve.json").write_text(json.dumps(result))
    md_path, html_path = build_report(out)
    assert "Sim-to-real learning curve" in md_path.read_text()
    assert "learning-curve.png" in md_path.read_text()
    with pytest.raises(Exception, match="sizes"):
        run_learning_curve(small_trials, small_trials, ctx=ctx, sizes=(0,))


def test_learning_curve_cli_rejects_bad_sizes(small_trials: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app,
        [
            "experiment",
            "learning-curve",
            "--pretrain",
            str(small_trials),
            "--finetune",
            str(small_trials),
            "--sizes",
            "ten",
            "--out",
            str(tmp_path),
        ],
    )
    assert result.exit_code == 2 and "comma-separated integers" in result.output
