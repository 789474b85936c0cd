"""Session-wide fixtures: the paper's real data (the verified mirror beside the checkout) and
the real object embeddings (computed once, cached under .cache/ in the checkout)."""

from __future__ import annotations

from pathlib import Path

import pytest

from inon.data import ObjectTable, load_objects
from inon.features import EmbeddingCache, ObjectEmbeddings, encode_objects

REPO_ROOT = Path(__file__).resolve().parents[1]
MIRROR = REPO_ROOT.parent / "shared" / "ycblanguage"
TEST_CACHE = REPO_ROOT / ".cache" / "tests"


@pytest.fixture(scope="session")
def ycb_root() -> Path:
    """The paper's data, laid out as upstream (CI has ../shared beside the clone)."""
    if not (MIRROR / "data" / "3class_object_split.json").exists():
        pytest.fail(f"the paper's data mirror is missing: {MIRROR}")
    return MIRROR


@pytest.fixture(scope="session")
def objects(ycb_root: Path) -> ObjectTable:
    return load_objects(ycb_root)


@pytest.fixture(scope="session")
def embeddings(objects: ObjectTable) -> ObjectEmbeddings:
    """The default encoders' embeddings of all 90 objects."""
    return encode_objects(objects, cache=EmbeddingCache(TEST_CACHE))


@pytest.fixture(scope="session")
def embeddings_cache_root() -> Path:
    """An INON_CACHE value under which the `embeddings` fixture's vectors are cached."""
    return TEST_CACHE
