"""One decoder of scans, colour and depth, for every path into inon: `inon predict` files and
bags, the Python API (`inon.ingest.scans.read_scan`, `inon.client`), `/v1/predict` uploads,
the ROS node's sensor_msgs/Image frames and `inon ingest bags` (through
`inon.ingest.images`, which lays out a message's pixels and leaves units to this module).

Accepted files (told apart by their content, never by their names):
- colour: a PNG or JPEG of 8-bit pixels (RGB, RGBA, grey or palette; read as RGB), or an
  HxWx3 uint8 .npy;
- depth: a 16-bit single-channel PNG or an integer .npy of 16 bits or more, in millimetres;
  or a float .npy in metres.

Millimetres become metres as float32(mm) / float32(1000) (`inon.ingest.units`, the one unit
conversion of every path), one correctly rounded IEEE division: the float32 nearest mm / 1000,
which is also what the simulator stores (it rounds to whole millimetres) and what the paper's
JSON depth maps give. 0 (no return), negative and
non-finite depth become NaN; depth that cannot be a tabletop scan in metres is refused
(`inon.trials.check_depth_scan`).

Sizes are read from a file's header before any pixel is decoded, and a file declaring more
than a full-size scan's 640x480 pixels is refused (a small compressed file can declare a huge
image; a .npy header can declare any shape): only the bytes a scan of the declared size holds
are read. A file of the wrong kind (an 8-bit grey PNG as depth, a 16-bit depth PNG as colour,
a JPEG as depth) is refused with one line naming it.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Literal

import numpy as np
from PIL import Image, JpegImagePlugin, PngImagePlugin

from inon.ingest.bags import is_bag_path, read_scan_pair
from inon.ingest.errors import IngestError
from inon.ingest.units import metres_from_millimetres
from inon.trials import POOL_FACTOR, POOLED_HEIGHT, POOLED_WIDTH, TrialsError, normalize_depth
from inon.trials.trial import check_depth_scan

FULL_HEIGHT = POOLED_HEIGHT * POOL_FACTOR
FULL_WIDTH = POOLED_WIDTH * POOL_FACTOR
MAX_SCAN_PIXELS = FULL_WIDTH * FULL_HEIGHT
SIZES = f"{FULL_WIDTH}x{FULL_HEIGHT} or {POOLED_WIDTH}x{POOLED_HEIGHT}"

_NPY_MAGIC = b"\x93NUMPY"
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_JPEG_MAGIC = b"\xff\xd8\xff"
_NPY_MAX_HEADER = 4096  # np.save writes ~128 bytes
_DEPTH_MODES = ("I;16", "I;16B", "I;16L", "I")  # how Pillow opens a 16-bit grey PNG
_COLOR_MODES = ("RGB", "RGBA", "L", "LA", "P", "PA", "1", "CMYK", "YCbCr")
_DECODE_ERRORS = (OSError, SyntaxError, ValueError, EOFError, IndexError)

Source = Path | IO[bytes]
Label = str | Path | None
Kind = Literal["npy", "png", "jpeg"]


class ScanError(IngestError):
    """A scan file, upload or frame that is not a colour image or depth map inon reads."""


@dataclass(frozen=True)
class Scan:
    """One RGB-D frame: HxWx3 uint8 colour and HxW float32 depth in metres (NaN = invalid)."""

    rgb: np.ndarray
    depth: np.ndarray


def checked_depth(metres: np.ndarray, label: Label) -> np.ndarray:
    """Depth in metres, normalised (NaN invalid), that can be a tabletop scan."""
    metres = normalize_depth(metres)
    try:
        check_depth_scan("depth map", metres)
    except TrialsError as error:
        raise ScanError(error.reason, label) from None
    return metres


def checked_scan(rgb: np.ndarray, depth: np.ndarray, which: str, label: Label = None) -> Scan:
    """A Scan of colour and depth of one size."""
    if rgb.shape[:2] != depth.shape:
        raise ScanError(
            f"{which} scan: colour is {rgb.shape[1]}x{rgb.shape[0]} but depth is "
            f"{depth.shape[1]}x{depth.shape[0]} (WxH)",
            label,
        )
    return Scan(rgb, depth)


# --- files and streams ----------------------------------------------------------------------


def _opened(source: Source) -> IO[bytes]:
    if isinstance(source, Path):
        try:
            return source.open("rb")
        except OSError as error:
            raise ScanError(f"cannot read: {error.strerror}", source) from error
    return source


def _kind(stream: IO[bytes], label: Label) -> Kind:
    """What a stream holds, from its first bytes (its position is kept)."""
    start = stream.tell()
    head = stream.read(len(_PNG_MAGIC))
    stream.seek(start)
    if head.startswith(_NPY_MAGIC):
        return "npy"
    if head.startswith(_PNG_MAGIC):
        return "png"
    if head.startswith(_JPEG_MAGIC):
        return "jpeg"
    raise ScanError("not a PNG, JPEG or .npy file", label)


def _too_large(width: int, height: int) -> str:
    return f"is {width}x{height}, larger than any scan inon reads ({SIZES})"


def _open_image(stream: IO[bytes], kind: Kind, label: Label) -> Image.Image:
    """The image's header only (Pillow decodes on load), refused when it declares more pixels
    than a full-size scan. The format's reader is called directly, so Pillow's decompression
    bomb check (a warning, then an error, both about its own far larger limit) never runs."""
    try:
        if kind == "png":
            image: Image.Image = PngImagePlugin.PngImageFile(stream)
        else:
            image = JpegImagePlugin.JpegImageFile(stream)
    except _DECODE_ERRORS as error:
        raise ScanError(f"not a readable {kind.upper()} image: {error}", label) from error
    if image.width * image.height > MAX_SCAN_PIXELS:
        image.close()
        raise ScanError(f"image {_too_large(image.width, image.height)}", label)
    return image


def _pixels(image: Image.Image, label: Label, mode: str | None = None) -> np.ndarray:
    try:
        with image:
            return np.asarray(image if mode is None else image.convert(mode)).copy()
    except _DECODE_ERRORS as error:
        raise ScanError(f"image does not decode: {error}", label) from error


@dataclass(frozen=True)
class _NpyHeader:
    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    fortran_order: bool


def _npy_header(stream: IO[bytes], label: Label) -> _NpyHeader:
    """A .npy file's declared shape and dtype, read from at most a few KB of header."""
    magic = stream.read(8)
    if len(magic) < 8 or not magic.startswith(_NPY_MAGIC):
        raise ScanError("not a readable .npy array: bad magic", label)
    major = magic[6]
    length_bytes = 2 if major == 1 else 4 if major in (2, 3) else 0
    if not length_bytes:
        raise ScanError(f"not a readable .npy array: unknown format version {major}", label)
    raw_length = stream.read(length_bytes)
    length = int.from_bytes(raw_length, "little") if len(raw_length) == length_bytes else -1
    if not 0 < length <= _NPY_MAX_HEADER:
        raise ScanError(f"not a readable .npy array: a header of {length} bytes", label)
    text = stream.read(length)
    try:
        header = ast.literal_eval(text.decode("utf-8" if major == 3 else "latin1"))
        shape = tuple(int(n) for n in header["shape"])
        dtype = np.dtype(header["descr"])
        fortran = bool(header["fortran_order"])
    except (ValueError, SyntaxError, TypeError, KeyError, MemoryError, UnicodeDecodeError) as e:
        raise ScanError("not a readable .npy array: its header does not parse", label) from e
    if dtype.hasobject or dtype.fields is not None or min(shape, default=0) < 0:
        raise ScanError(f"not an array of numbers: dtype {dtype}, shape {shape}", label)
    return _NpyHeader(shape, dtype, fortran)


def _npy_data(stream: IO[bytes], header: _NpyHeader, label: Label) -> np.ndarray:
    """The array's values: only the bytes its (bounded) shape declares are read."""
    count = math.prod(header.shape)
    wanted = count * header.dtype.itemsize
    data = stream.read(wanted)
    if len(data) != wanted:
        raise ScanError(
            f"not a readable .npy array: {len(data)} bytes of data, its header declares {wanted}",
            label,
        )
    array = np.frombuffer(data, header.dtype).reshape(
        header.shape, order="F" if header.fortran_order else "C"
    )
    return np.ascontiguousarray(array, header.dtype.newbyteorder("="))


def _npy_image(stream: IO[bytes], label: Label) -> tuple[_NpyHeader, np.ndarray]:
    """A .npy header and, when it declares a scan's size at most, its values."""
    header = _npy_header(stream, label)
    if len(header.shape) in (2, 3):
        height, width = header.shape[:2]
        if height * width > MAX_SCAN_PIXELS:
            raise ScanError(f"array {_too_large(width, height)}", label)
    if math.prod(header.shape) > MAX_SCAN_PIXELS * 3:
        raise ScanError(f"array of shape {header.shape} is no scan ({SIZES})", label)
    return header, _npy_data(stream, header, label)


def _read_color(stream: IO[bytes], label: Label) -> np.ndarray:
    kind = _kind(stream, label)
    if kind == "npy":
        header, values = _npy_image(stream, label)
        if header.dtype != np.uint8 or len(header.shape) != 3 or header.shape[2] != 3:
            raise ScanError(
                f"a colour .npy must be HxWx3 uint8, got shape {header.shape} dtype "
                f"{header.dtype}" + _depth_hint(header),
                label,
            )
        return values
    image = _open_image(stream, kind, label)
    if image.mode in _DEPTH_MODES:
        image.close()
        raise ScanError(
            "a 16-bit single-channel PNG is a depth map, not a colour image (give an 8-bit "
            "colour PNG or JPEG)",
            label,
        )
    if image.mode not in _COLOR_MODES:
        image.close()
        raise ScanError(f"a colour image must have 8-bit pixels, this one is {image.mode}", label)
    return _pixels(image, label, "RGB")


def _depth_hint(header: _NpyHeader) -> str:
    return " (an HxW array is a depth map)" if len(header.shape) == 2 else ""


def _read_depth(stream: IO[bytes], label: Label) -> np.ndarray:
    kind = _kind(stream, label)
    if kind == "jpeg":
        raise ScanError(
            "a JPEG is a colour image, not a depth map (give a 16-bit PNG or a .npy)", label
        )
    if kind == "npy":
        header, values = _npy_image(stream, label)
        if len(header.shape) != 2:
            raise ScanError(f"a depth map must be HxW, got shape {header.shape}", label)
        if header.dtype.kind in "iu" and header.dtype.itemsize >= 2:
            return checked_depth(metres_from_millimetres(values), label)
        if header.dtype.kind == "f":
            return checked_depth(values, label)
        raise ScanError(
            "depth must be integer millimetres (16 bits or more) or float metres, got "
            f"{header.dtype}",
            label,
        )
    image = _open_image(stream, kind, label)
    if image.mode not in _DEPTH_MODES:
        mode = image.mode
        image.close()
        if mode in ("L", "P", "1", "LA"):
            reason = "an 8-bit grey image cannot hold depth in millimetres"
        else:
            reason = f"a {mode} image is colour, not a depth map"
        raise ScanError(f"{reason} (give a 16-bit single-channel PNG or a .npy)", label)
    return checked_depth(metres_from_millimetres(_pixels(image, label)), label)


def _decoded(
    source: Source, label: Label, read: Callable[[IO[bytes], Label], np.ndarray]
) -> np.ndarray:
    """`read` of a file (opened and closed here) or of an open binary stream (left open)."""
    label = source if label is None and isinstance(source, Path) else label
    stream = _opened(source)
    try:
        return read(stream, label)
    finally:
        if stream is not source:
            stream.close()


def decode_color_file(source: Source, label: Label = None) -> np.ndarray:
    """HxWx3 uint8 RGB from a colour file or open binary stream (`label` names it)."""
    return _decoded(source, label, _read_color)


def decode_depth_file(source: Source, label: Label = None) -> np.ndarray:
    """HxW float32 metres (NaN invalid) from a depth file or open binary stream."""
    return _decoded(source, label, _read_depth)


def file_role(path: Path) -> Literal["colour", "depth"]:
    """Whether a file holds a colour image or a depth map, from its content: a 16-bit
    single-channel PNG or an HxW .npy is depth; an 8-bit PNG, a JPEG or an HxWx3 .npy colour."""
    with _opened(path) as stream:
        kind = _kind(stream, path)
        if kind == "jpeg":
            return "colour"
        if kind == "npy":
            return "depth" if len(_npy_header(stream, path).shape) == 2 else "colour"
        with _open_image(stream, kind, path) as image:
            return "depth" if image.mode in _DEPTH_MODES else "colour"


def read_scan_streams(
    color: IO[bytes],
    depth: IO[bytes],
    *,
    which: str,
    color_label: str | None = None,
    depth_label: str | None = None,
) -> Scan:
    """A scan from two open binary streams (an uploaded colour image and depth map); the
    labels name the streams in errors."""
    color_label = color_label or f"{which} colour"
    depth_label = depth_label or f"{which} depth"
    rgb = decode_color_file(color, color_label)
    metres = decode_depth_file(depth, depth_label)
    return checked_scan(rgb, metres, which, depth_label)


def read_bag_scans(path: str | Path) -> tuple[Scan, Scan]:
    """The first and last RGB-D frames of a ROS bag (the pre and post scans of a trial)."""

    pre_rgb, post_rgb, pre_depth, post_depth, _ = read_scan_pair(Path(path))
    return Scan(pre_rgb, pre_depth), Scan(post_rgb, post_depth)


def read_scan(paths: Sequence[str | Path], *, which: str) -> Scan:
    """A scan from one bag (its first frame for which="pre", its last for "post") or from a
    colour image and a depth map, given in either order."""

    files = [Path(p) for p in paths]
    for path in files:
        if not path.exists():
            raise ScanError(f"{which} scan: no such file", path)
    if len(files) == 1 and is_bag_path(files[0]):
        pre, post = read_bag_scans(files[0])
        return pre if which == "pre" else post
    if len(files) != 2:
        raise ScanError(
            f"{which} scan: give one bag, or an RGB image and a depth map (got {len(files)} files)"
        )
    roles = {path: file_role(path) for path in files}
    color_files = [p for p in files if roles[p] == "colour"]
    depth_files = [p for p in files if roles[p] == "depth"]
    if len(color_files) != 1 or len(depth_files) != 1:
        raise ScanError(
            f"{which} scan: expected one 8-bit colour image and one depth map (16-bit PNG or "
            f".npy), got {', '.join(f'{p} ({roles[p]})' for p in files)}"
        )
    rgb = decode_color_file(color_files[0])
    depth = decode_depth_file(depth_files[0])
    return checked_scan(rgb, depth, which, depth_files[0])
