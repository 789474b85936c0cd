"""The registry's error: a registry folder, entry or input that is not valid."""

from __future__ import annotations

from inon.errors import InonError


class RegistryError(InonError):
    """A registry folder, entry or input (photo, description, name, geometry) that is not valid."""
