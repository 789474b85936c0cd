"""`inon data ...` end to end through the CLI."""

from __future__ import annotations

import shutil
from pathlib import Path

from typer.testing import CliRunner

from inon.cli import app

runner = CliRunner()


def test_fetch_stats_and_verify(ycb_root: Path, tmp_path: Path) -> None:
    dest = tmp_path / "data"
    result = runner.invoke(app, ["data", "fetch", "--mirror", str(ycb_root), "--root", str(dest)])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["data", "stats", "--root", str(dest)])
    assert result.exit_code == 0, result.output
    assert "| dev | 20 | 5 | 47 | 58 | 100 | 400 |" in result.output
    assert "196 (paper 191)" in result.output
    assert runner.invoke(app, ["data", "verify", "--root", str(dest)]).exit_code == 0
    (dest / "data/all_data.json").write_bytes(b"{}")
    result = runner.invoke(app, ["data", "verify", "--root", str(dest)])
    assert result.exit_code == 1 and "all_data.json" in result.output


def test_corrupted_mirror_file_fails_the_fetch(ycb_root: Path, tmp_path: Path) -> None:
    mirror = tmp_path / "mirror"
    shutil.copytree(ycb_root, mirror)
    target = mirror / "src/predatabase.csv"
    target.write_bytes(target.read_bytes()[:-1] + b"!")
    dest = tmp_path / "data"
    result = runner.invoke(app, ["data", "fetch", "--mirror", str(mirror), "--root", str(dest)])
    assert result.exit_code == 1
    assert "src/predatabase.csv" in result.output and "sha256" in result.output
    assert not (dest / "src/predatabase.csv").exists()
    assert (dest / "data/all_data.json").exists()


def test_stats_on_missing_data_is_one_clear_error(tmp_path: Path) -> None:
    result = runner.invoke(app, ["data", "stats", "--root", str(tmp_path)])
    assert result.exit_code == 1
    assert "error:" in result.output and "3class_object_split.json" in result.output
