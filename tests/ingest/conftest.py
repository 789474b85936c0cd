from __future__ import annotations

import sys
from pathlib import Path

import pytest

# Lets the test modules import the shared helpers beside them.
sys.path.insert(0, str(Path(__file__).parent))

REPO_ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def ycb_root() -> Path:
    """The verified mirror of the paper's data beside the checkout (../shared/ycblanguage)."""
    return REPO_ROOT.parent / "shared" / "ycblanguage"


@pytest.fixture(scope="session")
def object_names(ycb_root: Path) -> tuple[str, ...]:
    from inon.data import load_objects

    return load_objects(ycb_root).names
