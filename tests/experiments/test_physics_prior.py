"""The physics prior: shares of simulated drops, cached and resumed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from inon.experiments.engine.physics_prior import (
    PriorConfig,
    physics_prior,
    prior_path,
    with_settings,
)
from inon.sim.errors import SimError
from inon.sim.runner import SimConfig, TrialSimulator

PAIRS = [("063-b_marbles", "065-j_cups"), ("003_cracker_box", "065-a_cups")]


def test_prior_counts_drops_and_is_cached(tmp_path: Path) -> None:
    config = PriorConfig(drops=2)
    prior = physics_prior(PAIRS, config, cache_root=tmp_path)
    assert prior.shares("063-b_marbles", "065-j_cups") == (1.0, 1.0)  # marble: inside a cup
    assert prior.shares("003_cracker_box", "065-a_cups")[0] == 0.0  # a box never in a cup
    features = prior.features([p[0] for p in PAIRS], [p[1] for p in PAIRS])
    assert features.shape == (2, 2)
    # The drops are the simulator's own trials at the prior's settings (physics only).
    with TrialSimulator(SimConfig(trials=2, render=False, settings=config.settings)) as sim:
        outcomes = [sim.outcome("003_cracker_box", "065-a_cups", t) for t in range(2)]
    assert prior.counts[PAIRS[1]] == (
        sum(o.label_in for o in outcomes),
        sum(o.label_on for o in outcomes),
        2,
    )
    # Cached: a second call simulates nothing (no total to do), a new pair only itself.
    totals: list[int] = []
    physics_prior(PAIRS, config, cache_root=tmp_path, on_total=totals.append)
    physics_prior(
        [*PAIRS, ("062_dice", "065-a_cups")], config, cache_root=tmp_path, on_total=totals.append
    )
    assert totals == [0, 2]
    # A Robot Pair gets more drops; within one config every pair has its own count.
    robot = PriorConfig(drops=2, robot_drops=4)
    more = physics_prior(
        PAIRS, robot, robot_pairs=PAIRS[:1], cache_root=tmp_path, on_total=totals.append
    )
    assert totals[-1] == 4 + 2 and more.counts[PAIRS[0]][2] == 4 and more.counts[PAIRS[1]][2] == 2
    document = json.loads(prior_path(robot, tmp_path).read_text())
    assert document["config"]["robot_drops"] == 4 and len(document["pairs"]) == 2
    # ... cached apart: the 2-drop config's file still holds 2 drops of the marble pair.
    again = physics_prior(PAIRS, config, cache_root=tmp_path, on_total=totals.append)
    assert totals[-1] == 0 and again.counts[PAIRS[0]][2] == 2
    with pytest.raises(SimError, match="no physics prior"):
        prior.shares("062_dice", "065-b_cups")


def test_settings_change_the_cache_key_and_bad_files_are_named(tmp_path: Path) -> None:
    assert PriorConfig().key() != with_settings(PriorConfig(), lateral_sigma_m=0.01).key()
    # The drops per pair are keyed: `--prior-drops 3` never fills the default run's cache.
    assert PriorConfig(drops=3).key() != PriorConfig().key()
    assert PriorConfig(robot_drops=5).key() != PriorConfig().key()
    assert PriorConfig(drops=3).key() == PriorConfig(drops=3).key()
    config = PriorConfig(drops=1)
    path = prior_path(config, tmp_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("{not json")
    with pytest.raises(SimError, match="delete it to recompute"):
        physics_prior(PAIRS[:1], config, cache_root=tmp_path)
    with pytest.raises(SimError, match="at least 1 drop"):
        PriorConfig(drops=0)


def test_the_cache_records_every_drop_setting_and_refuses_a_mixed_file(tmp_path: Path) -> None:
    config = with_settings(PriorConfig(), container_mass_scale=2.0, drop_gap_m=0.01)
    physics_prior(PAIRS[:1], config, cache_root=tmp_path)
    path = prior_path(config, tmp_path)
    document = json.loads(path.read_text())
    recorded = document["config"]["drop_settings"]
    assert recorded["container_mass_scale"] == 2.0 and recorded["drop_gap_m"] == 0.01
    assert recorded["friction_scale"] == config.settings.friction_scale
    # A file whose recorded settings are not its key's (edited, or copied over) is refused.
    recorded["drop_gap_m"] = 0.03
    path.write_text(json.dumps(document))
    with pytest.raises(SimError, match=r"other drop settings \(drop_gap_m\)"):
        physics_prior(PAIRS[:1], config, cache_root=tmp_path)
