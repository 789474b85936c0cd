"""The experiments' one exception type."""

from __future__ import annotations

from inon.errors import InonError


class ExperimentError(InonError):
    """An experiment that cannot run on the data it was given."""
