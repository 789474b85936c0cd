"""Errors of the data stage."""

from __future__ import annotations

from inon.errors import InonError


class DataError(InonError):
    """A data file is missing, corrupted or malformed."""
