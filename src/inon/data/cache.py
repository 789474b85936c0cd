"""Where inon keeps downloaded data and computed encodings."""

from __future__ import annotations

import os
from pathlib import Path

DATASET_DIRNAME = "ycblanguage"


def cache_dir() -> Path:
    """The cache root: $INON_CACHE, else ~/.cache/inon."""
    env = os.environ.get("INON_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "inon"


def default_data_root() -> Path:
    """The installed copy of the paper's data (holds data/ and src/ as upstream)."""
    return cache_dir() / DATASET_DIRNAME
