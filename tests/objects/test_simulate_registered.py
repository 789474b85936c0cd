"""Registered objects with geometry are simulator catalog entries: `inon sim run` takes a pairs
CSV naming them beside the paper's objects."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from inon.cli import app
from inon.objects import ObjectTable
from inon.trials import TrialDataset
from registrycases import simulable_registry


def test_sim_run_drops_a_registered_object_into_a_registered_bin(
    tmp_path: Path, objects: ObjectTable
) -> None:
    registry, _ = simulable_registry(tmp_path, objects)
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("grasped,target\nwidget,lab_bin\n061_foam_brick,lab_bin\n")
    out = tmp_path / "ds"
    arguments = ["sim", "run", "--pairs", str(pairs), "--trials", "1", "--out", str(out)]
    result = CliRunner().invoke(app, [*arguments, "--registry", str(registry.path)])
    assert result.exit_code == 0, result.output
    rows = {(r["grasped"], r["target"]): r for r in TrialDataset.open(out).index}
    assert set(rows) == {("widget", "lab_bin"), ("061_foam_brick", "lab_bin")}
    # a small block dropped from above the middle of a wide bin lands in it
    assert rows[("widget", "lab_bin")]["label_in"] == 1

    pairs.write_text("flat_thing,lab_bin\n")
    result = CliRunner().invoke(
        app, [*arguments[:-1], str(tmp_path / "ds2"), "--registry", str(registry.path)]
    )
    assert result.exit_code == 1
    assert "registered without geometry" in result.output
    assert len(result.output.strip().splitlines()) == 1
