"""Objects: the paper's object table, the user's registry of objects beyond the paper's 90
(photos, descriptions, container flag and geometry), and the resolution of typed names, so
that a name means one object everywhere (ingest, predict, sim, experiments)."""

from __future__ import annotations

from inon.objects.errors import (
    NameResolutionError,
    ObjectError,
    RegistryError,
    UnknownObjectError,
)
from inon.objects.geometry import Geometry
from inon.objects.names import resolve_typed_name
from inon.objects.registry import (
    ENV_VAR,
    ObjectRegistry,
    RegisteredObject,
    default_registry_dir,
    tokenize,
)
from inon.objects.table import ObjectInfo, ObjectTable

__all__ = [
    "ENV_VAR",
    "Geometry",
    "NameResolutionError",
    "ObjectError",
    "ObjectInfo",
    "ObjectRegistry",
    "ObjectTable",
    "RegisteredObject",
    "RegistryError",
    "UnknownObjectError",
    "default_registry_dir",
    "resolve_typed_name",
    "tokenize",
]
