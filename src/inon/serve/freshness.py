"""A running service sees the object registry as it is now: objects registered (or removed,
or given more photos) after it started are answered for without a restart.

Every entry of the registry is renamed into (or out of) its `objects/` folder, which changes
that folder's modification time and link count; `RegistryWatch.check` compares them (one
`stat` per request) and re-reads the registry when they changed. Each worker process of a
service watches for itself, so all of them follow the one folder on disk. A change less than
`RACY_SECONDS` old may share its timestamp with a later one (file times are coarse), so while
the folder is that fresh it is re-read at most every `RECHECK_SECONDS` anyway.
"""

from __future__ import annotations

import os
import threading
import time

from inon.predict import Predictor

RACY_SECONDS = 2.0
RECHECK_SECONDS = 0.25

_Stamp = tuple[int, int, int] | None


class RegistryWatch:
    """Keeps `predictor`'s object table in step with its registry (nothing to do without
    one)."""

    def __init__(self, predictor: Predictor) -> None:
        self.predictor = predictor
        self._lock = threading.Lock()
        self._seen = self._stamp()
        self._refreshed_at = time.monotonic()
        self.refreshes = 0

    def _stamp(self) -> _Stamp:
        registry = self.predictor.registry
        if registry is None:
            return None
        try:
            status = os.stat(registry.objects_dir)
        except OSError:
            return None  # nothing registered yet
        return (status.st_mtime_ns, status.st_nlink, status.st_ino)

    def check(self) -> bool:
        """Re-read the registry when it changed since the last look; True when it did."""
        if self.predictor.registry is None:
            return False
        stamp = self._stamp()
        racy = stamp is not None and time.time_ns() - stamp[0] < RACY_SECONDS * 1e9
        if stamp == self._seen and not (
            racy and time.monotonic() - self._refreshed_at >= RECHECK_SECONDS
        ):
            return False
        with self._lock:
            if stamp == self._seen and time.monotonic() - self._refreshed_at < RECHECK_SECONDS:
                return False  # another thread refreshed meanwhile
            self.predictor.refresh_objects()
            self._seen = stamp
            self._refreshed_at = time.monotonic()
            self.refreshes += 1
        return True
