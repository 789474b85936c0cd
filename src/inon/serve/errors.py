"""The serving package's error: a request that cannot be answered, with its HTTP status."""

from __future__ import annotations

from pathlib import Path

from inon.errors import InonError


class ServeError(InonError):
    """A request the service refuses (status 4xx) or a setting it cannot start with."""

    def __init__(self, reason: str, path: str | Path | None = None, *, status: int = 422) -> None:
        super().__init__(reason, path)
        self.status = status
