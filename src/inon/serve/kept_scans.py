"""The scan file of a kept answer: the four arrays the model was given, in one file that is
cheap to write (`scan_file_parts`) and checked when read back (`read_scan_file`)."""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inon.ingest.scans import Scan
from inon.serve.errors import KeptError

ARRAYS = ("pre_rgb", "pre_depth", "post_rgb", "post_depth")
SCAN_MAGIC = b"INONKEPT1\n"


@dataclass(frozen=True)
class KeptScans:
    """The four arrays of an answer's scans, as the model was given them."""

    pre_rgb: np.ndarray
    pre_depth: np.ndarray
    post_rgb: np.ndarray
    post_depth: np.ndarray

    @classmethod
    def of_scans(cls, pre: Scan, post: Scan) -> KeptScans:
        return cls(pre.rgb, pre.depth, post.rgb, post.depth)

    @property
    def pre(self) -> Scan:
        return Scan(self.pre_rgb, self.pre_depth)

    @property
    def post(self) -> Scan:
        return Scan(self.post_rgb, self.post_depth)


def scan_file_parts(scans: KeptScans) -> list[bytes | memoryview]:
    """A scan file in pieces, whose concatenation is the file: `SCAN_MAGIC`, the header's
    length (4 bytes, little-endian), the header (JSON: each array's name, dtype and shape, and
    whether the data are zlib-compressed: a reader takes both; the service writes them raw),
    then each array's bytes (C order), a view of the array itself. Written with one
    os.writev and hashed piece by piece, a 640x480 answer's 4 MB are never copied in memory."""
    arrays = [np.ascontiguousarray(getattr(scans, name)) for name in ARRAYS]
    # Raw: compressing a 640x480 answer's 4 MB cost hundreds of milliseconds of CPU (zlib,
    # level 1) against a few to write it; the size cap bounds the disk.
    compressed = False
    header = json.dumps(
        {
            "arrays": [
                [n, a.dtype.str, list(a.shape)] for n, a in zip(ARRAYS, arrays, strict=True)
            ],
            "zlib": compressed,
        }
    ).encode("utf-8")
    views: list[bytes | memoryview] = [a.data.cast("B") for a in arrays]
    return [SCAN_MAGIC + len(header).to_bytes(4, "little") + header, *views]


def read_scan_file(path: Path) -> KeptScans:
    """The arrays of one scan file (a KeptError naming it when it cannot be read)."""
    try:
        data = path.read_bytes()
    except OSError as error:
        raise KeptError(f"unreadable scan file: {error.strerror}", path) from error
    try:
        if not data.startswith(SCAN_MAGIC):
            raise ValueError("not a kept scan file")
        start = len(SCAN_MAGIC) + 4
        length = int.from_bytes(data[len(SCAN_MAGIC) : start], "little")
        header = json.loads(data[start : start + length])
        payload = data[start + length :]
        if header["zlib"]:
            payload = zlib.decompress(payload)
        arrays: dict[str, np.ndarray] = {}
        offset = 0
        for name, dtype, shape in header["arrays"]:
            kind = np.dtype(dtype)
            size = int(np.prod(shape)) * kind.itemsize
            if offset + size > len(payload):
                raise ValueError("truncated")
            chunk = payload[offset : offset + size]
            arrays[name] = np.frombuffer(chunk, dtype=kind).reshape(shape)
            offset += size
        if offset != len(payload) or set(arrays) != set(ARRAYS):
            raise ValueError("its arrays do not fill it")
        return KeptScans(**arrays)
    except (ValueError, KeyError, TypeError, zlib.error) as error:
        raise KeptError(f"unreadable scan file: {error}", path) from error
