"""`run_tasks` and its local backend (worker processes on this machine).

`run_tasks(fn, items, config, setup=..., setup_args=...)` runs `fn(state, item)` for every
item and yields a `TaskResult` per item as it finishes (in any order; `index` says which).
`state` is `setup(*setup_args)`, built once per worker process and kept while it lives.

Faults: a worker process that dies (killed, out of memory, a crash in native code) loses
the tasks it was running; they are run again, up to `max_retries` times each, and the run's
`retried` list names them. A task given up after that comes back with `lost` set. An
exception raised by `fn` itself is not retried (the same input would fail again): it is
raised in the calling process.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from functools import partial
from typing import Any, TypeVar

from inon._workers import quiet_worker, spawn_context
from inon.parallel.ray_backend import run_on_ray
from inon.parallel.tasks import (
    ExecutorConfig,
    Setup,
    TaskQueue,
    TaskResult,
    TaskRun,
    Tasks,
    close_state,
)

T = TypeVar("T")
R = TypeVar("R")


def _no_results() -> Generator[TaskResult[Any], None, None]:
    yield from ()


def run_tasks(
    fn: Callable[[Any, T], R],
    items: Sequence[T],
    config: ExecutorConfig,
    *,
    setup: Setup | None = None,
    setup_args: tuple[Any, ...] = (),
    label: Callable[[T], str] = str,
) -> TaskRun[R]:
    """Run fn(state, item) for every item where `config` says; see the module doc.

    Items are started in the order given (put the dearest first to avoid a long tail).
    """
    run: TaskRun[R] = TaskRun(_no_results())
    tasks = Tasks(fn, items, setup, setup_args, label)
    if config.kind == "ray":
        run._results = run_on_ray(tasks, config, run)
    elif config.workers == 1 or len(items) <= 1:
        run._results = _run_inline(tasks)
    else:
        run._results = _run_in_processes(tasks, config, run)
    return run


def _run_inline(tasks: Tasks[T, R]) -> Generator[TaskResult[R], None, None]:
    state = tasks.setup(*tasks.setup_args) if tasks.setup is not None else None
    try:
        for index, item in enumerate(tasks.items):
            yield TaskResult(index, tasks.fn(state, item))
    finally:
        close_state(state)


# --- local worker processes
_LOCAL_STATE: Any = None


def _init_local_worker(setup: Setup | None, setup_args: tuple) -> None:
    global _LOCAL_STATE
    quiet_worker()  # a Ctrl-C ends this worker silently (the parent says it, once)
    _LOCAL_STATE = setup(*setup_args) if setup is not None else None


def _call_local(fn: Callable[[Any, Any], Any], item: Any) -> Any:
    return fn(_LOCAL_STATE, item)


def _submit_local(pool: ProcessPoolExecutor, tasks: Tasks[T, R], index: int) -> Future[R]:
    return pool.submit(_call_local, tasks.fn, tasks.items[index])


def _died(_: BaseException) -> str:
    return "a worker process died while it ran"


def _run_in_processes(
    tasks: Tasks[T, R], config: ExecutorConfig, run: TaskRun[R]
) -> Generator[TaskResult[R], None, None]:
    # spawn, not fork: the parent may run a progress-bar thread, and fork copies its locks.
    # The quiet spawn context starts each worker with SIGINT ignored, so a Ctrl-C while it
    # is still starting (unpickling, importing) prints no traceback (inon._workers).
    context = spawn_context()
    queue = TaskQueue(run, tasks, config.max_retries)
    window = 4 * config.workers  # tasks handed to the pool at once: bounded memory
    while queue:
        with ProcessPoolExecutor(
            max_workers=config.workers,
            mp_context=context,
            initializer=_init_local_worker,
            initargs=(tasks.setup, tasks.setup_args),
        ) as pool:
            running: dict[Future[R], int] = {}
            submit = partial(_submit_local, pool, tasks)
            broken = False
            try:
                while queue or running:
                    queue.fill(running, 0 if broken else window, submit)
                    done, _ = wait(running, return_when=FIRST_COMPLETED)
                    for future in done:
                        index = running.pop(future)
                        broken = broken or isinstance(future.exception(), BrokenProcessPool)
                        result = queue.settle(index, future.result, (BrokenProcessPool,), _died)
                        if result is not None:
                            yield result
                    if broken and not running:
                        break  # a fresh pool for what is left
            except BaseException:
                # Interrupted (or closed early): stop now; what finished was yielded already.
                processes = list((getattr(pool, "_processes", None) or {}).values())
                manager = getattr(pool, "_executor_manager_thread", None)
                pool.shutdown(wait=False, cancel_futures=True)
                for process in processes:
                    process.terminate()
                # Wait for the pool's manager thread to see its workers gone and close its
                # wake-up pipe: otherwise the interpreter's exit hook may write to that pipe
                # while the thread closes it, and Python prints an OSError traceback.
                if manager is not None:
                    manager.join(timeout=10)
                raise
