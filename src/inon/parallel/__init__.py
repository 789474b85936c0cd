"""One way to run a stage's independent tasks in parallel: `local` worker processes on this
machine (the default; Ray is not imported) or a Ray cluster (`inon[ray]`).

A stage gives `run_tasks` a module-level function `fn(state, item)`, the items, and a
`setup(*setup_args)` that builds each worker's state once (a simulator, say). The results come
back to the calling process, which alone writes anything shared (the dataset's files and
index), so a task that is retried after its worker died cannot have written anything twice.
"""

from inon.choices import EXECUTOR_KINDS, ExecutorKind
from inon.parallel.executor import run_tasks
from inon.parallel.tasks import ExecutorConfig, ExecutorError, TaskLost, TaskResult, TaskRun

__all__ = [
    "EXECUTOR_KINDS",
    "ExecutorConfig",
    "ExecutorError",
    "ExecutorKind",
    "TaskLost",
    "TaskResult",
    "TaskRun",
    "run_tasks",
]
