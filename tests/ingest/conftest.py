from __future__ import annotations

import sys
from pathlib import Path

import pytest

# Lets the test modules import the shared helpers beside them.
sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session")
def object_names(ycb_root: Path) -> tuple[str, ...]:
    from inon.data import load_objects

    return load_objects(ycb_root).names
