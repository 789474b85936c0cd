"""Experiment rows report their count as a stage starts, so a progress bar has a total."""

from __future__ import annotations

from functools import partial

from inon.experiments.engine.runner import Job, RowProgress, expect_rows, run_jobs
from inon.records import Record


def _no_records(name: str) -> list[Record]:
    return []


def test_run_jobs_tells_a_row_progress_how_many_rows_come() -> None:
    done: list[str] = []
    totals: list[int] = []
    jobs = [Job(f"row {i}", partial(_no_records, f"row {i}")) for i in range(3)]
    assert run_jobs(jobs, 1, RowProgress(done.append, totals.append)) == []
    assert totals == [3]  # told before the first row finished
    assert done == ["row 0", "row 1", "row 2"]
    # A plain callback is called for each row as before, and told nothing.
    plain: list[str] = []
    run_jobs(jobs, 1, plain.append)
    expect_rows(plain.append, 5)
    assert plain == ["row 0", "row 1", "row 2"]
