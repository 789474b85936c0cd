"""Atomic file writes: write to a temporary name in the same folder, then rename.

A crash or a bad input never leaves a half-written file under the final name. The temporary
file (`.NAME.XXXXXXXX.tmp`) is locked (flock) while it is written, so the next run can tell
one a killed process left (`remove_stale_temporaries`) from one being written now.
`read_bytes` reads a whole file, its error naming the file and the OS's reason.
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import os
import re
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

from inon.errors import InonError


def read_bytes(path: Path, error: type[InonError], what: str) -> bytes:
    """The file's bytes; an unreadable file is `error` "cannot read WHAT: REASON" naming it."""
    try:
        return path.read_bytes()
    except OSError as exc:
        raise error(f"cannot read {what}: {exc.strerror}", path) from exc


@contextlib.contextmanager
def atomic_open(path: str | Path) -> Iterator[BinaryIO]:
    """Open a temporary file beside `path` for binary writing; rename it over `path` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # released when it is closed, or its process dies
        with os.fdopen(fd, "wb") as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp makes the file private (0600); give it the mode a plain open() would.
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


# The temporary names atomic_open makes (mkstemp's 8 random characters).
TEMPORARY_NAME = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")
# A temporary file is left alone this long after its last write: between closing it (its
# lock released) and renaming it into place, its writer holds no lock.
STALE_AFTER_S = 2.0


def remove_stale_temporaries(folder: str | Path, older_than_s: float = STALE_AFTER_S) -> int:
    """Remove the temporary files of `atomic_open` in `folder` that no live process writes
    (their lock is free) and that were last written `older_than_s` ago or more: what a
    killed writer left. Other files are never touched. Returns how many were removed."""
    removed = 0
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return 0
    for entry in entries:
        if not TEMPORARY_NAME.match(entry.name) or not entry.is_file(follow_symlinks=False):
            continue
        try:
            fd = os.open(entry.path, os.O_RDONLY | os.O_NOFOLLOW)
        except OSError:
            continue  # gone meanwhile (renamed into place), or not ours to open
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # a live writer holds it
            if now - os.fstat(fd).st_mtime >= older_than_s:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
                    removed += 1
        finally:
            os.close(fd)
    return removed


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# Read once at import: os.umask can only be read by setting it, which races with threads.
_UMASK = _read_umask()


def write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_open(path) as handle:
        handle.write(data)


def write_text(path: str | Path, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, obj: Any, indent: int | None = 2) -> None:
    write_text(path, json.dumps(obj, indent=indent, sort_keys=False) + "\n")


def write_npz(path: str | Path, **arrays: Any) -> None:
    """Compressed .npz written atomically."""
    import numpy as np

    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    write_bytes(path, buffer.getvalue())
