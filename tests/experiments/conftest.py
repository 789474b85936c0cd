"""The experiments' tests' shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

from inon.experiments.engine.context import ExperimentContext, prepare


@pytest.fixture(scope="module")
def ctx(ycb_root: Path) -> ExperimentContext:
    """The paper's data prepared for the experiments (once a module)."""
    return prepare(ycb_root)
