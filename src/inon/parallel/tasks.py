"""What a parallel run is made of, shared by the local and the Ray backends: the executor's
settings (`ExecutorConfig`), the tasks (`Tasks`), their results (`TaskResult`, `TaskRun`) and
the bookkeeping of retries (`TaskQueue`)."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Generator, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from inon.choices import EXECUTOR_KINDS, ExecutorKind
from inon.errors import InonError

DEFAULT_MAX_RETRIES = 2

T = TypeVar("T")
R = TypeVar("R")
TaskFn = Callable[[Any, T], R]  # fn(state, item); a module-level function (picklable)
Setup = Callable[..., Any]


class ExecutorError(InonError):
    """A run that cannot start or go on (no Ray installed, no cluster at an address, ...)."""


@dataclass(frozen=True)
class ExecutorConfig:
    """Where a stage's tasks run.

    kind: "local" (worker processes on this machine; `workers` of them, 1 = in this process)
    or "ray" (tasks on a Ray cluster: the one at `address`, or a private one started on this
    machine with `workers` CPUs when address is None). On Ray every CPU of the cluster runs
    tasks, one each.
    max_retries: how often a task whose worker died is run again before it is given up.
    """

    kind: ExecutorKind = "local"
    workers: int = 1
    address: str | None = None
    max_retries: int = DEFAULT_MAX_RETRIES

    def __post_init__(self) -> None:
        if self.kind not in EXECUTOR_KINDS:
            raise ExecutorError(
                f"--executor must be one of {', '.join(EXECUTOR_KINDS)}, not {self.kind!r}"
            )
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ExecutorError(f"--workers must be at least 1, got {self.workers!r}")
        if self.max_retries < 0:
            raise ExecutorError(f"max_retries must be 0 or more, got {self.max_retries}")
        if self.address is not None and self.kind != "ray":
            raise ExecutorError("--ray-address needs --executor ray")

    def describe(self) -> str:
        if self.kind == "local":
            return f"local, {self.workers} worker process{'es' if self.workers > 1 else ''}"
        return f"ray at {self.address}" if self.address else f"ray, private ({self.workers} CPUs)"

    def as_dict(self) -> dict[str, object]:
        return {"kind": self.kind, "workers": self.workers, "address": self.address}


@dataclass(frozen=True)
class TaskResult(Generic[R]):
    index: int  # the item's position in `items`
    value: R | None
    lost: str | None = None  # why the task was given up (its worker died on every try)


@dataclass(frozen=True)
class TaskLost:
    label: str
    reason: str


@dataclass
class TaskRun(Generic[R]):
    """An iterable over a run's results, once; `retried` and `lost` fill as it goes.

    Use it as a context manager (or call `close`): leaving it early, by an exception or a
    Ctrl-C in the caller, stops the workers at once and drops the tasks not yet finished.
    """

    _results: Generator[TaskResult[R], None, None]
    retried: list[TaskLost] = field(default_factory=list)
    lost: list[TaskLost] = field(default_factory=list)

    def __iter__(self) -> Iterator[TaskResult[R]]:
        return self._results

    def close(self) -> None:
        self._results.close()

    def __enter__(self) -> TaskRun[R]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class Tasks(Generic[T, R]):
    """What a run runs: `fn(state, item)` for every item, `state` being `setup(*setup_args)`
    once per worker; `label(item)` names an item in the run's `retried` and `lost` lists."""

    fn: Callable[[Any, T], R]
    items: Sequence[T]
    setup: Setup | None
    setup_args: tuple[Any, ...]
    label: Callable[[T], str]

    def label_of(self, index: int) -> str:
        return self.label(self.items[index])


@dataclass
class TaskQueue:
    """The items of a run still to start (by index, first in line first) and how often each
    was tried: the bookkeeping of retries, shared by both backends."""

    run: TaskRun[Any]
    tasks: Tasks[Any, Any]
    max_retries: int
    waiting: deque[int] = field(init=False)
    tries: list[int] = field(init=False)

    def __post_init__(self) -> None:
        self.waiting = deque(range(len(self.tasks.items)))
        self.tries = [0] * len(self.tasks.items)

    def __bool__(self) -> bool:
        return bool(self.waiting)

    def fill(self, running: dict[Any, int], window: int, submit: Callable[[int], Any]) -> None:
        """Start tasks, first in line first, until `window` of them are `running` (each
        handle `submit(index)` returns, mapped to its index)."""
        while self.waiting and len(running) < window:
            index = self.waiting.popleft()
            running[submit(index)] = index

    def settle(
        self,
        index: int,
        result: Callable[[], Any],
        lost: tuple[type[BaseException], ...],
        reason: Callable[[BaseException], str],
    ) -> TaskResult[Any] | None:
        """A finished task's result; when `result()` raises one of `lost` (its worker died),
        what `worker_died` makes of it, with `reason(error)`. Other errors propagate."""
        try:
            return TaskResult(index, result())
        except lost as error:
            return self.worker_died(index, reason(error))

    def worker_died(self, index: int, reason: str) -> TaskResult[Any] | None:
        """A task whose worker died: queued again first in line and listed in `retried`
        while it has tries left; else listed in `lost` and returned as a lost result."""
        self.tries[index] += 1
        lost = TaskLost(self.tasks.label_of(index), reason)
        if self.tries[index] > self.max_retries:
            self.run.lost.append(lost)
            return TaskResult(index, None, reason)
        self.run.retried.append(lost)
        self.waiting.appendleft(index)
        return None


def close_state(state: Any) -> None:
    close = getattr(state, "close", None)
    if callable(close):
        close()
