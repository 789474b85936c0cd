"""The Ray backend of `inon.parallel.run_tasks` (imported only when `--executor ray`).

Each item is one Ray task (one CPU). A worker process builds the stage's state once
(`setup(*setup_args)`, e.g. a simulator) and keeps it for the next tasks of the same run.
Ray's own retries are off (`max_retries=0`): when a worker or its node dies, the driver
sees the task's failure, records it and submits the task again, so the run's summary can
say which tasks were retried. Results travel back through Ray's object store to the driver,
which writes them: workers need no shared folder (ingestion aside, which reads the bags at
their paths).
"""

from __future__ import annotations

import hashlib
import logging
import os
import pickle
from collections.abc import Generator
from functools import partial
from typing import Any, TypeVar

from inon.parallel.tasks import (
    ExecutorConfig,
    ExecutorError,
    Setup,
    TaskQueue,
    TaskResult,
    TaskRun,
    Tasks,
    close_state,
)

T = TypeVar("T")
R = TypeVar("R")

# The private cluster started when no address is given: small, as the machine is shared.
PRIVATE_OBJECT_STORE_BYTES = 200 * 1024 * 1024

# --- in the Ray worker process: the current run's state, built on its first task
_STATE_KEY: str | None = None
_STATE: Any = None


def _ray_task(setup_key: str, setup: Setup | None, setup_args: tuple, fn: Any, item: Any) -> Any:
    global _STATE_KEY, _STATE
    if setup_key != _STATE_KEY:
        close_state(_STATE)
        _STATE_KEY, _STATE = None, None
        _STATE = setup(*setup_args) if setup is not None else None
        _STATE_KEY = setup_key
    return fn(_STATE, item)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ExecutorError(
            "--executor ray needs Ray: pip install 'inon[ray]' (or pip install ray==2.60.0)"
        ) from None
    return ray


def connect(config: ExecutorConfig) -> bool:
    """Connect this process to the cluster (or start a private one); True if we did so."""
    ray = _import_ray()
    if ray.is_initialized():
        return False
    common: dict[str, object] = {"log_to_driver": False, "logging_level": logging.WARNING}
    try:
        if config.address is not None:
            ray.init(address=config.address, **common)
        else:
            # Ray lowers its workers' priority (niceness 15) by default; on a shared machine
            # that starves them behind every other process. Ours run as the driver does.
            os.environ.setdefault("RAY_worker_niceness", "0")
            ray.init(
                num_cpus=config.workers,
                include_dashboard=False,
                object_store_memory=PRIVATE_OBJECT_STORE_BYTES,
                **common,
            )
    except (ConnectionError, RuntimeError, ValueError) as error:
        where = config.address or "a private cluster"
        first_line = str(error).strip().splitlines()[0] if str(error).strip() else repr(error)
        hint = (
            " (a cluster with token authentication also needs RAY_AUTH_MODE=token and its "
            "token in ~/.ray/auth_token or RAY_AUTH_TOKEN)"
            if config.address
            else ""
        )
        raise ExecutorError(f"cannot connect to Ray at {where}: {first_line}{hint}") from None
    return True


def _lost(error: BaseException) -> str:
    return f"its Ray worker was lost ({type(error).__name__})"


def _system_errors(ray: Any) -> tuple[type[BaseException], ...]:
    """What Ray raises for a task whose worker (or node, or result) was lost."""
    exceptions = ray.exceptions
    names = ("WorkerCrashedError", "NodeDiedError", "ObjectLostError")
    return tuple(getattr(exceptions, name) for name in names if hasattr(exceptions, name))


def run_on_ray(
    tasks: Tasks[T, R], config: ExecutorConfig, run: TaskRun[R]
) -> Generator[TaskResult[R], None, None]:
    ray = _import_ray()
    started_here = connect(config)
    lost_errors = _system_errors(ray)
    remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
    setup, fn, items = tasks.setup, tasks.fn, tasks.items
    setup_key = hashlib.sha256(pickle.dumps((setup, tasks.setup_args))).hexdigest()
    args_ref = ray.put(tasks.setup_args)
    queue = TaskQueue(run, tasks, config.max_retries)
    # Every CPU of the cluster works: twice as many tasks queued as there are CPUs (or
    # workers, if more), so a finished task's CPU never waits for the driver.
    cpus = int(ray.cluster_resources().get("CPU", 1))
    window = 2 * max(config.workers, cpus)
    running: dict[Any, int] = {}
    try:
        while queue or running:
            queue.fill(
                running, window, lambda i: remote.remote(setup_key, setup, args_ref, fn, items[i])
            )
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                index = running.pop(ref)
                result = queue.settle(index, partial(ray.get, ref), lost_errors, _lost)
                if result is not None:
                    yield result
    finally:
        for ref in running:
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()
