"""Object encoders with the real shipped weights and word vectors, and their disk cache."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from inon.features import EmbeddingCache, FeatureError, ObjectEmbeddings, encode_objects
from inon.features.language import Glove6B50d, GloveTextFile
from inon.features.resnet import resnet152
from inon.features.vision import (
    EfficientNetLite0,
    ResNet152File,
    crop_image,
    load_image,
    object_box,
)
from inon.objects import ObjectInfo, ObjectTable


def test_default_embeddings_shapes_and_oov(embeddings: ObjectEmbeddings) -> None:
    assert embeddings.vision.shape == (90, 1280) and embeddings.language.shape == (90, 50)
    assert np.isfinite(embeddings.vision).all() and np.isfinite(embeddings.language).all()
    assert embeddings.encoders == {
        "vision": "efficientnet-lite0/full",
        "language": "glove-6b-50d",
    }
    assert embeddings.out_of_vocabulary["027-skillet"] == ["skilett"]  # a typo in the data
    vision, language = embeddings.pair_deltas(["065-a_cups"], ["065-a_cups"])
    assert not vision.any() and not language.any()


def test_similar_objects_are_closer(embeddings: ObjectEmbeddings) -> None:
    """Two cups of the YCB set look and read more alike than a cup and a power drill."""

    def distance(a: str, b: str, table: np.ndarray) -> float:
        return float(np.linalg.norm(table[embeddings.row(a)] - table[embeddings.row(b)]))

    for table in (embeddings.vision, embeddings.language):
        assert distance("065-a_cups", "065-b_cups", table) < distance(
            "065-a_cups", "035_power_drill", table
        )


def test_cache_is_used_and_keyed_by_input(objects: ObjectTable, tmp_path: Path) -> None:
    cups = [objects.resolve("065-a_cups"), objects.resolve("063-f_marbles")]
    cache = EmbeddingCache(tmp_path)
    first = encode_objects(cups, cache=cache)
    files = sorted(cache.root.rglob("*.npy"))
    assert len(files) == 4  # 2 objects x 2 encoders

    class Exploding(EfficientNetLite0):
        def encode(self, images: object) -> np.ndarray:
            raise AssertionError("the cache should have answered")

    second = encode_objects(cups, vision=Exploding(), cache=cache)
    np.testing.assert_array_equal(first.vision, second.vision)
    other_crop = encode_objects(cups[:1], vision=EfficientNetLite0(crop="object"), cache=cache)
    assert not np.allclose(other_crop.vision[0], first.vision[0])


def test_image_that_does_not_decode(objects: ObjectTable, tmp_path: Path) -> None:
    bad = tmp_path / "broken.jpeg"
    bad.write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    cup = objects.resolve("065-a_cups")
    broken = ObjectInfo(cup.id, cup.name, (bad,), cup.expressions, cup.is_container, cup.fold)
    cache = EmbeddingCache(tmp_path / "cache")
    with pytest.raises(FeatureError) as info:
        encode_objects([broken], cache=cache)
    assert "broken.jpeg" in str(info.value) and "does not decode" in str(info.value)
    assert not list((tmp_path / "cache").rglob("*.npy")), "no cache entry for a failed object"


# YCB objects that have an ImageNet class of their own.
IMAGENET_CLASS = {
    "011_banana": 954,
    "013_apple": 948,
    "014_lemon": 951,
    "017_orange": 950,
    "012_strawberry": 949,
    "048_hammer": 587,
    "035_power_drill": 740,
    "038_padlock": 695,
    "056_tennis_ball": 852,
    "058_golf_ball": 574,
    "055_baseball": 429,
    "053_mini_soccer_ball": 805,
    "044_flat_screwdriver": 784,
    "025_mug": 504,
}


def test_object_crop_helps_imagenet_recognition(ycb_root: Path) -> None:
    """With the shipped weights and our preprocessing, the object crop lets the network see
    the object: its ImageNet class is in the top 5 far more often than on the whole turntable
    (measured: 6 of 14 against 1 of 14)."""
    images = [load_image(ycb_root / f"data/imgs/{name}.jpeg") for name in IMAGENET_CLASS]
    hits = {}
    for crop in ("object", "turntable"):
        logits = EfficientNetLite0(crop=crop).classify(images)
        top5 = np.argsort(-logits, axis=1)[:, :5]
        hits[crop] = sum(c in row for c, row in zip(IMAGENET_CLASS.values(), top5, strict=True))
    assert hits["object"] >= 5 and hits["object"] > hits["turntable"] + 2


def test_object_crop_finds_the_object(ycb_root: Path) -> None:
    image = load_image(ycb_root / "data/imgs/065-a_cups.jpeg")
    crop = crop_image(image, "object")
    assert crop.size[0] == crop.size[1] and crop.size[0] < image.size[0] // 2
    pixels = np.asarray(crop, dtype=np.float32) / 255
    saturation = (pixels.max(axis=2) - pixels.min(axis=2)) / np.maximum(pixels.max(axis=2), 1e-6)
    whole = np.asarray(image, dtype=np.float32) / 255
    whole_sat = (whole.max(axis=2) - whole.min(axis=2)) / np.maximum(whole.max(axis=2), 1e-6)
    # the cup is the only strongly coloured thing: far denser in its crop than in the photo
    assert (saturation > 0.6).mean() > 10 * (whole_sat > 0.6).mean()


def test_object_box_none_on_blank() -> None:
    assert object_box(np.full((200, 300, 3), 235, dtype=np.uint8)) is None


def test_glove_text_file(tmp_path: Path) -> None:
    path = tmp_path / "tiny.txt"
    path.write_text("red 1 0 0\ncup 0 1 0\nbig 0 0 1\n")
    glove = GloveTextFile(path)
    assert glove.dim == 3
    np.testing.assert_allclose(glove.encode([["red", "cup"], ["zzz"]]), [0.5, 0.5, 0])
    assert glove.out_of_vocabulary([["red", "zzz"]]) == ["zzz"]
    with pytest.raises(FeatureError, match="no token"):
        glove.encode([["zzz"]])
    bad = tmp_path / "bad.txt"
    bad.write_text("red 1 0 0\ncup 0 x 0\n")
    with pytest.raises(FeatureError, match="line 2"):
        GloveTextFile(bad).encode([["red"]])


def test_glove_50d_package() -> None:
    glove = Glove6B50d()
    vector = glove.encode([["small", "red", "cup"]])
    assert vector.shape == (50,) and np.abs(vector).sum() > 0
    assert glove.out_of_vocabulary([["cup", "qqqzzzx"]]) == ["qqqzzzx"]


def test_resnet152_loads_torchvision_named_weights(tmp_path: Path, ycb_root: Path) -> None:
    weights = tmp_path / "resnet152.pth"
    torch.save(resnet152().state_dict(), weights)
    encoder = ResNet152File(weights)
    features = encoder.encode([Image.new("RGB", (64, 64), (200, 10, 10))])
    assert features.shape == (1, 2048)
    assert encoder.name.startswith("resnet152:")
    wrong = tmp_path / "wrong.pth"
    torch.save({"fc.weight": torch.zeros(3, 3)}, wrong)
    with pytest.raises(FeatureError, match="not ResNet-152 weights"):
        ResNet152File(wrong).encode([Image.new("RGB", (64, 64))])


def test_minilm_sentence_embeddings(objects: ObjectTable, tmp_path: Path) -> None:
    pytest.importorskip("sentence_transformers", reason="the optional extra inon[minilm]")
    from inon.features.language import MiniLM

    names = ["065-a_cups", "065-b_cups", "035_power_drill"]
    emb = encode_objects(
        [objects.resolve(n) for n in names], language=MiniLM(), cache=EmbeddingCache(tmp_path)
    )
    assert emb.language.shape == (3, 384) and emb.language_encoder == "all-minilm-l6-v2"
    cups = np.linalg.norm(emb.language[0] - emb.language[1])
    assert cups < np.linalg.norm(emb.language[0] - emb.language[2])
