"""Pillow helpers shared by the stages that read photos."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from PIL import Image


def to_rgb(image: Image.Image) -> Image.Image:
    """The image as RGB. A palette image with transparency goes through RGBA first: the
    same pixels, without Pillow's warning that such images should be converted to RGBA."""
    if image.mode in ("P", "PA") and "transparency" in image.info or image.mode == "PA":
        image = image.convert("RGBA")
    return image.convert("RGB")
