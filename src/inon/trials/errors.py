"""The exception of inon.trials."""

from __future__ import annotations

from inon.errors import InonError


class TrialsError(InonError):
    """A trial or a trial dataset is malformed, unreadable or of an unsupported version."""
