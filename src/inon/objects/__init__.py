"""The user's own objects: a registry of photos, descriptions, container flag and geometry, so
that names beyond the paper's 90 resolve everywhere (ingest, predict, sim, experiments)."""

from inon.objects.registry import (
    ENV_VAR,
    Geometry,
    ObjectRegistry,
    RegisteredObject,
    RegistryError,
    default_registry_dir,
    tokenize,
)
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
