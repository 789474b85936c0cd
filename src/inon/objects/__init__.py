"""The user's own objects: a registry of photos, descriptions, container flag and geometry, so
that names beyond the paper's 90 resolve everywhere (ingest, predict, sim, experiments).

`embed_registered` and `known_objects` (which need the encoders, hence torch) are imported on
first use (PEP 562), so that a command's `--help` does not load torch through this package.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from inon.objects.errors import RegistryError
from inon.objects.geometry import Geometry
from inon.objects.registry import (
    ENV_VAR,
    ObjectRegistry,
    RegisteredObject,
    default_registry_dir,
    tokenize,
)

if TYPE_CHECKING:
    from inon.objects.table import embed_registered, known_objects

__all__ = [
    "ENV_VAR",
    "Geometry",
    "ObjectRegistry",
    "RegisteredObject",
    "RegistryError",
    "default_registry_dir",
    "embed_registered",
    "known_objects",
    "tokenize",
]


def __getattr__(name: str) -> Any:
    if name in ("embed_registered", "known_objects"):
        from inon.objects import table

        return getattr(table, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
