"""The physics prior P of pairs naming registered objects: dropped (real simulator, physics
only) as their catalog entries with the paper's pairs' settings, cached apart under a key that
holds the entries they use, the paper's pairs under the paper's own key."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from inon.data.pairs import AllPairs, RobotPair, RobotPairs
from inon.experiments.engine.context import ensure_prior, prepare
from inon.experiments.engine.physics_prior import (
    PhysicsPrior,
    PriorConfig,
    physics_prior,
    prior_path,
)
from inon.objects import Geometry, ObjectRegistry, ObjectTable
from inon.sim.errors import SimError
from inon.sim.runner import SimConfig, TrialSimulator
from registrycases import simulable_registry

MINE = ("widget", "lab_bin")  # both registered
MIXED = ("061_foam_brick", "lab_bin")  # a paper object into a registered one
PAPER = ("063-b_marbles", "065-j_cups")
CONFIG = PriorConfig(drops=1, robot_drops=2)


def _entries(registry: ObjectRegistry) -> dict[str, dict[str, object]]:
    return {str(entry["name"]): entry for entry in registry.catalog_entries()}


def test_a_registered_pair_gets_a_prior_keyed_on_its_geometry(
    tmp_path: Path, objects: ObjectTable
) -> None:
    registry, photo = simulable_registry(tmp_path, objects)
    root = tmp_path / "prior"
    totals: list[int] = []

    def prior_of(entries: dict[str, dict[str, object]]) -> PhysicsPrior:
        return physics_prior(
            [PAPER, MIXED, MINE],
            CONFIG,
            robot_pairs=[MINE],
            registered=entries,
            cache_root=root,
            on_total=totals.append,
        )

    prior = prior_of(_entries(registry))
    assert totals == [1 + 1 + 2]  # MINE is a Robot Pair here: 2 drops
    mine = prior.yours
    assert mine is not None and mine.key() != CONFIG.key()
    # The paper's pair sits in the paper's own cache file, as it would with no registry.
    paper_file = json.loads(prior_path(CONFIG, root).read_text())
    assert [tuple(row[:2]) for row in paper_file["pairs"]] == [PAPER]
    mine_file = json.loads(prior_path(mine, root).read_text())
    assert {tuple(row[:2]) for row in mine_file["pairs"]} == {MINE, MIXED}
    assert mine_file["config"]["drop_settings"] == paper_file["config"]["drop_settings"]
    # Its drops are the simulator's own trials, with the registered entries as its catalog.
    sim = SimConfig(
        trials=2, render=False, settings=CONFIG.settings, catalog_files=mine.catalog_files
    )
    with TrialSimulator(sim) as simulator:
        outcomes = [simulator.outcome(*MINE, trial) for trial in range(2)]
    in_count, on_count = sum(o.label_in for o in outcomes), sum(o.label_on for o in outcomes)
    assert prior.counts[MINE] == (in_count, on_count, 2)
    assert prior.shares(*MINE)[0] == 1.0  # a small block over a wide bin lands in it
    grasped, target = [PAPER[0], MIXED[0], MINE[0]], [PAPER[1], MIXED[1], MINE[1]]
    assert prior.features(grasped, target).shape == (3, 2)

    # Cached: nothing is dropped again, and registering an object these pairs do not name
    # keeps their key.
    spare = Geometry("box", (0.05, 0.05, 0.05), 0.1)
    registry.add("spare_box", photos=[photo], descriptions=["a box"], paper=objects, geometry=spare)
    again = prior_of(_entries(registry))
    assert totals[-1] == 0 and again.yours is not None
    assert again.yours.key() == mine.key() and again.counts == prior.counts

    # A changed entry is a new key: the pairs naming the registry's objects are dropped again
    # (not the paper's pair), the stale file is left as it was.
    registry.remove("widget")
    bigger = Geometry("box", (0.3, 0.3, 0.05), 0.4, material="matte")  # wider than the bin
    registry.add("widget", photos=[photo], descriptions=["a tray"], paper=objects, geometry=bigger)
    changed = prior_of(_entries(registry))
    assert totals[-1] == 1 + 2 and changed.yours is not None
    assert changed.yours.key() != mine.key()
    assert json.loads(prior_path(mine, root).read_text()) == mine_file
    assert changed.shares(*MINE)[0] == 0.0  # a tray wider than the bin cannot go in it


def test_the_prior_of_a_run_covers_its_registered_pairs(
    tmp_path: Path, objects: ObjectTable, ycb_root: Path
) -> None:
    registry, _ = simulable_registry(tmp_path, objects)
    ctx = prepare(ycb_root, registry=registry)
    assert set(ctx.catalog_entries) == {"lab_bin", "widget"}

    def pairs(*named: tuple[str, str]) -> RobotPairs:
        return RobotPairs([RobotPair(g, t, "train", 1, 1, "y", "y") for g, t in named])

    # The pairs in use as `with_folds` leaves them: the user's, in place of the paper's.
    folds = {"path": "my_folds.json", "sha256": "0"}
    empty = AllPairs({}, False, (), {})
    mine = replace(ctx, all_pairs=empty, robot_pairs=pairs(MINE, PAPER), folds=folds)
    root = tmp_path / "prior"
    with_prior = ensure_prior(mine, CONFIG, cache_root=root)
    prior = with_prior.physical.prior
    assert prior is not None and prior.yours is not None
    assert prior.counts[MINE][2] == prior.counts[PAPER][2] == CONFIG.robot_drops
    assert with_prior.metadata()["physics_prior_yours"]["key"] == prior.yours.key()
    # Every pair of the folds is cached apart, the paper object's too: a user's run adds no
    # drops to the paper's cache (which a later run on the paper's data would read).
    assert not prior_path(CONFIG, root).exists()
    kept = json.loads(prior_path(prior.yours, root).read_text())
    assert {tuple(row[:2]) for row in kept["pairs"]} == {MINE, PAPER}
    # A registered object without geometry cannot be dropped: one line naming it.
    shapeless = replace(mine, robot_pairs=pairs(MINE, ("flat_thing", "lab_bin")))
    with pytest.raises(SimError, match="'flat_thing' is registered without geometry") as error:
        ensure_prior(shapeless, CONFIG, cache_root=root)
    assert len(str(error.value).splitlines()) == 1
