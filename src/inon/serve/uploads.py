"""Uploaded scans -> `inon.predict.Scan`s, decoded and checked as `inon predict` does files.

A request carries either four files (pre_color, pre_depth, post_color, post_depth) or one bag
(its first frame is the pre scan, its last the post scan), decoded by `inon.ingest.scans` as
every other path decodes scans (colour: 8-bit PNG/JPEG or HxWx3 uint8 .npy; depth: 16-bit PNG
or integer .npy in millimetres, or a float .npy in metres). Anything else is a `ServeError`
naming the field, which the service answers with a 4xx.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from inon.errors import InonError
from inon.ingest.scans import Scan, read_bag_scans, read_scan_streams
from inon.serve.errors import ServeError

SCAN_FIELDS = ("pre_color", "pre_depth", "post_color", "post_depth")
BAG_FIELD = "bag"
BAG_SUFFIXES = (".bag", ".mcap", ".db3")


@dataclass(frozen=True)
class Upload:
    """One uploaded file: the form field it came in, the name the client gave it, its bytes."""

    field: str
    filename: str
    file: IO[bytes]

    @property
    def label(self) -> str:
        return f"{self.field} ({self.filename})" if self.filename else self.field


def scans_from_uploads(uploads: Mapping[str, Upload]) -> tuple[Scan, Scan, str]:
    """(pre, post, source) from the uploaded files; source is "scans" or "bag"."""
    given = sorted(uploads)
    if BAG_FIELD in uploads:
        if len(uploads) > 1:
            raise ServeError(
                f"give either a bag or the four scan files, not both (got {', '.join(given)})"
            )
        pre, post = _bag_scans(uploads[BAG_FIELD])
        return pre, post, "bag"
    missing = [name for name in SCAN_FIELDS if name not in uploads]
    if missing:
        raise ServeError(
            f"missing upload(s) {', '.join(missing)}: give pre_color, pre_depth, post_color "
            f"and post_depth, or one bag (got {', '.join(given) or 'no files'})"
        )
    scans = []
    for which in ("pre", "post"):
        color, depth = uploads[f"{which}_color"], uploads[f"{which}_depth"]
        try:
            scans.append(
                read_scan_streams(
                    color.file,
                    depth.file,
                    which=which,
                    color_label=color.label,
                    depth_label=depth.label,
                )
            )
        except InonError as error:
            raise ServeError(str(error)) from error
    return scans[0], scans[1], "scans"


def _bag_scans(upload: Upload) -> tuple[Scan, Scan]:
    suffix = Path(upload.filename).suffix.lower()
    suffix = suffix if suffix in BAG_SUFFIXES else ".bag"
    with tempfile.TemporaryDirectory(prefix="inon-serve-") as folder:
        path = Path(folder) / f"upload{suffix}"
        with path.open("wb") as handle:
            upload.file.seek(0)
            while chunk := upload.file.read(1 << 20):
                handle.write(chunk)
        try:
            return read_bag_scans(path)
        except InonError as error:
            raise ServeError(f"{upload.label}: {error.reason}") from error
