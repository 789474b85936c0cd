"""The exception of inon.report."""

from __future__ import annotations

from inon.errors import InonError


class ReportError(InonError):
    """Results that the report cannot be built from (missing folder, malformed JSON)."""
