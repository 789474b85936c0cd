"""Run experiment rows in parallel worker processes (one row = one relation x one table row).

Rows are independent; each worker trains its row's seeds with one thread (small models gain
nothing from more threads, and two processes use both cores of a small machine). A job's `run`
is a `functools.partial` of a module-level function with its arguments named (picklable, and
checked against the function's signature by the type checker).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

import torch


@dataclass(frozen=True)
class Job:
    name: str  # shown in progress
    run: Callable[[], list[dict[str, Any]]]  # picklable: a partial of a module-level function
    cost: float = 1.0  # relative run time: the dearest jobs start first (no long tail)


def _run(job: Job) -> tuple[str, list[dict[str, Any]]]:
    torch.set_num_threads(1)
    return job.name, job.run()


def run_jobs(
    jobs: Sequence[Job], workers: int = 1, on_done: Callable[[str], None] | None = None
) -> list[dict[str, Any]]:
    """Records of all jobs, in job order whatever order they finish in."""
    results: dict[str, list[dict[str, Any]]] = {}
    if workers <= 1:
        for job in jobs:
            name, records = _run(job)
            results[name] = records
            if on_done is not None:
                on_done(name)
    else:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            dearest_first = sorted(jobs, key=lambda job: -job.cost)  # stable for equal costs
            futures = [pool.submit(_run, job) for job in dearest_first]
            for future in as_completed(futures):
                name, records = future.result()
                results[name] = records
                if on_done is not None:
                    on_done(name)
    return [record for job in jobs for record in results[job.name]]
