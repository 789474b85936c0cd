"""`inon reproduce` end to end on a small trial dataset (1 seed, 1 epoch): every stage's
output, and a second run that resumes instead of recomputing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from inon.reproduce import ReproduceConfig, reproduce, summary_lines


@pytest.fixture()
def cache(monkeypatch: pytest.MonkeyPatch, embeddings_cache_root: Path, ycb_root: Path) -> Path:
    """INON_CACHE with the session's embeddings and the data installed (from the mirror)."""
    monkeypatch.setenv("INON_CACHE", str(embeddings_cache_root))
    return embeddings_cache_root


def test_reproduce_runs_every_stage_then_resumes(
    cache: Path, ycb_root: Path, small_trials: Path, tmp_path: Path
) -> None:
    out = tmp_path / "results"
    config = ReproduceConfig(
        out=out,
        trials=small_trials,
        mirror=ycb_root,
        workers=1,
        seeds=1,
        epochs=1,
        learning_curve=False,  # tested in tests/experiments (it would simulate every pair)
        prior_drops=0,  # tests/sim/test_physics_prior.py, tests/experiments/test_physical.py
    )
    said: list[str] = []
    rows: list[str] = []
    totals: list[int] = []
    log = reproduce(config, say=said.append, on_row=rows.append, on_row_total=totals.append)
    # one line per stage run, with its time
    assert any(
        line.startswith("Table A1 (All Pairs) and the All Pairs pretraining: ")
        and line.endswith(" s")
        for line in said
    )
    # every experiment stage said how many rows it runs before running them
    assert len(totals) == 3 and sum(totals) == len(rows) > 0
    assert log.done == [
        "data",
        "encode",
        "allpairs",
        "robotpairs_no_ego",
        "robotpairs_ego",
        "calibration",
        "report",
    ]
    for name in ("allpairs", "robotpairs_no_ego", "robotpairs_ego"):
        doc = json.loads((out / f"{name}.json").read_text())
        assert doc["meta"]["train_config"]["seeds"] == [1]
        assert (out / f"{name}.md").exists()
    ego = json.loads((out / "robotpairs_ego.json").read_text())
    assert ego["meta"]["labels"] == "robot"
    # without --full the learned geometry / prior / soft rows are left out (and say so)
    assert json.loads((out / "allpairs.json").read_text())["meta"]["physical_rows"] is False
    # By default Table II's rows and Table A2's rows without egocentric input (--full: all)
    ego_rows = {record["row"] for record in ego["records"]}
    assert {"Ego", "Ego+L+V", "Ego+L+V pre", "Ego att", "L", "L+V pre"} <= ego_rows
    assert not {"Ego+L", "Ego+V", "Ego+L pre", "Ego+V pre"} & ego_rows
    assert set(ego["meta"]["rows"]) == ego_rows - {"MC", "Random"}
    assert (
        "Rows not run here: Ego+L, Ego+L pre, Ego+V, Ego+V pre"
        in (out / "robotpairs_ego.md").read_text()
    )
    calibration = json.loads((out / "calibration.json").read_text())
    assert set(calibration["relations"]) == {"in", "on"}
    assert (out / "model" / "in.safetensors").exists()
    html = (out / "report.html").read_text()
    assert "Table II" in html and "data:image/png;base64," in html
    sections = json.loads((out / "report.json").read_text())["sections"]
    summary = summary_lines(out, 754.4)
    assert summary[0] == f"report: {out / 'report.html'} (and {out / 'report.md'})"
    assert summary[1] == "Table II, test, IN / ON: ours (honest protocol) vs the paper's"
    ego_line = next(line for line in summary if line.startswith("  Ego "))
    assert ego_line.endswith("paper .77 / .53")  # the paper's Table II, test
    assert summary[-1] == "wall time: 12 min 34 s"
    again = reproduce(config, say=said.append)
    # the rerun's report is the first run's (before, it listed reproduce.json, written after
    # the first report, under "Other results")
    assert json.loads((out / "report.json").read_text())["sections"] == sections
    assert set(again.skipped) == {"allpairs", "robotpairs_no_ego", "robotpairs_ego", "calibration"}
    assert "Table A1 (All Pairs): already done" in said
    assert any(line.startswith("learning curve (sim to real): skipped") for line in said)


def test_reproduce_rejects_a_folder_that_is_no_dataset(
    cache: Path, ycb_root: Path, tmp_path: Path
) -> None:
    from inon.errors import InonError

    config = ReproduceConfig(
        out=tmp_path / "r", trials=tmp_path, mirror=ycb_root, seeds=1, epochs=1, workers=1
    )
    with pytest.raises(InonError):
        reproduce(config, say=lambda _: None)
