"""Labels from a CSV, object-disjoint folds, and the folds' pairs labelled from their trials."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from inon.cli import app
from inon.trials import TrialDataset
from inon.trials.errors import TrialsError
from inon.trials.folds import (
    Folds,
    label_trials,
    read_folds,
    robot_pairs_from_folds,
    split_objects,
)
from trialcases import make_trial

# Six grasped objects dropped on four targets, two trials each, labels unknown at first.
GRASPED = ("g1", "g2", "g3", "g4", "g5", "g6")
TARGETS = ("bin1", "bin2", "bin3", "bin4")


@pytest.fixture()
def unlabelled(tmp_path: Path) -> TrialDataset:
    dataset = TrialDataset.create(tmp_path / "mine", resolution="pooled")
    dataset.add_many(
        make_trial(g, t, n, height=48, width=64, seed=i, label_in=None, label_on=None)
        for i, (g, t, n) in enumerate(itertools.product(GRASPED, TARGETS, range(2)))
    )
    return dataset


def _labels_csv(path: Path) -> Path:
    rows = ["grasped,target,trial,in,on"]
    for index, (g, t) in enumerate(itertools.product(GRASPED, TARGETS)):
        inside = index % 3 != 0
        rows.append(f"{g},{t},,{'y' if inside else 'n'},{'y' if index % 2 else 'n'}")
    rows.append("g1,bin1,1,y,y")  # one trial of a pair differs from its pair's row
    path.write_text("\n".join(rows) + "\n")
    return path


def test_labels_per_pair_and_per_trial(unlabelled: TrialDataset, tmp_path: Path) -> None:
    done = label_trials(unlabelled, _labels_csv(tmp_path / "labels.csv"))
    assert done == {"trials": 48, "pairs": 24}
    reopened = TrialDataset.open(unlabelled.path)
    rows = {(r["grasped"], r["target"], r["trial"]): r for r in reopened.index}
    assert (rows[("g1", "bin1", 0)]["label_in"], rows[("g1", "bin1", 0)]["label_on"]) == (0, 0)
    assert (rows[("g1", "bin1", 1)]["label_in"], rows[("g1", "bin1", 1)]["label_on"]) == (1, 1)
    trial = reopened.get(rows[("g1", "bin1", 1)]["key"])
    assert (trial.label_in, trial.label_on) == (1, 1)  # the trial's own file agrees


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("grasped,target\ng1,bin1\n", "needs a header with grasped,target,in,on"),
        ("grasped,target,in,on\ng1,bin9,y,y\n", "no trial of g1 + bin9"),
        ("grasped,target,trial,in,on\ng1,bin1,7,y,y\n", "no trial 7 of g1 + bin1"),
        ("grasped,target,in,on\ng1,bin1,maybe,y\n", "line 2: in must be 1/0/y/n"),
        ("grasped,target,in,on\ng1,bin1,,\n", "neither an IN nor an ON label"),
    ],
)
def test_bad_label_files_are_one_line_errors(
    unlabelled: TrialDataset, tmp_path: Path, text: str, message: str
) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    result = CliRunner().invoke(
        app, ["trials", "label", str(unlabelled.path), "--labels", str(path)]
    )
    assert result.exit_code == 1
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert all(r["label_on"] is None for r in TrialDataset.open(unlabelled.path).index)


def test_split_is_object_disjoint_deterministic_and_saved(
    unlabelled: TrialDataset, tmp_path: Path
) -> None:
    label_trials(unlabelled, _labels_csv(tmp_path / "labels.csv"))
    folds = split_objects(unlabelled, shares=(0.5, 0.25, 0.25), seed=3, tries=200)
    assert set(folds.objects) == set(GRASPED) | set(TARGETS)
    for grasped, target, fold in folds.pairs:
        assert folds.objects[grasped] == folds.objects[target] == fold
    assert {f for _, _, f in folds.pairs} == {"train", "dev", "test"}
    assert len(folds.pairs) + len(folds.dropped) == 24
    assert split_objects(unlabelled, shares=(0.5, 0.25, 0.25), seed=3, tries=200) == folds

    out = tmp_path / "folds.json"
    result = CliRunner().invoke(
        app,
        ["trials", "split", str(unlabelled.path), "--out", str(out), "--shares", "0.5,0.25,0.25"]
        + ["--seed", "3", "--tries", "200"],
    )
    assert result.exit_code == 0, result.output
    assert read_folds(out) == Folds(
        folds.objects, folds.pairs, folds.dropped, seed=3, source=str(unlabelled.path)
    )
    pairs = robot_pairs_from_folds(unlabelled, read_folds(out), {t: True for t in TARGETS})
    labelled = {(p.grasped, p.target): p for p in pairs.pairs}
    if ("g1", "bin1") in labelled:  # mixed trials round to no, as the paper's
        assert labelled[("g1", "bin1")].label_in == 0
    for pair in pairs.pairs:
        assert pair.label_on in (0, 1) and pair.label_in in (0, 1)


def test_split_needs_labels_and_folds_files_are_checked(
    unlabelled: TrialDataset, tmp_path: Path
) -> None:
    with pytest.raises(TrialsError, match="no trial has a label"):
        split_objects(unlabelled)
    path = tmp_path / "folds.json"
    path.write_text(json.dumps({"format": "inon-folds", "version": 1, "objects": {"a": "train"}}))
    with pytest.raises(TrialsError, match="malformed folds file"):
        read_folds(path)
    path.write_text(
        json.dumps(
            {
                "format": "inon-folds",
                "version": 1,
                "objects": {"a": "train", "b": "test"},
                "pairs": [{"grasped": "a", "target": "b", "fold": "train"}],
            }
        )
    )
    with pytest.raises(TrialsError, match="folds must not share objects"):
        read_folds(path)
