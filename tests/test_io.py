"""Atomic writes: a killed writer's temporary file is removed by the next run, a live one's
never."""

from __future__ import annotations

import os
import time
from pathlib import Path

from inon._io import atomic_open, remove_stale_temporaries
from inon.trials import TrialDataset
from trialcases import make_trial


def _age(path: Path, seconds: float) -> None:
    old = time.time() - seconds
    os.utime(path, (old, old))


def test_only_unlocked_old_temporaries_of_atomic_open_are_removed(tmp_path: Path) -> None:
    killed = tmp_path / ".a.npz.k1l2e3d4.tmp"  # what a kill -9 mid-write leaves
    killed.write_bytes(b"half")
    _age(killed, 60)
    fresh = tmp_path / ".b.npz.f1r2e3s4.tmp"  # closed a moment ago, about to be renamed
    fresh.write_bytes(b"whole")
    other = tmp_path / ".notes.tmp"  # not a name atomic_open makes
    other.write_bytes(b"")
    _age(other, 60)
    with atomic_open(tmp_path / "c.npz") as handle:  # a live writer, its file old
        handle.write(b"x")
        (live,) = [p for p in tmp_path.glob(".c.npz.*.tmp")]
        _age(live, 60)
        assert remove_stale_temporaries(tmp_path) == 1
        assert live.exists()
    assert not killed.exists() and fresh.exists() and other.exists()
    assert (tmp_path / "c.npz").read_bytes() == b"x"


def test_the_end_of_a_run_removes_what_a_killed_writer_left(tmp_path: Path) -> None:
    dataset = TrialDataset.create(tmp_path / "ds")
    left = [
        tmp_path / "ds" / "trials" / ".x#y#0.npz.abcd1234.tmp",
        tmp_path / "ds" / ".index.json.abcd1234.tmp",
    ]
    for path in left:
        path.write_bytes(b"half")
        _age(path, 60)
    dataset.add(make_trial(height=8, width=8))
    assert dataset.verify().temporary == [left[0].name]
    dataset.compact()
    assert not any(path.exists() for path in left) and not dataset.verify().temporary
