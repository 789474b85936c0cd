"""Small helpers shared by the CLI modules of every stage."""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, ParamSpec, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from inon.errors import InonError, bounded_message

if TYPE_CHECKING:
    from inon.choices import ExecutorKind
    from inon.parallel import ExecutorConfig

P = ParamSpec("P")
R = TypeVar("R")

err_console = Console(stderr=True, soft_wrap=True)  # an error stays one line


def reports_errors(command: Callable[P, R]) -> Callable[P, R]:
    """Turn an InonError into one `error: ...` line on stderr and exit code 1 (at most
    `MAX_MESSAGE_LINES` lines and `MAX_MESSAGE_CHARS` characters, printed as text: brackets
    in it are not markup)."""

    @functools.wraps(command)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return command(*args, **kwargs)
        except InonError as exc:
            text = escape(bounded_message(f"error: {exc}"))
            err_console.print(f"[bold red]error:[/]{text[len('error:') :]}", highlight=False)
            raise typer.Exit(code=1) from None

    return wrapper


def failed(error: InonError) -> typer.Exit:
    """`error: MESSAGE` on stderr and the exit (code 1) to raise, for a command that catches
    its own errors."""
    typer.echo(f"error: {error}", err=True)
    return typer.Exit(code=1)


def progress_bar(console: Console | None = None) -> Progress:
    """The progress display used by every long command (on stderr, so stdout stays data)."""
    return Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console or err_console,
        transient=False,
    )


class BarTask:
    """The one task a transient bar shows: what a long run's callbacks report to."""

    def __init__(self, progress: Progress, task: TaskID) -> None:
        self._progress = progress
        self._task = task

    def advance(self, count: int = 1) -> None:
        self._progress.advance(self._task, count)

    def set_total(self, total: int) -> None:
        self._progress.update(self._task, total=total)


@contextlib.contextmanager
def transient_bar(description: str, total: int | None = None) -> Iterator[BarTask]:
    """The bar of `sim` and `ingest` commands (done count, time left), gone when they end;
    `total` None: not known yet (`BarTask.set_total`)."""
    with Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        transient=True,
    ) as progress:
        yield BarTask(progress, progress.add_task(description, total=total))


EXECUTOR_HELP = (
    "Where the parallel work runs: 'local' (worker processes on this machine) or 'ray' "
    "(a Ray cluster, every CPU of it; needs inon[ray]). Results are the same bit for bit."
)
RAY_ADDRESS_HELP = (
    "With --executor ray: the cluster's address (HOST:PORT, or 'auto' for the one started "
    "on this machine by `ray start`); without it a private one-machine cluster is started."
)


def executor_config(kind: ExecutorKind, workers: int, ray_address: str | None) -> ExecutorConfig:
    """The validated executor settings of a command (an ExecutorError, one line, if bad)."""
    from inon.parallel import ExecutorConfig  # its process pools, when a command runs

    return ExecutorConfig(kind, workers, ray_address)
