"""The manifest of the paper's public data: every file's path, size, sha256 and upstream commit.

The manifest ships inside the package (metadata only, never the data itself).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from inon._io import read_bytes
from inon.data.errors import DataError


@dataclass(frozen=True)
class FileEntry:
    path: str
    sha256: str
    bytes: int
    commit: str


@dataclass(frozen=True)
class Manifest:
    upstream: str
    raw_url_template: str
    files: tuple[FileEntry, ...]
    digest: str  # sha256 of the manifest file: identifies the data a result was computed on

    def url(self, entry: FileEntry) -> str:
        return self.raw_url_template.format(commit=entry.commit, path=entry.path)

    def entry(self, path: str) -> FileEntry:
        for entry in self.files:
            if entry.path == path:
                return entry
        raise DataError(f"{path!r} is not listed in the data manifest")


def load_manifest(path: str | Path | None = None) -> Manifest:
    """Read a manifest file; the default is the one shipped with the package."""
    if path is None:
        raw = resources.files("inon.data").joinpath("MANIFEST.json").read_bytes()
        source: str | Path = "inon/data/MANIFEST.json"
    else:
        source = Path(path)
        raw = read_bytes(source, DataError, "manifest")
    try:
        doc = json.loads(raw)
        files = tuple(
            FileEntry(str(f["path"]), str(f["sha256"]), int(f["bytes"]), str(f["commit"]))
            for f in doc["files"]
        )
        return Manifest(
            str(doc["upstream"]),
            str(doc["raw_url_template"]),
            files,
            hashlib.sha256(raw).hexdigest(),
        )
    except (ValueError, KeyError, TypeError) as exc:
        raise DataError(f"malformed manifest: {exc}", source) from exc


def sha256_file(path: Path, chunk: int = 1 << 20) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()
