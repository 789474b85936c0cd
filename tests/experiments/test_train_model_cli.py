"""`inon experiment train-model` prints a short summary; every missing pair goes to a file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from typer.testing import CliRunner

from inon.cli import app


def test_train_model_prints_counts_and_writes_the_missing_pairs_to_a_file(
    small_trials: Path,
    ycb_root: Path,
    cli_cache: Path,
    tmp_path: Path,
) -> None:
    model = tmp_path / "model"
    arguments = ["experiment", "train-model", "--trials", str(small_trials), "--model"]
    arguments += [str(model), "--row", "Ego", "--epochs", "1", "--root", str(ycb_root)]
    result = CliRunner().invoke(app, arguments)
    assert result.exit_code == 0, result.output
    assert " + " not in result.stdout  # no "grasped + target" list of missing pairs
    assert len(result.stdout) < 10_000
    assert "abstention_test" not in result.stdout and "train_config" not in result.stdout
    assert result.stdout.count("\n") < 80  # the gist, not the tables
    full = json.loads((model / "training_summary.json").read_text())
    printed = json.loads(result.stdout)

    def missing(value: object) -> list[Any]:
        if isinstance(value, dict):
            found = [value["missing"]] if "missing" in value else []
            return found + [m for v in value.values() for m in missing(v)]
        if isinstance(value, list):
            return [m for v in value for m in missing(v)]
        return []

    lists, counts = missing(full), missing(printed)
    assert lists and all(isinstance(m, list) for m in lists)
    assert counts == [len(m) for m in lists] and sum(counts) > 100
    assert "training_summary.json" in result.stderr
    assert "abstention_test" in (model / "training_summary.json").read_text()  # in the file
