"""What every experiment starts from: the data, the object embeddings, and their provenance."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from inon.data.manifest import load_manifest
from inon.data.objects import ObjectTable, load_objects
from inon.data.pairs import AllPairs, RobotPairs, load_all_pairs, load_robot_pairs
from inon.features.objects import (
    EmbeddingCache,
    ObjectEmbeddings,
    encode_objects,
    language_encoder,
    vision_encoder,
)
from inon.features.vision import DEFAULT_CROP


@dataclass
class ExperimentContext:
    objects: ObjectTable
    all_pairs: AllPairs
    robot_pairs: RobotPairs
    embeddings: ObjectEmbeddings
    manifest_digest: str

    def metadata(self) -> dict[str, Any]:
        return {
            "data_manifest_sha256": self.manifest_digest,
            "encoders": self.embeddings.encoders,
            "out_of_vocabulary": self.embeddings.out_of_vocabulary,
        }


def prepare(
    root: Path | None = None,
    *,
    vision: str = "efficientnet-lite0",
    vision_weights: Path | None = None,
    crop: str = DEFAULT_CROP,
    language: str = "glove-6b-50d",
    glove_file: Path | None = None,
    cache_root: Path | None = None,
    on_object: Callable[[str], None] | None = None,
) -> ExperimentContext:
    objects = load_objects(root)
    embeddings = encode_objects(
        objects,
        vision_encoder(vision, vision_weights, crop),
        language_encoder(language, glove_file),
        cache=EmbeddingCache(cache_root),
        on_object=on_object,
    )
    return ExperimentContext(
        objects,
        load_all_pairs(root),
        load_robot_pairs(root, objects=objects),
        embeddings,
        load_manifest().digest,
    )
