"""Every object a name can mean: the paper's table joined with a registry, and the embeddings
of the registry's objects computed with given encoders (cached in the registry)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from inon.data.objects import ObjectInfo, ObjectTable, load_objects
from inon.features.language import LanguageEncoder
from inon.features.objects import EmbeddingCache, ObjectEmbeddings, encode_objects
from inon.features.vision import VisionEncoder
from inon.objects.registry import ObjectRegistry


def known_objects(
    root: str | Path | None = None, registry: ObjectRegistry | None = None
) -> ObjectTable:
    """The paper's objects (from `root`, default: the installed data) and, with a registry,
    the registered ones (and extra photos registered for the paper's)."""
    paper = load_objects(root)
    return paper if registry is None else registry.object_table(paper)


def embed_registered(
    objects: Sequence[ObjectInfo],
    registry: ObjectRegistry,
    vision: VisionEncoder,
    language: LanguageEncoder,
) -> ObjectEmbeddings:
    """Embeddings of these objects (their photos averaged) with these encoders, cached in the
    registry folder by encoder name and input hash."""
    return encode_objects(
        objects, vision, language, cache=EmbeddingCache(registry.embedding_cache_root)
    )
