"""Deleted, truncated and crafted files: verify, repair, key checks on read, counts per writer."""

from __future__ import annotations

import json
import multiprocessing
from pathlib import Path

import pytest
from typer.testing import CliRunner

from inon.cli import app
from inon.trials import TrialDataset, TrialsError
from trialcases import make_trial


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.stdout, result.stderr


def _dataset(path: Path, n: int = 3) -> TrialDataset:
    dataset = TrialDataset.create(path)
    dataset.add_many([make_trial(trial=i, seed=i, height=8, width=8) for i in range(n)])
    return dataset


def test_index_keys_that_would_leave_the_dataset_are_refused_on_read(tmp_path: Path) -> None:
    dataset = _dataset(tmp_path / "ds", 1)
    outside = tmp_path / "evil#x#1.npz"
    outside.write_bytes(dataset.trial_path(dataset.keys()[0]).read_bytes())
    index_path = tmp_path / "ds" / "index.json"
    index = json.loads(index_path.read_text())
    index["trials"][0].update(key="../../evil#x#1", grasped="../../evil", target="x", trial=1)
    index_path.write_text(json.dumps(index))
    with pytest.raises(TrialsError, match="must not contain '/'") as error:
        TrialDataset.open(tmp_path / "ds")
    assert error.value.path == index_path
    # A key that disagrees with its own row's fields is refused too.
    index["trials"][0].update(key="../../evil#x#1", grasped="a", target="x", trial=1)
    index_path.write_text(json.dumps(index))
    with pytest.raises(TrialsError, match="is not grasped#target#trial"):
        TrialDataset.open(tmp_path / "ds")
    code, _, stderr = run("trials", "info", str(tmp_path / "ds"))
    assert code == 1 and stderr.count("\n") == 1 and "trial row 0" in stderr


def test_trial_path_refuses_keys_that_are_not_keys(tmp_path: Path) -> None:
    dataset = _dataset(tmp_path / "ds", 1)
    for key in ("../x#y#1", "a#b", "a#b#c", "a#b#-1"):
        with pytest.raises(TrialsError, match="not a trial key"):
            dataset.trial_path(key)


def test_info_says_which_trial_files_are_missing(tmp_path: Path) -> None:
    dataset = _dataset(tmp_path / "ds")
    dataset.trial_path(dataset.keys()[1]).unlink()
    code, stdout, _ = run("trials", "info", str(tmp_path / "ds"))
    assert code == 0
    assert f"files       1 missing, e.g. {dataset.keys()[1]}" in stdout


def test_verify_names_each_bad_file_and_repair_rebuilds_the_index(tmp_path: Path) -> None:
    path = tmp_path / "ds"
    dataset = _dataset(path, 4)
    keys = dataset.keys()
    code, stdout, _ = run("trials", "verify", str(path))
    assert code == 0 and "4 trial(s) checked, 0 bad" in stdout

    dataset.trial_path(keys[0]).unlink()
    truncated = dataset.trial_path(keys[1])
    truncated.write_bytes(truncated.read_bytes()[:200])
    flipped = dataset.trial_path(keys[2])
    data = bytearray(flipped.read_bytes())
    data[len(data) // 3] ^= 0xFF  # inside the compressed arrays: only a full read sees it
    flipped.write_bytes(bytes(data))
    (path / "trials" / ".x.npz.123.tmp").write_bytes(b"")  # what a kill -9 mid-write leaves
    code, stdout, stderr = run("trials", "verify", str(path))
    assert code == 1
    assert "4 trial(s) checked, 3 bad" in stdout and "1 temporary file(s)" in stdout
    assert f"{keys[0]}.npz: trial file is missing" in stderr
    assert f"{keys[1]}.npz: trial file is unreadable" in stderr
    assert f"{keys[2]}.npz:" in stderr and keys[3] not in stderr
    assert [key for key, _ in dataset.verify().bad] == keys[:3]

    # The index deleted: every file is orphaned; writers refuse to start a new index over them.
    (path / "index.json").unlink()
    with pytest.raises(TrialsError, match="inon trials repair"):
        TrialDataset.create(path, exist_ok=True)
    code, stdout, stderr = run("trials", "repair", str(path))
    assert code == 0
    assert "index rebuilt from the files: 1 trial(s)" in stdout
    assert "2 unreadable file(s) moved to broken/" in stdout
    assert sorted(p.name for p in (path / "broken").iterdir()) == sorted(
        f"{k}.npz" for k in keys[1:3]
    )
    repaired = TrialDataset.open(path)
    assert repaired.keys() == [keys[3]] and repaired.resolution == "full"
    assert repaired.verify().ok and not repaired.verify().temporary


def test_repair_keeps_the_old_resolution_and_infers_pooled(tmp_path: Path) -> None:
    pooled = TrialDataset.create(tmp_path / "p", resolution="pooled")
    pooled.add(make_trial(height=48, width=64))
    (tmp_path / "p" / "index.json").unlink()
    repaired, report = TrialDataset.repair(tmp_path / "p")
    assert repaired.resolution == "pooled" and report.indexed == 1
    full = TrialDataset.create(tmp_path / "f", resolution="full")
    full.add(make_trial(height=48, width=64))
    repaired, report = TrialDataset.repair(tmp_path / "f")  # the old index says full
    assert repaired.resolution == "full" and report.was_indexed == 1


def test_needs_write_sees_deleted_and_truncated_files(tmp_path: Path) -> None:
    dataset = _dataset(tmp_path / "ds")
    first, second, third = dataset.keys()
    dataset.trial_path(first).unlink()
    file = dataset.trial_path(second)
    file.write_bytes(file.read_bytes()[:-10])
    assert dataset.needs_write(first) and dataset.needs_write(second)
    assert not dataset.needs_write(third) and dataset.needs_write("x#y#0")


def test_needs_write_sees_a_flipped_byte_and_another_trials_file(tmp_path: Path) -> None:
    dataset = _dataset(tmp_path / "ds")
    first, second, third = dataset.keys()
    file = dataset.trial_path(first)
    data = bytearray(file.read_bytes())
    data[len(data) // 2] ^= 0x01
    file.write_bytes(bytes(data))
    dataset.trial_path(second).write_bytes(dataset.trial_path(third).read_bytes())
    assert dataset.file_problem(first) is None  # the archive's directory is whole
    assert dataset.needs_write(first) and dataset.needs_write(second)
    assert not dataset.needs_write(third)
    assert TrialDataset.open(tmp_path / "ds").needs_write(first)  # the checksum is indexed


def _add_same_trials(path: str, barrier: multiprocessing.synchronize.Barrier) -> list[str]:
    dataset = TrialDataset.open(path)
    rows = [dataset.store(make_trial(trial=n, height=8, width=8, seed=n)) for n in range(4)]
    barrier.wait()
    return dataset.register(rows)


def test_two_writers_of_the_same_trials_each_count_what_they_added(tmp_path: Path) -> None:
    TrialDataset.create(tmp_path / "ds")
    context = multiprocessing.get_context("spawn")
    with context.Manager() as manager:
        barrier = manager.Barrier(2)
        with context.Pool(2) as pool:
            added = pool.starmap(_add_same_trials, [(str(tmp_path / "ds"), barrier)] * 2)
    assert sorted(len(a) for a in added) == [0, 4]  # not "4 added" twice
    assert len(TrialDataset.open(tmp_path / "ds")) == 4
