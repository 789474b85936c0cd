"""Images for the report: object photo thumbnails, scans as PNG, and data: URIs."""

from __future__ import annotations

import base64
import io
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from inon.features.vision import crop_image
from inon.report.errors import ReportError

# Where the objects stand in every YCB photo's turntable crop (fractions of left, top, right,
# bottom): checked on a montage of the photos, it holds even the widest (the pitcher).
PHOTO_BOX = (0.22, 0.1, 0.78, 0.8)


def data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def photo_thumbnail(path: Path, max_side: int = 220) -> bytes:
    """A JPEG of the middle of the turntable in the photo at `path` (the photos show the whole
    rig; the vision encoder's object crop misses thin or transparent objects), its longer
    side at most `max_side` pixels."""
    try:
        with Image.open(path) as photo:
            # JPEG decodes at a reduced scale directly: the thumbnail needs a fraction of it.
            photo.draft("RGB", (2 * max_side, 2 * max_side))
            table = crop_image(photo.convert("RGB"), "turntable")
            width, height = table.size
            left, top, right, bottom = PHOTO_BOX
            image = table.crop(
                (int(left * width), int(top * height), int(right * width), int(bottom * height))
            )
            image.thumbnail((max_side, max_side), Image.Resampling.LANCZOS)
            buffer = io.BytesIO()
            image.save(buffer, format="JPEG", quality=82, optimize=True)
    except (OSError, UnidentifiedImageError) as error:
        raise ReportError(f"cannot read the object photo: {error}", path) from error
    return buffer.getvalue()


def scan_png(rgb: np.ndarray, min_width: int = 256) -> bytes:
    """An HxWx3 uint8 scan as PNG, enlarged by a whole factor (nearest neighbour, so pooled
    64x48 cells stay visible as cells) until it is at least `min_width` wide."""
    image = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8), mode="RGB")
    factor = max(1, -(-min_width // image.width))
    if factor > 1:
        image = image.resize(
            (image.width * factor, image.height * factor), Image.Resampling.NEAREST
        )
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()
