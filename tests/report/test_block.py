"""A page's figures block is written from one results folder, against goals read from a file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from inon.report.block import BEGIN, END, Goals, update_block
from inon.report.errors import ReportError

GOALS = Goals(0.92, 0.80, 0.62, 0.90, 0.86, 0.93, 0.85)


@pytest.fixture
def results(tmp_path: Path) -> Path:
    """An empty results folder."""
    folder = tmp_path / "results"
    folder.mkdir()
    return folder


def _record(row: str, relation: str, mean: float, reading: str | None = None) -> dict:
    stats = {"mean": mean, "std": 0.01, "per_seed": [mean]}
    record = {
        "table": "robotpairs",
        "fold": "test",
        "row": row,
        "relation": relation,
        "paper_protocol": stats,
        "honest": stats,
        "paper": None,
        "train_accuracy": {"at_dev_epoch": {"mean": 0.9 if row != "G" else 0.7}},
        "curves": {},
    }
    if reading:
        record["on_reading"] = reading
    return record


def _write_robot_pairs(results: Path, records: list[dict]) -> None:
    """RESULTS/robotpairs_no_ego.json holding `records`, as the experiment writes it."""
    document = {"experiment": "robotpairs_no_ego", "meta": {}, "records": records}
    (results / "robotpairs_no_ego.json").write_text(json.dumps(document))


def test_readme_block_comes_from_the_results(tmp_path: Path, results: Path) -> None:
    robot = [
        _record("L+V+G+P pre", "in", 0.931, "both"),
        _record("L+V+G+P pre", "on", 0.61, "labelled"),
        _record("L+V+G+P pre", "on", 0.83, "paper"),
        _record("G", "in", 0.7, "both"),
    ]
    _write_robot_pairs(results, robot)
    agreement = {
        "agreement": [
            {"fold": "all", "relation": "in", "on_reading": "both", "agreement": 0.911},
            {"fold": "all", "relation": "on", "on_reading": "paper", "agreement": 0.819},
        ]
    }
    (results / "sim_agreement.json").write_text(json.dumps(agreement))
    readme = tmp_path / "README.md"
    readme.write_text(f"# inon\n\nbefore\n\n{BEGIN}\nold figures\n{END}\n\nafter\n")
    assert update_block(results, readme, GOALS)
    text = readme.read_text()
    assert "old figures" not in text and text.startswith("# inon\n\nbefore")
    assert text.rstrip().endswith("after")
    assert "| Robot Pairs IN >= .92 | 0.93 | reached |" in text
    assert "| Robot Pairs ON >= .80, paper's reading | 0.83 | reached |" in text
    assert "| Robot Pairs ON >= .62, as labelled | 0.61 | not reached |" in text
    assert "| All Pairs IN >= .90 | — | not measured |" in text
    assert "IN >= .93 (paper's reading) | 0.91 | not reached |" in text
    assert "below: robotpairs_no_ego G IN 0.70" in text
    assert not update_block(results, readme, GOALS)  # the same results: nothing to change
    # The deterministic ablation joins the block when the folder holds it.
    ablation = [
        {**_record("P linear", "in", 0.85, "both"), "fold": "dev", "linear": {}},
        {**_record("P linear", "on", 0.79, "paper"), "fold": "dev", "linear": {}},
        {**_record("G linear", "on", 0.80, None), "table": "allpairs", "fold": "dev"},
    ]
    (results / "ablation.json").write_text(
        json.dumps(
            {
                "experiment": "ablation",
                "meta": {"command": "inon experiment ablation"},
                "records": ablation,
            }
        )
    )
    assert update_block(results, readme, GOALS)
    text = readme.read_text()
    assert "Ablation: logistic regressions on G, P and G+P" in text
    assert "| P linear | 0.85 | — | 0.79 | — | — | — |" in text
    assert "| G linear | — | 0.80 | — | — |" in text


def test_a_miss_that_rounds_up_to_the_goal_is_not_reached(tmp_path: Path, results: Path) -> None:
    robot = [
        _record("L+V+G+P pre", "in", 0.915, "both"),
        _record("L+V+G+P pre", "on", 0.80, "paper"),
    ]
    _write_robot_pairs(results, robot)
    readme = tmp_path / "README.md"
    readme.write_text(f"# inon\n\n{BEGIN}\n{END}\n")
    assert update_block(results, readme, GOALS)
    text = readme.read_text()
    assert "| Robot Pairs IN >= .92 | 0.92 | not reached (0.915) |" in text
    assert "| Robot Pairs ON >= .80, paper's reading | 0.80 | reached |" in text


def test_a_readme_without_the_block_is_named(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("# no block\n")
    (tmp_path / "r").mkdir()
    with pytest.raises(ReportError, match="no figures block"):
        update_block(tmp_path / "r", readme, GOALS)


def test_the_cross_validated_rows_get_their_own_choice(tmp_path: Path, results: Path) -> None:
    # Of the rows chosen by cross-validation, the best CV figure (their dev cell) picks the
    # row whose test figure is reported; their CV figures never enter the dev-chosen line.
    cv = {"chosen_on": "cv over train+dev"}

    def cell(row: str, fold: str, mean: float, linear: dict) -> dict:
        record = {**_record(row, "in", mean, "both"), "fold": fold, "linear": linear}
        del record["curves"]
        return record

    robot = [
        cell("G+P linear", "dev", 0.80, {"chosen_on": "dev"}),
        cell("G+P linear", "test", 0.90, {"chosen_on": "dev"}),
        cell("G+P linear cv", "dev", 0.95, cv),
        cell("G+P linear cv", "test", 0.85, cv),
        cell("G+P correction cv", "dev", 0.93, cv),
        cell("G+P correction cv", "test", 0.97, cv),
    ]
    _write_robot_pairs(results, robot)
    readme = tmp_path / "README.md"
    readme.write_text(f"{BEGIN}\n{END}\n")
    assert update_block(results, readme, GOALS)
    text = readme.read_text()
    assert (
        "| Robot Pairs IN >= .92, the linear row with the best cross-validated accuracy | 0.85 "
        "| not reached | `robotpairs_no_ego.json`, row G+P linear cv (chosen by CV" in text
    )
    assert (
        "best dev accuracy | 0.90 | not reached | `robotpairs_no_ego.json`, row G+P linear ("
        in text
    )
    assert "| G+P correction cv | 0.97 | — | — |" in text
    assert "| L+V+G+P correction |" not in text  # rows the folder lacks are left out


def test_one_epoch_for_all_seeds_is_chosen_on_their_mean_dev_curve(
    tmp_path: Path, results: Path
) -> None:
    record = _record("L+V+G+P pre", "in", 0.9, "both")
    # Seeds' dev curves: mean .6, .75, .7 -> epoch 2 for both seeds (each seed's own dev
    # choice would be epochs 2 and 3); test there: (.2 + .5) / 2.
    record["curves"] = {
        "dev": [[0.5, 0.9, 0.6], [0.7, 0.6, 0.8]],
        "test": [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]],
    }
    _write_robot_pairs(results, [record])
    readme = tmp_path / "README.md"
    readme.write_text(f"{BEGIN}\n{END}\n")
    assert update_block(results, readme, GOALS)
    assert (
        "| Robot Pairs IN >= .92, one epoch for all seeds (the best mean dev accuracy: epoch 2) "
        "| 0.35 | not reached | `robotpairs_no_ego.json`, row L+V+G+P pre, its curves |"
    ) in readme.read_text()


def test_goals_are_read_from_a_file_and_checked(tmp_path: Path, results: Path) -> None:
    path = tmp_path / "goals.json"
    doc = {
        "robot_pairs": {"in": 0.5, "on_paper": 0.6, "on_labelled": 0.7},
        "all_pairs": {"in": 0.8, "on": 0.9},
        "sim_agreement": {"in": 0.95, "on": 0.99},
    }
    path.write_text(json.dumps(doc))
    assert Goals.load(path) == Goals(0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)
    _write_robot_pairs(results, [_record("L+V+G+P pre", "in", 0.55, "both")])
    page = tmp_path / "page.md"
    page.write_text(f"{BEGIN}\n{END}\n")
    assert update_block(results, page, Goals.load(path))
    assert "| Robot Pairs IN >= .50 | 0.55 | reached |" in page.read_text()
    doc["all_pairs"] = {"in": 1.5, "on": 0.9}
    path.write_text(json.dumps(doc))
    with pytest.raises(ReportError, match="between 0 and 1"):
        Goals.load(path)
    path.write_text("{}")
    with pytest.raises(ReportError, match="not a goals file"):
        Goals.load(path)


def test_the_projects_goals_file_loads() -> None:
    goals = Goals.load(Path(__file__).parents[2] / "benchmarks" / "goals.json")
    assert goals.robot_in == 0.92 and goals.agreement_on == 0.85
