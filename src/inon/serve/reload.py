"""A running service follows its model folder: when the folder given to `--model` is replaced
(a fine-tune saved over it: `inon.modelfolder` swaps a whole new folder in by rename, never a
half-written one), the new model answers from then on, without a restart.

How: each prediction request looks at the folder's identity (one `stat` of its path: its inode
and modification time; the rename gives the path a new inode). When it changed, the new folder
is loaded in a thread while the old model goes on answering, then swapped in on the event
loop between two batches (`ModelReload.check`). A folder that fails to load (damaged, or of
other encoders) is logged and the old model goes on; it is tried again when the folder
changes again. Each worker process of a service follows the folder for itself.
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Callable
from pathlib import Path

from inon.errors import InonError
from inon.predict import Predictor

LOG = logging.getLogger("inon.serve")

_Stamp = tuple[int, int] | None


def folder_stamp(folder: Path) -> _Stamp:
    """The identity of a folder's path now (None: nothing there)."""
    try:
        status = os.stat(folder)
    except OSError:
        return None
    return (status.st_ino, status.st_mtime_ns)


class ModelReload:
    """Watches `folder`; `check()` gives the freshly loaded `Predictor` once it is ready."""

    def __init__(self, folder: str | Path, load: Callable[[], Predictor]) -> None:
        self.folder = Path(folder)
        self.load = load
        self._seen = folder_stamp(self.folder)
        self._lock = threading.Lock()
        self._loading: threading.Thread | None = None
        self._ready: Predictor | None = None
        self.reloads = 0
        self.failures = 0

    def check(self) -> Predictor | None:
        """A new predictor to answer with from now on, or None (one stat when nothing
        changed)."""
        with self._lock:
            ready, self._ready = self._ready, None
            if ready is not None:
                self.reloads += 1
                return ready
            if self._loading is not None:
                return None
        stamp = folder_stamp(self.folder)
        if stamp == self._seen or stamp is None:
            return None
        with self._lock:
            if self._loading is None:
                self._seen = stamp
                self._loading = threading.Thread(
                    target=self._load, name="inon-model-reload", daemon=True
                )
                self._loading.start()
        return None

    def _load(self) -> None:
        fresh: Predictor | None = None
        try:
            fresh = self.load()
        except InonError as error:
            self.failures += 1
            LOG.error("inon serve: the replaced model folder was not loaded: %s", error)
        with self._lock:
            self._ready = fresh
            self._loading = None

    def wait(self, timeout: float | None = None) -> None:
        """Until a load in progress has finished (for tests and scripts)."""
        loading = self._loading
        if loading is not None:
            loading.join(timeout)
