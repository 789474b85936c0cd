"""A registered object's photo, read and checked: bounded in bytes and pixels, decodable, big
enough to embed."""

from __future__ import annotations

import io
import re
import warnings
from pathlib import Path

from inon._pil import to_rgb
from inon.objects.errors import RegistryError

_MIN_PHOTO_SIDE = 16
MAX_PHOTO_BYTES = 64 * 1024 * 1024  # read no further: a photo is a few MB
# 8000 x 8000: above any phone camera's photo, far below what fills memory when decoded.
MAX_PHOTO_PIXELS = 64_000_000


def _too_many_pixels(declared: str) -> str:
    return (
        f"photo is {declared}, more than inon reads (at most {MAX_PHOTO_PIXELS:,} pixels, "
        "8000x8000): scale it down"
    )


def read_photo(path: Path) -> tuple[bytes, str]:
    """The photo's bytes and its file suffix; a file that is not a decodable image is an error."""
    from PIL import Image, UnidentifiedImageError  # here: the CLI's --help imports this module

    try:
        with path.open("rb") as handle:  # a size read from the file, never trusted
            data = handle.read(MAX_PHOTO_BYTES + 1)
    except FileNotFoundError as error:
        raise RegistryError("photo not found", path) from error
    except OSError as error:
        raise RegistryError(f"cannot read photo: {error.strerror}", path) from error
    if len(data) > MAX_PHOTO_BYTES:
        raise RegistryError(
            f"photo is larger than {MAX_PHOTO_BYTES // (1024 * 1024)} MB; a photo of an "
            "object needs far less (resize it)",
            path,
        )
    try:
        with warnings.catch_warnings():
            # Pillow's own check of the declared size warns, then fails, far above ours.
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data)) as image:
                kind, size = (image.format or "").lower(), image.size
                if size[0] * size[1] > MAX_PHOTO_PIXELS:
                    raise RegistryError(_too_many_pixels(f"{size[0]}x{size[1]}"), path)
                image.load()  # decode every pixel: a truncated file fails here, not later
                to_rgb(image)
    except (Image.DecompressionBombWarning, Image.DecompressionBombError) as error:
        declared = re.search(r"\((\d+) pixels\)", str(error))
        count = f"{int(declared.group(1)):,} pixels" if declared else "too many pixels"
        raise RegistryError(_too_many_pixels(count), path) from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as error:
        raise RegistryError(f"not an image that decodes: {error}", path) from error
    if min(size) < _MIN_PHOTO_SIDE:
        raise RegistryError(
            f"photo is {size[0]}x{size[1]} pixels; at least {_MIN_PHOTO_SIDE} a side is needed",
            path,
        )
    return data, {"jpeg": ".jpg", "mpo": ".jpg"}.get(kind, f".{kind or 'img'}")
