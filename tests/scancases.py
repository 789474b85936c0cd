"""Files that declare more than they hold: a PNG header of any size (its one IDAT chunk
empty) and a .npy header of any shape (no data), for the size limits of the scan decoder and
of photos. Both are a few dozen bytes, so a test of a 20,000 x 20,000 image costs nothing."""

from __future__ import annotations

import struct
import zlib


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_header(width: int, height: int, *, bit_depth: int = 8, colour_type: int = 2) -> bytes:
    """A PNG declaring width x height (colour type 2: RGB, 0: grey) and holding no pixels."""
    header = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(b""))
        + _chunk(b"IEND", b"")
    )


def npy_header(shape: tuple[int, ...], dtype: str = "<f4") -> bytes:
    """A .npy (format 1.0) declaring `shape` and holding 16 bytes of data."""
    text = repr({"descr": dtype, "fortran_order": False, "shape": shape}).encode() + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text)) + text + bytes(16)
