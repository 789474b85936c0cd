"""Features: object embeddings (vision, language) and the RGB-D transformation."""

from inon.features.errors import FeatureError
from inon.features.objects import (
    EmbeddingCache,
    ObjectEmbeddings,
    encode_objects,
    language_encoder,
    vision_encoder,
)

__all__ = [
    "EmbeddingCache",
    "FeatureError",
    "ObjectEmbeddings",
    "encode_objects",
    "language_encoder",
    "vision_encoder",
]
