"""The exceptions of inon.ingest."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from inon.errors import InonError, echo


class IngestError(InonError):
    """A source file (bag, trial JSON, pairs CSV) cannot be ingested; names the file and why."""


class NameResolutionError(IngestError):
    """A typed object name matches no catalog name, or several equally well."""

    def __init__(
        self,
        typed: str,
        reason: str,
        candidates: Sequence[str] = (),
        path: str | Path | None = None,
    ) -> None:
        self.typed = typed
        self.candidates = tuple(candidates)
        listed = f"; candidates: {', '.join(self.candidates)}" if self.candidates else ""
        super().__init__(f"object name {echo(typed)} {reason}{listed}", path)
