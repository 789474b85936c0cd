"""kill -9 at random moments, then a rerun: no trial lost, none twice, none damaged, and the
same bits as an uninterrupted run. A small version of benchmarks/fault_injection.py (which
does 20 kills of each command, reproduce included, and prints the figures)."""

from __future__ import annotations

import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
from fault_injection import (  # noqa: E402
    inject_ingest,
    inject_kept,
    inject_objects,
    inject_reproduce,
    inject_sim,
)
from inon.features import ObjectEmbeddings  # noqa: E402


def test_ingest_bags_killed_at_random_moments_loses_nothing(tmp_path: Path) -> None:
    outcome = inject_ingest(tmp_path, kills=3, bags=12, rng=random.Random(1))
    assert outcome.kills >= 1, outcome.line()
    assert (outcome.lost, outcome.corrupt, outcome.duplicated) == ([], [], []), outcome.line()


def test_sim_run_killed_at_random_moments_loses_nothing(tmp_path: Path) -> None:
    outcome = inject_sim(tmp_path, kills=2, trials=3, rng=random.Random(2))
    assert outcome.kills >= 1, outcome.line()
    assert (outcome.lost, outcome.corrupt, outcome.duplicated) == ([], [], []), outcome.line()


def test_reproduce_killed_at_random_moments_gives_the_uninterrupted_results(
    tmp_path: Path,
    ycb_root: Path,
    small_trials: Path,
    embeddings: ObjectEmbeddings,  # encoded into the cache below before any run
    embeddings_cache_root: Path,
) -> None:
    """A tiny reproduce (your trials, 1 seed, 1 epoch, no prior, no learning curve): every
    result file of the resumed runs equals the uninterrupted run's (JSON by its numbers;
    tables, figures and weights byte for byte)."""
    outcome = inject_reproduce(
        tmp_path,
        kills=1,  # each run costs about 14 s of CPU; the benchmark does 20 kills
        mirror=ycb_root,
        rng=random.Random(3),
        trials=small_trials,
        cache=embeddings_cache_root,
        warm=False,
    )
    assert outcome.kills >= 1, outcome.line()
    assert (outcome.lost, outcome.corrupt) == ([], []), outcome.line()


def test_a_loaded_service_killed_at_random_moments_keeps_every_answer_it_gave(
    tmp_path: Path, ycb_root: Path
) -> None:
    """`inon serve --keep` under 8 clients, SIGKILLed twice at random moments: every answer
    a client was told was kept is in the store, and `inon kept verify` finds nothing wrong."""
    outcome = inject_kept(tmp_path, kills=2, rng=random.Random(4), root=ycb_root, window_s=1.0)
    assert outcome.kills == 2, outcome.line()
    assert (outcome.lost, outcome.corrupt) == ([], []), outcome.line()


def test_objects_add_killed_at_random_moments_registers_each_object_whole(
    tmp_path: Path, ycb_root: Path
) -> None:
    outcome = inject_objects(
        tmp_path, kills=2, mirror=ycb_root, rng=random.Random(4), photo_side=200
    )
    assert outcome.runs == 2, outcome.line()
    assert (outcome.lost, outcome.mixed, outcome.temporary_files) == ([], [], 0), outcome.line()
