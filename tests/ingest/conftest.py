from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def object_names(ycb_root: Path) -> tuple[str, ...]:
    from inon.data import load_objects

    return load_objects(ycb_root).names
