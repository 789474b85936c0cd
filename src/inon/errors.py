"""The one base exception of inon; each package derives its own from it.

The CLI turns any InonError into one line on stderr and a non-zero exit.
"""

from __future__ import annotations

from pathlib import Path


class InonError(Exception):
    """An error a user can act on: it names the file (when there is one) and the reason."""

    def __init__(self, reason: str, path: str | Path | None = None) -> None:
        self.reason = reason
        self.path = None if path is None else Path(path)
        super().__init__(f"{self.path}: {reason}" if self.path is not None else reason)
