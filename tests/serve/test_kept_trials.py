"""`inon trials from-kept`: the labelled kept answers become a trial dataset (source "kept"),
their scans bit for bit, their labels as marked, names resolved through the object table, and
where each came from (target location included) in kept.json beside the index."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from inon.cli import app as inon_cli
from inon.serve.kept import KeptStore
from inon.serve.kept_scans import KeptScans
from inon.serve.kept_trials import kept_provenance
from inon.trials import TrialDataset
from servecases import random_scans


def scans(seed: int, height: int = 48, width: int = 64) -> KeptScans:
    pre, post = random_scans(seed, height, width)
    return KeptScans(pre.rgb, pre.depth, post.rgb, post.depth)


def keep(store: KeptStore, seed: int, grasped: str, target: str, **extra: object) -> str:
    return store.keep(
        scans(seed),
        grasped=grasped,
        target=target,
        answer={"p_in": 0.3, "p_on": 0.6},
        model="shipped-abc",
        source="scans",
        **extra,  # type: ignore[arg-type]
    )


def test_labelled_kept_answers_become_a_trial_dataset(tmp_path: Path, ycb_root: Path) -> None:
    folder = tmp_path / "kept"
    with KeptStore(folder) as store:
        first = keep(
            store,
            1,
            "063-f_marbles",
            "065-a_cups",
            target_location={"box": [10, 20, 90, 90], "image_size": [640, 480]},
        )
        keep(store, 2, "063-f_marbles", "065-a_cups")  # never marked: left out
        second = keep(store, 3, "063-f_marbles", "065-a_cups")
        third = keep(store, 4, "055_baseball", "029_plate")
        skipped = keep(store, 5, "055_baseball", "029_plate")
        store.label(first, label_in=True, label_on=False)
        store.label(second, label_on=True)
        store.label(third, label_in=False, label_on=True)
        store.label(skipped, skipped=True)
    out = tmp_path / "trials"
    runner = CliRunner()
    result = runner.invoke(
        inon_cli, ["trials", "from-kept", str(folder), "--out", str(out), "--root", str(ycb_root)]
    )
    assert result.exit_code == 0, result.output
    assert "3 trials of 2 pairs (pooled), 2 with an IN label, 3 with an ON label" in result.output
    dataset = TrialDataset.open(out)
    assert dataset.resolution == "pooled"
    assert sorted(dataset.keys()) == [
        "055_baseball#029_plate#0",
        "063-f_marbles#065-a_cups#0",
        "063-f_marbles#065-a_cups#1",
    ]
    trial = dataset["063-f_marbles#065-a_cups#0"]
    assert (trial.label_in, trial.label_on, trial.source) == (1, 0, "kept")
    np.testing.assert_array_equal(trial.post_depth, scans(1).post_depth)
    assert (dataset["063-f_marbles#065-a_cups#1"].label_in,
            dataset["063-f_marbles#065-a_cups#1"].label_on) == (None, 1)  # fmt: skip
    where = kept_provenance(out)
    assert where["063-f_marbles#065-a_cups#0"]["kept_id"] == first
    assert where["063-f_marbles#065-a_cups#0"]["target_location"]["box"] == [10, 20, 90, 90]
    assert trial.target_location is not None and trial.target_location.box == (10, 20, 90, 90)
    assert dataset["055_baseball#029_plate#0"].target_location is None
    assert where["055_baseball#029_plate#0"]["target_location"] is None
    assert where["055_baseball#029_plate#0"]["model"] == "shipped-abc"
    assert dataset.verify().ok
    assert json.loads((out / "kept.json").read_text())["store"] == str(folder)

    again = runner.invoke(
        inon_cli, ["trials", "from-kept", str(folder), "--out", str(out), "--root", str(ycb_root)]
    )
    assert again.exit_code == 1 and "already here" in again.output


def test_a_kept_name_the_object_table_does_not_know_is_one_line(
    tmp_path: Path, ycb_root: Path
) -> None:
    folder = tmp_path / "kept"
    with KeptStore(folder) as store:
        store.label(keep(store, 1, "a-removed-object", "065-a_cups"), label_on=True)
    result = CliRunner().invoke(
        inon_cli,
        ["trials", "from-kept", str(folder), "--out", str(tmp_path / "t"), "--root", str(ycb_root)],
    )
    assert result.exit_code == 1
    assert "a-removed-object" in result.output and len(result.output.splitlines()) <= 3
