"""The index journal: `register` appends its rows instead of rewriting index.json."""

from __future__ import annotations

import json
import multiprocessing
from pathlib import Path

from inon.trials import TrialDataset
from inon.trials.dataset import JOURNAL_MIN_ROWS
from inon.trials.index import INDEX_NAME, JOURNAL_NAME, IndexRow
from trialcases import make_trial


def _store(dataset: TrialDataset, numbers: range, grasped: str = "065-a_cups") -> list[IndexRow]:
    return [
        dataset.store(make_trial(grasped=grasped, trial=n, height=4, width=4, seed=n))
        for n in numbers
    ]


def test_register_appends_to_the_journal_and_compact_folds_it_in(tmp_path: Path) -> None:
    dataset = TrialDataset.create(tmp_path / "ds")
    dataset.add_many(make_trial(trial=n, height=4, width=4) for n in range(3))
    index_before = (tmp_path / "ds" / INDEX_NAME).read_bytes()
    new = dataset.register(_store(dataset, range(3, 8)))
    assert new == [make_trial(trial=n).key for n in range(3, 8)]
    # index.json is untouched: the five rows are five journal lines, read back on open.
    assert (tmp_path / "ds" / INDEX_NAME).read_bytes() == index_before
    assert len((tmp_path / "ds" / JOURNAL_NAME).read_text().splitlines()) == 5
    reopened = TrialDataset.open(tmp_path / "ds")
    assert sorted(r["trial"] for r in reopened.index) == list(range(8))
    assert reopened.keys() == sorted(reopened.keys(), key=lambda k: int(k.split("#")[2]))
    dataset.compact()
    assert not (tmp_path / "ds" / JOURNAL_NAME).exists()
    rows = json.loads((tmp_path / "ds" / INDEX_NAME).read_text())["trials"]
    assert [row["trial"] for row in rows] == list(range(8))


def test_the_journal_is_folded_in_once_it_is_as_long_as_the_index(tmp_path: Path) -> None:
    dataset = TrialDataset.create(tmp_path / "ds")
    indexed = []
    total = 16 * 50
    for start in range(0, total, 50):
        dataset.register(_store(dataset, range(start, start + 50)))
        indexed.append(len(json.loads((tmp_path / "ds" / INDEX_NAME).read_text())["trials"]))
    # Rewritten once 256 rows wait (at 300), then when the journal is as long as the index
    # again (at 600): not at each of the 16 batches.
    assert JOURNAL_MIN_ROWS == 256 and indexed == [0] * 5 + [300] * 6 + [600] * 5
    assert len(TrialDataset.open(tmp_path / "ds")) == total


def test_a_half_written_journal_line_is_ignored_then_cut_off(tmp_path: Path) -> None:
    dataset = TrialDataset.create(tmp_path / "ds")
    dataset.register(_store(dataset, range(2)))
    journal = tmp_path / "ds" / JOURNAL_NAME
    with journal.open("ab") as handle:  # a writer that died mid-line
        handle.write(b'{"key": "065-a_cups#063-f_mar')
    assert len(TrialDataset.open(tmp_path / "ds")) == 2
    writer = TrialDataset.open(tmp_path / "ds")
    writer.register(_store(writer, range(2, 4)))
    lines = journal.read_text().splitlines()
    assert len(lines) == 4 and all(json.loads(line)["key"] for line in lines)
    assert sorted(r["trial"] for r in TrialDataset.open(tmp_path / "ds").index) == [0, 1, 2, 3]


def test_two_writers_catch_up_with_each_others_journal_rows(tmp_path: Path) -> None:
    first = TrialDataset.create(tmp_path / "ds")
    second = TrialDataset.open(tmp_path / "ds")
    assert first.register(_store(first, range(3))) == [make_trial(trial=n).key for n in range(3)]
    # The second writer has not read them, yet counts only what it adds itself.
    assert second.register(_store(second, range(2, 5))) == [make_trial(trial=n).key for n in (3, 4)]
    assert first.register(_store(first, range(5, 6))) == [make_trial(trial=5).key]
    assert len(first) == len(second) + 1 == 6
    assert len(TrialDataset.open(tmp_path / "ds")) == 6


def _register_from_process(path: str, grasped: str) -> None:
    dataset = TrialDataset.open(path)
    for start in range(0, 40, 10):
        dataset.register(_store(dataset, range(start, start + 10), grasped=grasped))


def test_writers_in_several_processes_append_without_losing_rows(tmp_path: Path) -> None:
    TrialDataset.create(tmp_path / "ds")
    context = multiprocessing.get_context("spawn")
    grasped = ("065-a_cups", "065-b_cups", "065-c_cups")
    workers = [
        context.Process(target=_register_from_process, args=(str(tmp_path / "ds"), name))
        for name in grasped
    ]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join(timeout=120)
        assert worker.exitcode == 0
    dataset = TrialDataset.open(tmp_path / "ds")
    assert len(dataset) == 120
    assert {row["grasped"] for row in dataset.index} == set(grasped)
    dataset.compact()
    assert len(TrialDataset.open(tmp_path / "ds")) == 120
