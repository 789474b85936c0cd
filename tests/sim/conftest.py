"""Fixtures for the simulator tests: a physics-only simulator (on the built-in catalog)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from inon.objects.catalog import Catalog
from inon.sim.runner import SimConfig, TrialSimulator


@pytest.fixture(scope="session")
def physics(catalog: Catalog) -> Iterator[TrialSimulator]:
    """Physics only (no rendering): fast outcomes for the sanity cases."""
    with TrialSimulator(SimConfig(render=False), catalog) as simulator:
        yield simulator
