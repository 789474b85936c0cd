"""The serving package's errors: a request that cannot be answered, and a store of kept answers
that cannot be opened or written; each with its HTTP status."""

from __future__ import annotations

from pathlib import Path

from inon.errors import InonError


class ServeError(InonError):
    """A request the service refuses (status 4xx) or a setting it cannot start with."""

    def __init__(self, reason: str, path: str | Path | None = None, *, status: int = 422) -> None:
        super().__init__(reason, path)
        self.status = status


class KeptError(InonError):
    """A store that cannot be opened or written, or a request about an answer it lacks."""

    def __init__(self, reason: str, path: str | Path | None = None, *, status: int = 422) -> None:
        super().__init__(reason, path)
        self.status = status
