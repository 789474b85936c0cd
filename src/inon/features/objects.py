"""Object embeddings: every object's vision and language vector, cached on disk.

The cache key is the encoder's name (which includes its preprocessing) and a hash of the
input (the photo bytes, or the expressions' tokens), so changing either recomputes, and
nothing else does.
"""

from __future__ import annotations

import hashlib
import io
import json
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from inon._io import write_bytes
from inon.choices import one_of
from inon.data.cache import cache_dir
from inon.features.errors import FeatureError
from inon.features.language import Glove6B50d, GloveTextFile, LanguageEncoder, MiniLM
from inon.features.vision import (
    CROPS,
    DEFAULT_CROP,
    EfficientNetLite0,
    ResNet152File,
    VisionEncoder,
    check_crop,
    load_image,
)
from inon.objects.errors import UnknownObjectError
from inon.objects.registry import ObjectRegistry
from inon.objects.table import ObjectInfo, ObjectTable


@dataclass
class ObjectEmbeddings:
    names: tuple[str, ...]
    vision: np.ndarray  # (n_objects, vision_dim)
    language: np.ndarray  # (n_objects, language_dim)
    vision_encoder: str
    language_encoder: str
    out_of_vocabulary: dict[str, list[str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._row = {n: i for i, n in enumerate(self.names)}
        for modality, table in (("vision", self.vision), ("language", self.language)):
            finite = np.isfinite(np.asarray(table)).all(axis=-1)
            if not finite.all():
                bad = [self.names[i] for i in np.flatnonzero(~finite)]
                raise FeatureError(
                    f"the {modality} embedding of {len(bad)} object(s) holds NaN or infinite "
                    f"values (e.g. {bad[0]}): recompute them (their cache entry is damaged)"
                )

    def row(self, name: str) -> int:
        try:
            return self._row[name]
        except KeyError:
            raise UnknownObjectError(name, self.names) from None

    def pair_deltas(
        self, grasped: Sequence[str], target: Sequence[str]
    ) -> tuple[np.ndarray, np.ndarray]:
        """O_G minus O_T, per modality: (N, vision_dim) and (N, language_dim)."""
        g = [self.row(n) for n in grasped]
        t = [self.row(n) for n in target]
        return self.vision[g] - self.vision[t], self.language[g] - self.language[t]

    @property
    def encoders(self) -> dict[str, str]:
        return {"vision": self.vision_encoder, "language": self.language_encoder}

    def updated(self, other: ObjectEmbeddings) -> ObjectEmbeddings:
        """These embeddings with `other`'s rows added (a name in both takes `other`'s row);
        both must come from the same encoders."""
        if other.encoders != self.encoders:
            raise FeatureError(
                f"cannot merge embeddings of encoders {other.encoders} into {self.encoders}"
            )
        names = list(self.names) + [n for n in other.names if n not in self._row]
        vision = np.empty((len(names), self.vision.shape[1]), np.float32)
        language = np.empty((len(names), self.language.shape[1]), np.float32)
        for row, name in enumerate(names):
            source = other if name in other._row else self
            vision[row] = source.vision[source.row(name)]
            language[row] = source.language[source.row(name)]
        return ObjectEmbeddings(
            tuple(names),
            vision,
            language,
            self.vision_encoder,
            self.language_encoder,
            self.out_of_vocabulary | other.out_of_vocabulary,
        )


def vision_encoder(
    name: str, weights: Path | None = None, crop: str = DEFAULT_CROP
) -> VisionEncoder:
    """By name: efficientnet-lite0 (default, shipped weights) or resnet152 (needs `weights`)."""
    if name == "efficientnet-lite0":
        return EfficientNetLite0(crop=check_crop(crop))
    if name == "resnet152":
        if weights is None:
            raise FeatureError(
                "resnet152 needs a torchvision-format weights file (--vision-weights)"
            )
        return ResNet152File(weights, crop=check_crop(crop))
    raise FeatureError(f"unknown vision encoder {name!r}; choose efficientnet-lite0 or resnet152")


def language_encoder(name: str, glove_file: Path | None = None) -> LanguageEncoder:
    """By name: glove-6b-50d (default), glove-file (needs `glove_file`), or minilm."""
    if name == "glove-6b-50d":
        return Glove6B50d()
    if name == "glove-file":
        if glove_file is None:
            raise FeatureError("glove-file needs the path of a GloVe text file (--glove-file)")
        return GloveTextFile(glove_file)
    if name == "minilm":
        return MiniLM()
    raise FeatureError(
        f"unknown language encoder {name!r}; choose glove-6b-50d, glove-file, minilm"
    )


def encoders_from_names(
    encoders: Mapping[str, str],
    *,
    vision_weights: Path | None = None,
    glove_file: Path | None = None,
) -> tuple[VisionEncoder, LanguageEncoder]:
    """The encoders a model recorded by name (`ObjectEmbeddings.encoders`), rebuilt to embed
    objects it has not seen. Encoders whose weights are a user's file (ResNet-152, a GloVe
    file) need that file, and it must be the very one (its name holds a digest)."""
    vision_name, language_name = encoders.get("vision", ""), encoders.get("language", "")
    if not vision_name or not language_name:
        raise FeatureError(
            "the model records no object encoders (it was trained without object data), so it "
            "cannot embed new objects"
        )
    model, _, crop_name = vision_name.partition("/")
    crop = one_of(crop_name, CROPS)
    if crop is None:
        raise FeatureError(f"the model's vision encoder {vision_name!r} is not one inon knows")
    vision: VisionEncoder
    if model == "efficientnet-lite0":
        vision = EfficientNetLite0(crop=crop)
    elif model.startswith("resnet152:"):
        if vision_weights is None:
            raise FeatureError(
                f"the model's vision encoder is {vision_name!r}: give its ResNet-152 weights "
                "file to embed new objects"
            )
        vision = ResNet152File(vision_weights, crop=crop)
    else:
        raise FeatureError(f"the model's vision encoder {vision_name!r} is not one inon knows")
    language: LanguageEncoder
    if language_name == "glove-6b-50d":
        language = Glove6B50d()
    elif language_name == "all-minilm-l6-v2":
        language = MiniLM()
    elif language_name.startswith("glove-file:"):
        if glove_file is None:
            raise FeatureError(
                f"the model's language encoder is {language_name!r}: give its GloVe file to "
                "embed new objects"
            )
        language = GloveTextFile(glove_file)
    else:
        raise FeatureError(f"the model's language encoder {language_name!r} is not one inon knows")
    for built, wanted in ((vision.name, vision_name), (language.name, language_name)):
        if built != wanted:
            raise FeatureError(
                f"the file given builds encoder {built!r}, but the model was trained with "
                f"{wanted!r}"
            )
    return vision, language


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


class EmbeddingCache:
    """One .npy per (encoder, input hash) under `<cache>/embeddings/`."""

    def __init__(self, root: Path | None = None) -> None:
        self.root = (root or cache_dir()) / "embeddings"
        self._warned_unwritable = False

    def path(self, encoder: str, digest: str) -> Path:
        return self.root / _safe(encoder) / f"{digest}.npy"

    def get(self, encoder: str, digest: str) -> np.ndarray | None:
        """The cached vector, or None (absent, unreadable or damaged: recompute and put)."""
        path = self.path(encoder, digest)
        try:
            vector = np.load(path, allow_pickle=False)
        except (OSError, ValueError):
            return None
        if vector.ndim != 1 or vector.dtype.kind != "f" or not np.isfinite(vector).all():
            warnings.warn(
                f"inon: {path}: damaged cached embedding (NaN, infinite or not a vector); "
                "recomputing it",
                stacklevel=2,
            )
            return None
        return vector

    def put(self, encoder: str, digest: str, vector: np.ndarray) -> None:
        """Cache a vector; a cache that cannot be written (read-only) only costs speed."""
        vector = np.asarray(vector, dtype=np.float32)
        path = self.path(encoder, digest)
        if not np.isfinite(vector).all():
            raise FeatureError(f"encoder {encoder} gave NaN or infinite values", path)
        buffer = io.BytesIO()
        np.save(buffer, vector, allow_pickle=False)
        try:
            write_bytes(path, buffer.getvalue())
        except OSError as error:
            if not self._warned_unwritable:
                warnings.warn(
                    f"inon: cannot write the embedding cache ({error.strerror}: "
                    f"{error.filename or self.root}); embeddings are computed without it",
                    stacklevel=2,
                )
                self._warned_unwritable = True


def _vision_digest(obj: ObjectInfo) -> str:
    digest = hashlib.sha256()
    for path in obj.image_paths:
        try:
            digest.update(hashlib.sha256(path.read_bytes()).digest())
        except OSError as exc:
            raise FeatureError(f"cannot read image of {obj.name}: {exc.strerror}", path) from exc
    return digest.hexdigest()


def _language_digest(obj: ObjectInfo) -> str:
    return hashlib.sha256(json.dumps(obj.expressions).encode()).hexdigest()


def encode_objects(
    objects: ObjectTable | Sequence[ObjectInfo],
    vision: VisionEncoder | None = None,
    language: LanguageEncoder | None = None,
    *,
    cache: EmbeddingCache | None = None,
    use_cache: bool = True,
    on_object: Callable[[str], None] | None = None,
    on_unencodable: Callable[[ObjectInfo, str], bool] | None = None,
) -> ObjectEmbeddings:
    """Embed every object (its photos averaged, its expressions' words averaged).

    An object whose descriptions the language encoder cannot encode (no word has a vector)
    is a FeatureError naming it; with `on_unencodable`, it is left out instead when
    `on_unencodable(object, reason)` says True."""
    vision = vision or EfficientNetLite0()
    language = language or Glove6B50d()
    cache = cache or EmbeddingCache()
    items = list(objects)
    vision_rows, language_rows, oov = [], [], {}
    kept = []
    for obj in items:
        language_digest = _language_digest(obj)
        language_vector = cache.get(language.name, language_digest) if use_cache else None
        language_is_new = language_vector is None
        if language_vector is None:
            try:
                language_vector = language.encode(obj.expressions)
            except FeatureError as error:
                reason = (
                    f"object {obj.name!r}: none of the words of its descriptions has a "
                    f"{language.name} vector ({error.reason})"
                )
                if on_unencodable is not None and on_unencodable(obj, reason):
                    continue
                raise FeatureError(reason) from None
        digest = _vision_digest(obj)
        vector = cache.get(vision.name, digest) if use_cache else None
        if vector is None:
            images = [load_image(p) for p in obj.image_paths]
            vector = vision.encode(images).mean(axis=0)
            cache.put(vision.name, digest, vector)
        if language_is_new:  # cached only once the whole object encodes (its photos too)
            cache.put(language.name, language_digest, language_vector)
        vision_rows.append(vector)
        language_rows.append(language_vector)
        kept.append(obj)
        missing = language.out_of_vocabulary(obj.expressions)
        if missing:
            oov[obj.name] = missing
        if on_object is not None:
            on_object(obj.name)
    return ObjectEmbeddings(
        tuple(o.name for o in kept),
        np.stack(vision_rows).astype(np.float32),
        np.stack(language_rows).astype(np.float32),
        vision.name,
        language.name,
        oov,
    )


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
