"""A real Ray cluster on 127.0.0.1 for the tests of this folder, started once per test run."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from raycluster import RayCluster, ray_head


@pytest.fixture(scope="session")
def ray_cluster() -> Iterator[RayCluster]:
    # Workers at the tests' own priority: Ray's default (niceness 15) starves them on a busy
    # machine. `ray start` takes it from the environment.
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("RAY_worker_niceness", "0")
        with ray_head() as cluster:
            yield cluster
