"""kill -9 at random moments, then a rerun: no trial lost, none twice, none damaged, and the
same bits as an uninterrupted run. A small version of benchmarks/fault_injection.py (which
does 20 kills of each command, reproduce included, and prints the figures)."""

from __future__ import annotations

import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
from fault_injection import inject_ingest, inject_sim  # noqa: E402


def test_ingest_bags_killed_at_random_moments_loses_nothing(tmp_path: Path) -> None:
    outcome = inject_ingest(tmp_path, kills=3, bags=12, rng=random.Random(1))
    assert outcome.kills >= 1, outcome.line()
    assert (outcome.lost, outcome.corrupt, outcome.duplicated) == ([], [], []), outcome.line()


def test_sim_run_killed_at_random_moments_loses_nothing(tmp_path: Path) -> None:
    outcome = inject_sim(tmp_path, kills=2, trials=3, rng=random.Random(2))
    assert outcome.kills >= 1, outcome.line()
    assert (outcome.lost, outcome.corrupt, outcome.duplicated) == ([], [], []), outcome.line()
