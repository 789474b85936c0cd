"""A read-only embedding cache (e.g. experiment train-model with INON_CACHE read-only)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from inon.features import EmbeddingCache, encode_objects
from inon.objects import ObjectTable

sys.path.insert(0, str(Path(__file__).parents[1]))
from readonly import read_only  # noqa: E402


def test_a_read_only_embedding_cache_only_costs_speed(objects: ObjectTable, tmp_path: Path) -> None:
    cache_root = tmp_path / "cache"
    cache_root.mkdir()
    with read_only(cache_root), pytest.warns(UserWarning, match="cannot write the embedding"):
        found = encode_objects(list(objects)[:2], cache=EmbeddingCache(cache_root))
    assert found.vision.shape[0] == 2 and not (cache_root / "embeddings").exists()
