"""The exceptions of inon.ingest."""

from __future__ import annotations

from inon.errors import InonError


class IngestError(InonError):
    """A source file (bag, trial JSON, pairs CSV) cannot be ingested; names the file and why."""
