"""Worker processes and Ctrl-C.

A terminal sends Ctrl-C (SIGINT) to every process of the foreground group, so each worker
would print its own KeyboardInterrupt traceback. Workers come from `spawn_context()`: each is
started with SIGINT ignored (an ignored signal stays ignored through exec, so a Ctrl-C during
the worker's start-up imports is not a traceback either), and its initializer
(`quiet_worker`) then makes a Ctrl-C end it at once, silently. The parent alone answers, with
one line. Whatever a worker was writing is a temporary file never renamed into place.

The parent ignores SIGINT only during each fork+exec (a few milliseconds per worker); a
Ctrl-C in exactly that moment is lost and must be pressed again.
"""

from __future__ import annotations

import contextlib
import multiprocessing.context
import os
import signal
import sys
import threading
from collections.abc import Iterator
from types import FrameType

INTERRUPTED_EXIT = 130


def say_interrupted() -> None:
    """The parent's one line for a Ctrl-C."""
    try:
        sys.stderr.write("\ninon: interrupted\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass  # stderr is gone (a closed pipe): the exit status still says it


def _exit_quietly(signum: int, frame: FrameType | None) -> None:
    os._exit(INTERRUPTED_EXIT)


def quiet_worker() -> None:
    """Worker initializer: a Ctrl-C ends this worker at once, without a traceback."""
    signal.signal(signal.SIGINT, _exit_quietly)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set handlers (and receives Ctrl-C)
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _QuietSpawnProcess(multiprocessing.context.SpawnProcess):
    def start(self) -> None:
        with _sigint_ignored():
            super().start()


class _QuietSpawnContext(multiprocessing.context.SpawnContext):
    Process = _QuietSpawnProcess


def spawn_context() -> multiprocessing.context.SpawnContext:
    """The "spawn" context, whose processes start with SIGINT ignored (see the module doc);
    give its pools `initializer=quiet_worker` (or call it in their own initializer)."""
    return _QuietSpawnContext()
