"""Run experiment rows as parallel tasks (one row = one relation x one table row).

Rows are independent; each task trains its row's seeds with one thread (small models gain
nothing from more threads, and two processes use both cores of a small machine). A job's `run`
is a `functools.partial` of a module-level function with its arguments named (picklable, and
checked against the function's signature by the type checker). The tasks run on an
`inon.parallel` executor: local worker processes or a Ray cluster. Records come back to the
caller; the All Pairs rows also save their checkpoints under the results folder and the
egocentric rows read their examples from a temporary folder, so on a cluster of several
machines those folders must be shared (the same path on every node).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from inon.parallel import ExecutorConfig, ExecutorError, run_tasks
from inon.records import Record


@dataclass(frozen=True)
class RowProgress:
    """A progress callback for finished rows that is also told, as each stage starts, how many
    rows it will run (so that a progress bar has a total)."""

    done: Callable[[str], None]
    expect: Callable[[int], None]

    def __call__(self, name: str) -> None:
        self.done(name)


def expect_rows(on_done: Callable[[str], None] | None, count: int) -> None:
    """Tell `on_done` that `count` more rows are coming, when it is a `RowProgress`."""
    if isinstance(on_done, RowProgress):
        on_done.expect(count)


@dataclass(frozen=True)
class Job:
    name: str  # shown in progress
    run: Callable[[], list[Record]]  # picklable: a partial of a module-level function
    cost: float = 1.0  # relative run time: the dearest jobs start first (no long tail)


def _run(_state: None, job: Job) -> tuple[str, list[Record]]:
    torch.set_num_threads(1)
    return job.name, job.run()


def run_jobs(
    jobs: Sequence[Job],
    workers: int | ExecutorConfig = 1,
    on_done: Callable[[str], None] | None = None,
) -> list[Record]:
    """Records of all jobs, in job order whatever order they finish in.

    workers: a number of local worker processes, or where to run (`ExecutorConfig`)."""
    executor = workers if isinstance(workers, ExecutorConfig) else ExecutorConfig("local", workers)
    expect_rows(on_done, len(jobs))
    results: dict[str, list[Record]] = {}
    dearest_first = sorted(jobs, key=lambda job: -job.cost)  # stable for equal costs
    if executor.kind == "local" and executor.workers == 1:
        dearest_first = list(jobs)  # in this process: the order given
    with run_tasks(_run, dearest_first, executor, label=lambda job: job.name) as run:
        for result in run:
            if result.value is None:
                raise ExecutorError(
                    f"experiment row {dearest_first[result.index].name!r} was lost: {result.lost}"
                )
            name, records = result.value
            results[name] = records
            if on_done is not None:
                on_done(name)
    return [record for job in jobs for record in results[job.name]]
