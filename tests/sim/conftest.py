"""Fixtures for the simulator tests: the built-in catalog and a physics-only simulator."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from inon.sim.catalog import Catalog, load_catalog
from inon.sim.runner import SimConfig, TrialSimulator


@pytest.fixture(scope="session")
def catalog() -> Catalog:
    return load_catalog()


@pytest.fixture(scope="session")
def physics(catalog: Catalog) -> Iterator[TrialSimulator]:
    """Physics only (no rendering): fast outcomes for the sanity cases."""
    with TrialSimulator(SimConfig(render=False), catalog) as simulator:
        yield simulator
