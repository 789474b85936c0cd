"""The one exception type of inon.sim."""

from __future__ import annotations

from inon.errors import InonError


class SimError(InonError):
    """A simulator input a user can fix: a catalog file, an object name, a pair list."""
