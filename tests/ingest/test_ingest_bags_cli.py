from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from typer.testing import CliRunner

from bagcases import expected_depth, frames, make_bag
from inon.cli import app
from inon.ingest.pipeline import BagOptions, ingest_bags, plan_bag_jobs, read_pairs_csv
from inon.trials import Trial, TrialDataset


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.stdout, result.stderr


@pytest.fixture()
def bag_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "bags"
    make_bag(folder, "65-a_cup#063-f_marbles#1", "ros1", frames(3, seed=1))
    make_bag(folder, "065-a_cups#063-f_marbles#2", "sqlite3", frames(3, seed=2))
    make_bag(folder / "run2", "philips#024_bowl#1", "mcap", frames(3, seed=3))
    return folder


def test_cli_ingests_a_folder_of_mixed_bags_and_a_rerun_resumes(
    tmp_path: Path, bag_folder: Path, ycb_root: Path
) -> None:
    bad = make_bag(bag_folder, "077_rubiks_cube#024_bowl#1", "ros1", frames(1))  # one frame
    unnamed = make_bag(bag_folder, "recording_7", "ros1")
    out = tmp_path / "ds"
    code, stdout, stderr = run(
        "ingest", "bags", str(bag_folder), "--out", str(out), "--data-root", str(ycb_root)
    )
    assert code == 1  # something was skipped
    assert "3 trial(s) added, 0 already present, 2 skipped" in stdout
    assert f"{bad}: topic '/camera/color/image_raw' holds a single frame" in stderr
    assert f"{unnamed}: its name is not OBJA#OBJB#TRIAL" in stderr

    dataset = TrialDataset.open(out)
    assert sorted(dataset.keys()) == [
        "043_phillips_screwdriver#024_bowl#1",
        "065-a_cups#063-f_marbles#1",
        "065-a_cups#063-f_marbles#2",
    ]
    trial = dataset["065-a_cups#063-f_marbles#2"]
    np.testing.assert_array_equal(trial.post_depth, expected_depth(frames(3, seed=2)[-1]))
    assert trial.source.startswith("rosbag:") and trial.source.endswith("#2")
    assert trial.intrinsics == (30.0, 31.0, 15.5, 11.5)

    bad.unlink()
    unnamed.unlink()
    code, stdout, _ = run(
        "ingest", "bags", str(bag_folder), "--out", str(out), "--data-root", str(ycb_root)
    )
    assert code == 0 and "0 trial(s) added, 3 already present, 0 skipped" in stdout


def test_two_worker_processes_and_pooled_output(
    tmp_path: Path, bag_folder: Path, object_names: tuple[str, ...]
) -> None:
    full_size = tmp_path / "full_size"
    for number in (1, 2):
        make_bag(
            full_size,
            f"065-a_cups#024_bowl#{number}",
            "mcap",
            frames(2, seed=number, height=480, width=640),
        )
    small = make_bag(full_size, "065-b_cups#024_bowl#1", "ros1")  # 32x24: no 10x10 blocks
    report = ingest_bags(
        [full_size], tmp_path / "pooled", object_names, BagOptions(resolution="pooled"), workers=2
    )
    assert sorted(report.added) == ["065-a_cups#024_bowl#1", "065-a_cups#024_bowl#2"]
    assert [
        (item.source, "not divisible into 10x10 blocks" in item.reason) for item in report.skipped
    ] == [(str(small), True)]
    dataset = TrialDataset.open(tmp_path / "pooled")
    trial = dataset["065-a_cups#024_bowl#2"]
    assert dataset.resolution == "pooled" and (trial.height, trial.width) == (48, 64)
    last = frames(2, seed=2, height=480, width=640)[-1]
    block = expected_depth(last)[100:110, 200:210]
    assert trial.post_depth[10, 20] == pytest.approx(float(np.nanmean(block)), rel=1e-6)
    assert trial.intrinsics == pytest.approx(
        (3.0, 3.1, (15.5 + 0.5) / 10 - 0.5, (11.5 + 0.5) / 10 - 0.5)
    )


def test_pairs_csv_names_trials_and_labels(
    tmp_path: Path, bag_folder: Path, object_names: tuple[str, ...]
) -> None:
    bag = make_bag(tmp_path / "other", "session_1", "ros1", frames(2))
    csv_path = tmp_path / "pairs.csv"
    csv_path.write_text(
        "file,grasped,target,trial,label_in,label_on\nsession_1.bag,065-h_cup,024_bowl,4,Y,0\n"
    )
    assert read_pairs_csv(csv_path)["session_1.bag"].label_in == 1
    report = ingest_bags([bag], tmp_path / "ds", object_names, pairs_csv=csv_path)
    assert report.ok, report.summary_lines()
    trial = TrialDataset.open(tmp_path / "ds")["065-h_cups#024_bowl#4"]
    assert (trial.label_in, trial.label_on) == (1, 0)


def test_bad_pairs_csv_is_an_error_naming_the_line(tmp_path: Path, ycb_root: Path) -> None:
    csv_path = tmp_path / "pairs.csv"
    csv_path.write_text("a.bag,065-h_cup,024_bowl,four\n")
    code, _, stderr = run(
        "ingest",
        "bags",
        str(tmp_path),
        "--out",
        str(tmp_path / "ds"),
        "--pairs",
        str(csv_path),
        "--data-root",
        str(ycb_root),
    )
    assert code == 1
    assert stderr.startswith("error: ") and "line 1: trial must be an integer" in stderr


def test_plan_reports_unresolvable_names_and_duplicate_trials(
    tmp_path: Path, object_names: tuple[str, ...]
) -> None:
    bags = [
        tmp_path / "065_cups#024_bowl#1.bag",
        tmp_path / "65-h_cup#024_bowl#1.bag",
        tmp_path / "065-h_cups#24#1.bag",
    ]
    jobs, skipped = plan_bag_jobs(bags, object_names)
    assert [job.key for job in jobs] == ["065-h_cups#024_bowl#1"]
    assert "is ambiguous; candidates: 065-a_cups" in skipped[0].reason
    assert skipped[1].reason == f"trial 065-h_cups#024_bowl#1 is also given by {bags[1]}"


def test_info_after_ingest(tmp_path: Path, bag_folder: Path, ycb_root: Path) -> None:
    run(
        "ingest",
        "bags",
        str(bag_folder),
        "--out",
        str(tmp_path / "ds"),
        "--data-root",
        str(ycb_root),
    )
    code, stdout, _ = run("trials", "info", "--json", str(tmp_path / "ds"))
    summary = json.loads(stdout)
    assert code == 0 and summary["sources"] == {"rosbag": 3} and summary["pairs"] == 2


def test_an_interrupted_run_keeps_the_finished_trials_indexed(
    tmp_path: Path, bag_folder: Path, object_names: tuple[str, ...]
) -> None:
    finished: list[str] = []

    def interrupt_after_two(bag: str) -> None:
        finished.append(bag)
        if len(finished) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ingest_bags([bag_folder], tmp_path / "ds", object_names, on_done=interrupt_after_two)
    assert len(TrialDataset.open(tmp_path / "ds")) == 2
    report = ingest_bags([bag_folder], tmp_path / "ds", object_names)
    assert (len(report.added), len(report.already_present)) == (1, 2)


class Ingested(NamedTuple):
    out: Path
    args: tuple[str, ...]  # the command's arguments, to run it again
    dataset: TrialDataset
    expected: dict[str, Trial]  # its trials as first written


@pytest.fixture()
def ingested(tmp_path: Path, bag_folder: Path, ycb_root: Path) -> Ingested:
    """The bags ingested into tmp_path/ds by the command."""
    out = tmp_path / "ds"
    args = ("ingest", "bags", str(bag_folder), "--out", str(out), "--data-root", str(ycb_root))
    assert run(*args)[0] == 0
    dataset = TrialDataset.open(out)
    return Ingested(out, args, dataset, {key: dataset[key] for key in dataset})


def _rerun_recreating_two(args: tuple[str, ...], out: Path) -> tuple[str, TrialDataset]:
    """The same ingest again, which re-creates two broken trial files: its stdout and the
    dataset after it."""
    code, stdout, _ = run(*args)
    assert code == 0, stdout
    assert "2 trial(s) added (2 of them re-created: file missing or broken)" in stdout
    return stdout, TrialDataset.open(out)


def test_a_rerun_recreates_deleted_and_truncated_trial_files(ingested: Ingested) -> None:
    out, args, dataset, expected = ingested
    deleted, truncated, _ = sorted(dataset.keys())
    dataset.trial_path(deleted).unlink()
    file = dataset.trial_path(truncated)
    file.write_bytes(file.read_bytes()[:300])
    stdout, dataset = _rerun_recreating_two(args, out)
    assert "1 already present" in stdout
    assert len(dataset) == 3 and dataset.verify().ok
    for key in (deleted, truncated):
        np.testing.assert_array_equal(dataset[key].post_rgb, expected[key].post_rgb)


def test_a_rerun_recreates_a_flipped_byte_and_a_file_copied_over_another(
    ingested: Ingested,
) -> None:
    out, args, dataset, expected = ingested
    flipped, copied_over, source = sorted(dataset.keys())
    file = dataset.trial_path(flipped)
    data = bytearray(file.read_bytes())
    data[len(data) // 2] ^= 0x01  # inside the compressed arrays: a bad CRC
    file.write_bytes(bytes(data))
    dataset.trial_path(copied_over).write_bytes(dataset.trial_path(source).read_bytes())
    assert len(dataset.verify().bad) == 2
    _, dataset = _rerun_recreating_two(args, out)
    assert dataset.verify().ok
    for key in (flipped, copied_over):
        np.testing.assert_array_equal(dataset[key].post_rgb, expected[key].post_rgb)
    assert run(*args)[1].count("3 already present") == 1  # and now left alone


def test_a_folder_without_a_bag_is_an_error(tmp_path: Path, ycb_root: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    folder_named_as_bag = tmp_path / "x#y#1.bag"
    folder_named_as_bag.mkdir()
    for path in (empty, folder_named_as_bag):
        code, stdout, stderr = run(
            "ingest", "bags", str(path), "--out", str(tmp_path / "ds"), "--data-root", str(ycb_root)
        )
        assert code == 1 and "trial(s) added" not in stdout
        assert "no bag found" in stderr and stderr.count("\n") == 1
    assert not (tmp_path / "ds").exists()


def test_every_name_that_is_not_exact_is_printed_and_recorded(
    tmp_path: Path, ycb_root: Path
) -> None:
    folder = tmp_path / "bags"
    make_bag(folder, "062_dise#065-h_cups#1", "ros1", frames(2, seed=1))
    make_bag(folder, "062_DICE#065-H_CUPS#2", "ros1", frames(2, seed=2))
    make_bag(folder, "062_dice#065-h_cups#3", "ros1", frames(2, seed=3))
    code, stdout, stderr = run(
        "ingest", "bags", str(folder), "--out", str(tmp_path / "ds"), "--data-root", str(ycb_root)
    )
    assert code == 0 and "3 trial(s) added" in stdout
    assert "name '062_dise' read as '062_dice'" in stderr
    assert "name '062_DICE' read as '062_dice'" in stderr
    assert "name '065-H_CUPS' read as '065-h_cups'" in stderr
    assert "'062_dice' read as" not in stderr  # the exact name is not reported
    dataset = TrialDataset.open(tmp_path / "ds")
    assert dataset["062_dice#065-h_cups#1"].source.endswith("(named 062_dise#065-h_cups)")
    assert dataset["062_dice#065-h_cups#2"].source.endswith("(named 062_DICE#065-H_CUPS)")
    assert "(named" not in dataset["062_dice#065-h_cups#3"].source
