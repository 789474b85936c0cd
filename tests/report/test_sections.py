"""Sections with missing inputs are left out with a note; the pieces they are drawn from."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from inon.records import Record, Stats, records_from_json
from inon.report import ReportError, build_report
from inon.report.cli import app
from inon.report.figures import confusion_counts
from inon.report.render import html_table
from inon.report.sections import sample_keys
from inon.report.tables import beat_count, beats_paper, results_table
from inon.trials import TrialDataset


def test_missing_results_and_dataset_leave_sections_out_with_a_note(results_dir: Path) -> None:
    (results_dir / "robotpairs_ego.json").unlink()
    (results_dir / "robotpairs_no_ego.json").unlink()
    md_path, html_path = build_report(results_dir, data_root=None)
    markdown, page = md_path.read_text(), html_path.read_text()
    assert "## Table A1 — object data on All Pairs" in markdown
    assert (
        "_Omitted: no robotpairs_ego.json in the results folder (run `inon experiment " in markdown
    )
    assert "_Omitted: no trial dataset given" in markdown
    assert (
        "[Table III — where the object data changes the answer](#table-iii) (omitted)" in markdown
    )
    assert page.count("class='omitted'") == markdown.count("_Omitted:")
    summary = json.loads((results_dir / "report.json").read_text())
    assert [s["experiment"] for s in summary["sources"]] == ["allpairs"]


def test_a_later_analysis_file_shows_up_under_other_results(results_dir: Path) -> None:
    (results_dir / "ablation_notes.json").write_text(json.dumps({"bins": [0.1], "ece": 0.02}))
    md_path, _ = build_report(results_dir, trials=None)
    other = md_path.read_text().split("## Other results")[1]
    assert "`ablation_notes.json`: bins, ece" in other


def test_rebuilding_drops_figures_the_report_no_longer_shows(
    results_dir: Path, trials_dir: Path
) -> None:
    (results_dir / "robotpairs_ego.json").unlink()  # (fewer figures: a faster test)
    build_report(results_dir, trials=trials_dir)
    stale = results_dir / "figures" / "bars-table-a2-no-ego.png"
    assert stale.is_file()
    (results_dir / "robotpairs_no_ego.json").unlink()
    build_report(results_dir, trials=trials_dir)
    assert not stale.exists() and (results_dir / "figures" / "bars-table-a1.png").is_file()


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ('{"experiment": "x", "records": [{"table": "t"}]}', "record 0 has no 'fold'"),
        (
            '{"experiment": "x", "records": [{"table": "t", "fold": "dev", "row": "L", '
            '"relation": "in", "paper_protocol": {"mean": "high"}}]}',
            "paper_protocol: expected",
        ),
        (
            '{"experiment": "x", "records": [{"table": "t", "fold": "dev", "row": "L", '
            '"relation": "in", "paper_protocol": {"mean": 0.5, "std": 0}, "pairs": '
            '[["a", "b", 1]], "predictions": [[1, 0]]}]}',
            "seed 0 has 2 predictions for 1 pairs",
        ),
    ],
)
def test_malformed_records_are_refused_naming_file_and_record(
    results_dir: Path, content: str, message: str
) -> None:
    bad = results_dir / "x.json"
    bad.write_text(content)
    with pytest.raises(ReportError, match=message) as raised:
        build_report(results_dir)
    assert raised.value.path == bad
    assert not (results_dir / "report.md").exists()  # nothing half-built is written


def test_an_explicit_trials_path_that_is_not_a_dataset_is_an_error(
    results_dir: Path, tmp_path: Path
) -> None:
    with pytest.raises(Exception, match="index.json"):
        build_report(results_dir, trials=tmp_path / "nothing")


def test_beating_the_paper_is_judged_at_the_shown_precision_and_not_for_baselines() -> None:
    assert beats_paper(Stats(0.786, 0.0), (0.78, 0.01)) is True
    assert beats_paper(Stats(0.784, 0.0), (0.78, 0.01)) is False
    assert beats_paper(Stats(0.9, 0.0), None) is None
    records = records_from_json(
        [
            {
                "table": "robotpairs",
                "fold": "test",
                "row": row,
                "relation": "in",
                "paper": [0.5, 0.1],
                "paper_protocol": {"mean": mean, "std": 0.01},
                "honest": {"mean": 0.4, "std": 0.0},
            }
            for row, mean in (("Ego", 0.61), ("L", 0.3), ("Random", 0.7))
        ]
    )
    assert beat_count(records) == (1, 2)
    page = html_table(results_table(records))
    assert page.count("class='num beat'") == 1 and "+0.11" in page


def test_confusion_counts_sum_over_seeds() -> None:
    record = Record(
        "allpairs",
        "test",
        "L",
        "in",
        Stats(0.5, 0.0),
        pairs=(("a", "b", 1), ("c", "d", 0), ("e", "f", 1)),
        predictions=((1, 0, 0), (1, 1, 1)),
    )
    assert confusion_counts(record).tolist() == [[1, 1], [1, 3]]


def test_sample_trials_cover_each_outcome(trials_dir: Path) -> None:
    dataset = TrialDataset.open(trials_dir)
    keys = sample_keys(dataset, count=6)
    assert len(keys) == len(set(keys)) == 6
    rows = {row["key"]: row for row in dataset.index}
    kinds = {
        "in" if rows[k]["label_in"] == 1 else "on" if rows[k]["label_on"] == 1 else "neither"
        for k in keys
    }
    assert kinds == {"in", "on", "neither"}
    assert sample_keys(dataset, count=6) == keys


def test_cli_builds_and_reports_errors_on_one_line(
    results_dir: Path, trials_dir: Path, ycb_root: Path, tmp_path: Path
) -> None:
    for name in ("robotpairs_ego.json", "robotpairs_no_ego.json"):  # a faster build
        (results_dir / name).unlink()
    runner = CliRunner()
    result = runner.invoke(
        app, ["build", str(results_dir), "--trials", str(trials_dir), "--root", str(ycb_root)]
    )
    assert result.exit_code == 0, result.output
    assert str(results_dir / "report.html") in result.stdout
    empty = tmp_path / "empty"
    empty.mkdir()
    result = runner.invoke(app, ["build", str(empty)])
    assert result.exit_code == 1
    assert result.output.strip().startswith("error: ") and "no results JSON" in result.output
    shutil.rmtree(empty)
    assert "--trials" in runner.invoke(app, ["build", "--help"]).output


def test_tables_on_trial_labels_warn_that_the_paper_ran_another_task(tmp_path: Path) -> None:
    """Pairs labelled by their own trials (simulated physics) are not the paper's task."""
    record = {
        "table": "robotpairs",
        "fold": "test",
        "row": "Ego",
        "relation": "in",
        "paper_protocol": {"mean": 0.9, "std": 0.0, "per_seed": [0.9]},
        "honest": {"mean": 0.9, "std": 0.0, "per_seed": [0.9]},
        "paper": [0.77, 0.05],
    }
    for labels, warned in (("trials", True), ("robot", False)):
        folder = tmp_path / labels
        folder.mkdir()
        doc = {"experiment": "robotpairs_ego", "meta": {"labels": labels}, "records": [record]}
        (folder / "robotpairs_ego.json").write_text(json.dumps(doc))
        md_path, _ = build_report(folder)
        assert ("not by the real robot" in md_path.read_text()) is warned


def test_agreement_and_calibration_sections(tmp_path: Path) -> None:
    agreement = {
        "experiment": "sim_agreement",
        "agreement": [
            {"fold": "all", "relation": "in", "pairs": 304, "agree": 277, "agreement": 277 / 304},
            {
                "fold": "all",
                "relation": "on",
                "on_reading": "paper",
                "pairs": 315,
                "agree": 270,
                "agreement": 270 / 315,
            },
            {"fold": "all", "relation": "on_top", "pairs": 0, "agree": 0, "agreement": None},
        ],
    }
    abstention = [
        {"threshold": 0.5, "coverage": 1.0, "accuracy": 0.8},
        {"threshold": 0.9, "coverage": 0.0, "accuracy": None},
    ]
    calibration = {
        "experiment": "calibration",
        "relations": {
            "on": {
                "calibration": {
                    "temperature": 1.8,
                    "fitted_on": "dev trials",
                    "ece_test_before": 0.2,
                    "ece_test_after": 0.05,
                    "abstention_test": abstention,
                }
            }
        },
    }
    (tmp_path / "sim_agreement.json").write_text(json.dumps(agreement))
    (tmp_path / "calibration.json").write_text(json.dumps(calibration))
    md = build_report(tmp_path)[0].read_text()
    assert "| IN | both | all | 277/304 | 91.1% |" in md
    assert "| ON | paper | all | 270/315 | 85.7% |" in md
    assert "on_top" not in md.split("## Simulator against the real robot")[1].split("##")[0]
    assert "temperature 1.80" in md and "0.200 before, 0.050 after" in md
    assert "| 0.90 | 0.0% | — |" in md


def test_a_training_curves_band_stays_within_what_it_can_be() -> None:
    from inon.report.figures import curve_band

    losses = np.array([[0.02, 0.01], [0.9, 0.01], [0.03, 0.5]])  # one seed far above the rest
    low, high = curve_band(losses, "train_loss")
    assert (low >= 0).all() and low[0] == 0.0 and high[0] > 0.5
    accuracy = np.array([[0.99, 1.0], [0.5, 1.0]])
    low, high = curve_band(accuracy, "dev")
    assert (high <= 1.0).all() and (low >= 0).all()
