"""The experiments' tests' shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

from inon.data import RobotPairs
from inon.experiments.engine.context import ExperimentContext, prepare
from inon.experiments.engine.physical import PhysicalData
from inon.objects import ObjectTable
from physicalcases import physical_data


@pytest.fixture(scope="module")
def ctx(ycb_root: Path) -> ExperimentContext:
    """The paper's data prepared for the experiments (once a module)."""
    return prepare(ycb_root)


@pytest.fixture(scope="module")
def physical(
    ycb_root: Path,
    objects: ObjectTable,
    prior_pairs: RobotPairs,
    tmp_path_factory: pytest.TempPathFactory,
) -> PhysicalData:
    """G of every object and P of the module's `prior_pairs` (a prior of every Robot Pair
    would be a minute of physics)."""
    return physical_data(ycb_root, objects, prior_pairs, tmp_path_factory.mktemp("prior"))
