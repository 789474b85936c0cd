"""The errors of inon.objects: an object name that is unknown or unclear, a catalog file or
entry, a registry folder, entry or input that is not valid."""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from pathlib import Path

from inon.errors import MAX_NAME_CHARS, InonError, echo


class ObjectError(InonError):
    """An object name, an object table or a catalog entry that is not valid."""


class UnknownObjectError(ObjectError):
    """An object name that is not in the object table; lists the closest known names."""

    def __init__(self, name: str, known: Sequence[str], path: str | Path | None = None) -> None:
        self.name = name
        self.suggestions = closest_names(name, known)
        hint = f"; closest known names: {', '.join(self.suggestions)}" if self.suggestions else ""
        super().__init__(f"unknown object name {echo(name)}{hint}", path)


class NameResolutionError(ObjectError):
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


class CatalogError(ObjectError):
    """A catalog file or entry that is not valid, or a name the catalog lacks."""


class RegistryError(InonError):
    """A registry folder, entry or input (photo, description, name, geometry) that is not valid."""


def closest_names(name: str, known: Sequence[str], n: int = 5) -> list[str]:
    """Known names closest to `name`: by string similarity, and by shared id prefix (none
    for a name longer than any object's: matching it would cost its length squared)."""
    if len(name) > MAX_NAME_CHARS:
        return []
    scored = difflib.get_close_matches(name, known, n=n, cutoff=0.4)
    prefix = name.split("_")[0].split("-")[0]
    by_number = [k for k in known if prefix and k.startswith(prefix) and k not in scored]
    return (scored + by_number)[:n]
