"""The one place pybullet is imported: quietly.

pybullet prints "pybullet build time: ..." from C (to standard output or standard error,
by build) when it is first imported, in every process (each worker of a parallel stage too).
The import runs with file descriptors 1 and 2 sent to /dev/null, and C's buffers flushed
before they are restored, so nothing of it reaches the terminal or a pipe; everything else is
printed as before.
"""

from __future__ import annotations

import ctypes
import os
import sys
from types import ModuleType
from typing import Any


def _import_quietly() -> ModuleType:
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    libc: Any = ctypes.CDLL(None)
    try:
        with open(os.devnull, "wb") as null:
            for fd in saved:
                os.dup2(null.fileno(), fd)
            import pybullet as module

            libc.fflush(None)  # C's buffered banner goes to /dev/null, not after the restore
    finally:
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
    return module


pybullet = _import_quietly()
