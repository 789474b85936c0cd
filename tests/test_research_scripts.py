"""The research notes' scripts (docs/research, docs/example) run on their data and print or
write what their pages quote."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EGO = REPO / "docs" / "research" / "egocentric-attention"


def _run(script: Path, *args: str, cache: Path | None = None) -> str:
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    if cache is not None:
        env["INON_CACHE"] = str(cache)
    found = subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, env=env
    )
    assert found.returncode == 0, found.stderr[-2000:]
    return found.stdout


def test_pretrain_choose_picks_the_joint_model_for_att_on() -> None:
    # the figures docs/research/egocentric-attention.md quotes: M_att ON, joint, dev-chosen
    out = _run(EGO / "pretrain_choose.py", str(EGO / "joint_large_3011997ff0_att_on.json"))
    assert "| joint (chosen) | 0.955 ± 0.021 | 0.933 ± 0.020 |" in out
    out = _run(EGO / "pretrain_choose.py", str(EGO / "joint_large_3011997ff0_ego_on.json"))
    assert "| scratch (chosen) | 0.952 ± 0.007 | 0.846 ± 0.030 |" in out


def test_mouth_cells_counts_each_target_of_a_trial_set(
    small_trials: Path, embeddings_cache_root: Path
) -> None:
    out = _run(EGO / "mouth_cells.py", str(small_trials), cache=embeddings_cache_root)
    lines = out.splitlines()
    assert lines[0].split() == ["fold", "target", "pairs", "min", "mean", "max"]
    assert {line.split()[0] for line in lines[1:]} == {"train", "dev", "test"}


def test_trials_to_bags_writes_a_bag_and_a_label_per_trial(
    small_trials: Path, tmp_path: Path
) -> None:
    pytest.importorskip("rosbags")
    bags, labels = tmp_path / "bags", tmp_path / "labels.csv"
    _run(REPO / "docs" / "example" / "trials_to_bags.py", str(small_trials), str(bags), str(labels))
    written = sorted(p.name for p in bags.iterdir())
    assert len(written) == 36 and all(name.endswith(".bag") for name in written)  # 18 pairs x 2
    assert labels.read_text().splitlines()[0].startswith("grasped,target,trial")
    assert len(labels.read_text().splitlines()) == 37
