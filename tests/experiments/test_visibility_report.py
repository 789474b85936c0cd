"""The visibility report on real simulated trials: summary, mask oracle, label ceiling."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from inon.choices import Relation
from inon.cli import app
from inon.data import load_robot_pairs
from inon.experiments.studies.visibility import (
    PairTruth,
    VisibilityError,
    inside_share,
    label_ceiling,
    visibility_report,
)
from inon.experiments.tables.egocentric import relabel_from_trials
from inon.records import Record, Stats
from inon.sim.runner import SimConfig, run_simulation
from inon.sim.visibility import measure_visibility
from inon.trials import TrialDataset

CONFIG = SimConfig(trials=2, width=64, height=48)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory, ycb_root: Path) -> tuple[Path, Path]:
    robot = load_robot_pairs(ycb_root)
    pairs = [
        (p.grasped, p.target) for f in ("train", "dev", "test") for p in robot.get(f, "in")[:2]
    ]
    folder = tmp_path_factory.mktemp("visibility")
    run_simulation(pairs, folder / "trials", CONFIG)
    records = measure_visibility(pairs, CONFIG)
    path = folder / "visibility.json"
    path.write_text(json.dumps({"trials": [r.to_json() for r in records]}))
    return folder / "trials", path


def test_report_on_simulated_trials(simulated: tuple[Path, Path], ycb_root: Path) -> None:
    trials, visibility = simulated
    robot = relabel_from_trials(TrialDataset.open(trials), load_robot_pairs(ycb_root))
    report = visibility_report(visibility, trials, robot)
    assert report.render == "64x48"
    assert sum(row.trials for row in report.summary) == 12
    for relation in ("in", "on"):
        oracle = report.oracle[relation]
        assert oracle.rule.startswith("if ")
        assert oracle.folds["train"].trials == 4 and oracle.folds["test"].trials == 4
        assert 0.0 <= oracle.folds["test"].pair_accuracy <= 1.0
        # pairs take the majority of their trials' labels, as their predictions are voted
        assert report.ceiling[relation]["test"] == 1.0


def test_ceiling_counts_pairs_whose_trials_disagree() -> None:
    truths = {
        # labelled by the paper's rule (yes when every trial is): 2 of 3 in votes yes
        ("a", "b"): PairTruth("test", 0, (1, 1, 0)),
        ("c", "d"): PairTruth("test", 1, (1, 1, 1)),
        ("e", "f"): PairTruth("test", 0, (0, 0, 1)),
    }
    assert label_ceiling(truths, "test") == pytest.approx(2 / 3)


def test_hidden_object_counts_as_inside() -> None:
    assert inside_share({"grasped_cells": 0, "inside_cells": 0}) == 1.0
    assert inside_share({"grasped_cells": 4, "inside_cells": 1}) == 0.25


def test_bad_file_is_one_clear_error(tmp_path: Path, simulated: tuple[Path, Path]) -> None:
    bad = tmp_path / "vis.json"
    bad.write_text("{}")
    with pytest.raises(VisibilityError, match="not a visibility file"):
        visibility_report(bad, simulated[0], load_robot_pairs(None))
    result = CliRunner().invoke(
        app,
        [
            "experiment",
            "visibility",
            "--visibility",
            str(bad),
            "--trials",
            str(simulated[0]),
            "--out",
            str(tmp_path),
        ],
    )
    assert result.exit_code != 0 and "not a visibility file" in result.output


def test_cli_writes_json_and_markdown(tmp_path: Path, simulated: tuple[Path, Path]) -> None:
    trials, visibility = simulated
    result = CliRunner().invoke(
        app,
        [
            "experiment",
            "visibility",
            "--visibility",
            str(visibility),
            "--trials",
            str(trials),
            "--out",
            str(tmp_path),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "Mask oracle" in (tmp_path / "visibility.md").read_text()
    assert "rule" in json.loads((tmp_path / "visibility.json").read_text())["oracle"]["in"]


def test_mask_tree_finds_a_two_feature_rule() -> None:
    import numpy as np

    from inon.experiments.studies.visibility import fit_mask_tree

    rng = np.random.default_rng(0)
    x = rng.random((200, 3))
    y = ((x[:, 0] >= 0.5) & (x[:, 1] < 0.3)).astype(int)  # inside, and small
    tree = fit_mask_tree(x, y)
    assert np.mean(tree(x) == y) >= 0.98  # greedy, accuracy-driven splits
    assert "inside_share" in tree.describe() and "size_ratio" in tree.describe()


def _two_seed_record(row: str, relation: Relation) -> Record:
    """A test-fold record of `row` with two seeds' predictions of pairs a-b (label 0) and c-d
    (label 1)."""
    return Record(
        "robotpairs",
        "test",
        row,
        relation,
        Stats(0.75, 0.25, (1.0, 0.5)),
        pairs=(("a", "b", 0), ("c", "d", 1)),
        predictions=((1, 1), (0, 1)),
    )


def test_accuracy_by_agreement_splits_unanimous_and_mixed_pairs() -> None:
    from inon.experiments.studies.visibility import accuracy_by_agreement

    truths = {
        ("a", "b"): PairTruth("test", 0, (1, 1, 0)),
        ("c", "d"): PairTruth("test", 1, (1, 1, 1)),
    }
    record = _two_seed_record("Ego att", "on")
    rows = [split.to_json() for split in accuracy_by_agreement([record], truths, "Ego att", "on")]
    assert rows == [
        {"pairs": "trials agree", "count": 1, "accuracy": 1.0},
        {"pairs": "trials disagree", "count": 1, "accuracy": 0.5},
    ]
    with pytest.raises(VisibilityError, match="no per-pair predictions"):
        accuracy_by_agreement([record], truths, "Ego", "on")


def test_a_results_file_is_read_as_checked_records(tmp_path: Path) -> None:
    from inon.experiments.studies.visibility import accuracy_by_visibility, read_result_records

    record = _two_seed_record("Ego", "in")  # pair a right once, pair c twice
    path = tmp_path / "robotpairs_ego.json"
    path.write_text(json.dumps({"experiment": "robotpairs_ego", "records": [record.to_json()]}))
    assert read_result_records(path) == (record,)
    seen = [
        {"grasped": "a", "target": "b", "visible_fraction": 0.1},
        {"grasped": "c", "target": "d", "visible_fraction": 0.9},
    ]
    bins = accuracy_by_visibility(read_result_records(path), seen, "Ego", "in")
    assert [part.to_json() for part in bins] == [
        {"visible_fraction": [0.0, 0.25], "pairs": 1, "accuracy": 0.5},
        {"visible_fraction": [0.25, 0.75], "pairs": 0, "accuracy": None},
        {"visible_fraction": [0.75, 1.0], "pairs": 1, "accuracy": 1.0},
    ]
    path.write_text(json.dumps({"records": [{"table": "robotpairs", "fold": "test"}]}))
    with pytest.raises(VisibilityError, match="robotpairs_ego.json: record 0 has no 'row'"):
        read_result_records(path)
    path.write_text("{")
    with pytest.raises(VisibilityError, match="not a results file"):
        read_result_records(path)


def test_the_open_mouth_oracle_tells_a_closed_top_from_a_cup() -> None:
    """An O_G on a can's closed top lies inside its outline as one in a cup does: the masks
    alone cannot tell them apart, the oracle that knows O_T's mouth can."""
    from inon.experiments.studies.visibility import mask_oracle, open_targets

    def record(grasped: str, target: str, inside: int, label: int) -> dict[str, object]:
        return {
            "grasped": grasped,
            "target": target,
            "grasped_cells": 10,
            "inside_cells": inside,
            "grasped_pixels": 100,
            "outline_pixels": 400,
            "visible_fraction": 1.0,
            "label_in": label,
            "label_on": 1,
        }

    records: list[dict[str, object]] = []
    truths: dict[tuple[str, str], PairTruth] = {}
    for fold in ("train", "dev"):
        for k in range(6):
            cup, can = f"cup{fold}{k}", f"can{fold}{k}"
            records += [record("g", cup, 10, 1), record("g", can, 10, 0)]
            records += [record("g", cup, 10, 1), record("h", cup, 2, 0), record("h", cup, 2, 0)]
            truths |= {
                ("g", cup): PairTruth(fold, 1, (1,)),
                ("g", can): PairTruth(fold, 0, (0,)),
                ("h", cup): PairTruth(fold, 0, (0,)),
            }
    opened = {str(r["target"]): str(r["target"]).startswith("cup") for r in records}
    masks = mask_oracle(records, truths, "in")
    mouth = mask_oracle(records, truths, "in", opened)
    assert masks.folds["dev"].trial_accuracy == pytest.approx(4 / 5)
    assert mouth.folds["dev"].trial_accuracy == 1.0 and "target_open" in mouth.rule
    assert mouth.reads == "masks + open mouth"
    assert open_targets(["065-h_cups", "007_tuna_fish_can"]) == {
        "065-h_cups": True,
        "007_tuna_fish_can": False,
    }
