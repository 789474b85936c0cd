from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from inon.cli import app
from inon.trials import TrialDataset
from trialcases import make_trial


def test_info_summarises_pairs_labels_sizes_and_sources(tmp_path: Path) -> None:
    dataset = TrialDataset.create(tmp_path / "ds")
    dataset.add_many(
        [
            make_trial(trial=0, height=8, width=8, label_in=1, source="rosbag:/b/x#y#0.bag"),
            make_trial(trial=1, height=8, width=8, label_in=0, source="rosbag:/b/x#y#1.bag"),
            make_trial(target="077_rubiks_cube", height=8, width=8, label_in=None),
        ]
    )
    runner = CliRunner()
    result = runner.invoke(app, ["trials", "info", str(tmp_path / "ds")])
    assert result.exit_code == 0, result.output
    assert "pairs       2" in result.output and "trials      3" in result.output
    assert "1 pair(s) with 1, 1 pair(s) with 2" in result.output
    assert "rosbag: 2, sim: 1" in result.output
    result = runner.invoke(app, ["trials", "info", "--json", str(tmp_path / "ds")])
    summary = json.loads(result.output)
    assert summary["label_in"] == {"1": 1, "0": 1, "unknown": 1}
    assert summary["label_on"] == {"0": 3} and summary["frame_sizes"] == {"8x8": 3}


def test_info_on_a_missing_dataset_prints_one_error_line(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["trials", "info", str(tmp_path / "nothing")])
    assert result.exit_code == 1
    assert result.output.strip().startswith("error: ") and "index.json is missing" in result.output
