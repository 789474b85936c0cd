"""Choosing drop settings on train and dev only; the test fold scored for the chosen one."""

from __future__ import annotations

from pathlib import Path

from inon.data import load_robot_pairs
from inon.objects import ObjectTable
from inon.objects.catalog import Catalog
from inon.sim.tuning import Candidate, tune


def test_the_choice_reads_train_and_dev_only(ycb_root: Path, objects: ObjectTable) -> None:
    robot = load_robot_pairs(ycb_root, objects=objects)
    pairs = []
    for fold in ("train", "dev", "test"):
        pairs += [p for p in robot.pairs if p.fold == fold and p.label_in is not None][:2]
    candidates = (Candidate("as built", {}), Candidate("slippery", {"friction_scale": 0.5}))
    result = tune(pairs, candidates, trials=1)
    assert result["chosen_on"] == ["train", "dev"]
    assert [c["name"] for c in result["candidates"]] == ["as built", "slippery"]
    for candidate in result["candidates"]:
        assert candidate["train_dev"]["in"]["pairs"] == 4  # two train and two dev pairs
    first, other = result["candidates"]
    agree = [
        c["train_dev"]["in"]["agree"] + c["train_dev"]["on:paper"]["agree"] for c in (first, other)
    ]
    # The incumbent (the first) stays unless the other agrees on 2 more pair-relations.
    assert result["chosen"] == (other["name"] if agree[1] - agree[0] >= 2 else "as built")
    again = tune(pairs, candidates, trials=1, test=False, min_gain=0)
    assert again["chosen"] == max(again["candidates"], key=lambda c: c["score"])["name"]
    found_test = result["test_of_chosen"]
    assert found_test is not None and found_test["in"]["pairs"] == 2


def test_candidates_are_chosen_by_name_and_unknown_names_refused() -> None:
    import pytest

    from inon.sim.errors import SimError
    from inon.sim.tuning import CANDIDATES, candidates_named

    assert candidates_named([]) == CANDIDATES
    picked = candidates_named(["friction x0.6 + placement 5% of size", "friction x0.6"])
    assert [c.name for c in picked] == ["friction x0.6", "friction x0.6 + placement 5% of size"]
    with pytest.raises(SimError, match="unknown candidate"):
        candidates_named(["no such setting"])


def test_size_proportional_placement_error_moves_a_large_object_off_centre(
    catalog: Catalog,
) -> None:
    """0 (as built) keeps the prior's cache key and the outcomes; a large error puts a long
    screwdriver further off a tuna can's middle than the arm's own error does."""
    from dataclasses import replace

    from inon.experiments.engine.physics_prior import PriorConfig
    from inon.sim.runner import SimConfig, TrialSimulator
    from inon.sim.settings import prior_settings

    base = prior_settings()
    assert replace(base, placement_error_per_m=0.0).key_text() == base.key_text()
    assert PriorConfig(settings=replace(base, placement_error_per_m=0.1)).key() != (
        PriorConfig(settings=base).key()
    )
    offsets = {}
    for scale in (0.0, 0.3):
        settings = replace(base, placement_error_per_m=scale)
        with TrialSimulator(SimConfig(render=False, settings=settings), catalog) as sim:
            found = [
                sim.outcome("043_phillips_screwdriver", "007_tuna_fish_can", t) for t in range(4)
            ]
        offsets[scale] = sum(o.lateral_offset_m for o in found) / len(found)
        if scale == 0.0:
            with TrialSimulator(SimConfig(render=False, settings=base), catalog) as sim:
                same = [
                    sim.outcome("043_phillips_screwdriver", "007_tuna_fish_can", t)
                    for t in range(4)
                ]
            assert found == same
    assert offsets[0.3] > offsets[0.0]


def test_container_mass_scale_makes_a_cup_heavier_and_leaves_other_targets(
    catalog: Catalog,
) -> None:
    from dataclasses import replace

    import numpy as np
    import pybullet

    from inon.sim.scene import DropScene
    from inon.sim.settings import prior_settings

    base = prior_settings()
    assert replace(base, container_mass_scale=1.0).key_text() == base.key_text()
    assert "container_mass_scale=2.0" in replace(base, container_mass_scale=2.0).key_text()
    for target in ("065-h_cups", "007_tuna_fish_can"):
        model = catalog.resolve(target)
        masses = []
        for scale in (1.0, 2.0):
            settings = replace(base, container_mass_scale=scale)
            with DropScene(settings, render=False) as scene:
                scene.run(catalog.resolve("062_dice"), model, np.random.default_rng(0))
                body = scene.bodies["target"].body_id
                masses.append(pybullet.getDynamicsInfo(body, -1, physicsClientId=scene.client)[0])
        expected = 2.0 if model.opening is not None else 1.0
        assert abs(masses[1] - expected * masses[0]) < 1e-9 and abs(masses[0] - model.mass) < 1e-9


def test_leaning_in_counts_a_hammer_left_leaning_in_a_skillet_in(catalog: Catalog) -> None:
    """On (the default), a hammer whose handle end rests in the pan and whose head is on the
    table counts IN (touching the table, so not ON), as the robot labels it; off, it is not;
    the physics is the same either way, and the cache keys differ."""
    from dataclasses import replace

    from inon.experiments.engine.physics_prior import PriorConfig
    from inon.sim.runner import SimConfig, TrialSimulator
    from inon.sim.settings import prior_settings

    assert prior_settings().leaning_counts_in  # the default `inon sim tune` chose
    # The hammer as the catalog's turn holds it (heavy end first would put its head down).
    leaning = replace(prior_settings(), heavy_end_first=False)
    base = replace(leaning, leaning_counts_in=False)
    assert base.key_text() == repr(base)
    assert PriorConfig(settings=leaning).key() != PriorConfig(settings=base).key()
    found = {}
    for settings in (base, leaning):
        with TrialSimulator(SimConfig(render=False, settings=settings), catalog) as sim:
            found[settings.leaning_counts_in] = [
                sim.outcome("048_hammer", "027-skillet", t) for t in range(2)
            ]
    assert all(o.label_in == 0 for o in found[False])
    assert any(o.label_in == 1 and o.touches_table for o in found[True])
    for off, on in zip(found[False], found[True], strict=True):
        assert (off.lateral_offset_m, off.label_on) == (on.lateral_offset_m, on.label_on)


def test_heavy_end_first_turns_a_spoon_bowl_down_and_it_stays_in_the_cup(
    catalog: Catalog,
) -> None:
    """Turned end-on to fit a cup's mouth, the spoon goes bowl-down with heavy_end_first (its
    centre of mass lower), where the other way round it leans out and tips the light cup."""
    from dataclasses import replace

    from inon.experiments.engine.physics_prior import PriorConfig
    from inon.sim.runner import SimConfig, TrialSimulator
    from inon.sim.scene import _com_height, choose_hold
    from inon.sim.settings import prior_settings

    spoon, cup = catalog.resolve("031_spoon"), catalog.resolve("065-h_cups")
    plain = choose_hold(spoon, cup, 0.92)  # heavy_end_first is off unless asked
    heavy = choose_hold(spoon, cup, 0.92, heavy_end_first=True)
    assert _com_height(spoon, heavy) < _com_height(spoon, plain)
    box = catalog.resolve("003_cracker_box")  # nothing fits a small cup: the catalog's hold
    assert choose_hold(box, cup, 0.92, True) == choose_hold(box, cup, 0.92)
    base = replace(prior_settings(), heavy_end_first=False)
    first = replace(base, heavy_end_first=True)
    assert PriorConfig(settings=first).key() != PriorConfig(settings=base).key()
    found = {}
    for settings in (base, first):
        with TrialSimulator(SimConfig(render=False, settings=settings), catalog) as sim:
            found[settings.heavy_end_first] = [
                sim.outcome("031_spoon", "065-h_cups", t).label_in for t in range(2)
            ]
    assert found == {False: [0, 0], True: [1, 1]}


def test_fixed_targets_are_static_bodies_and_keyed(catalog: Catalog) -> None:
    """ "containers": a cup is fixed to the table (a static body: it holds still when a heavy
    hammer hits it), a can is not; "all": both; "none" (as built) keeps the cache key; a
    misspelt choice is refused."""
    from dataclasses import replace

    import numpy as np
    import pybullet
    import pytest

    from inon.experiments.engine.physics_prior import PriorConfig
    from inon.sim.errors import SimError
    from inon.sim.scene import DropScene
    from inon.sim.settings import prior_settings

    base = prior_settings()
    assert replace(base, fixed_targets="none").key_text() == base.key_text()
    keys = {PriorConfig(settings=replace(base, fixed_targets=f)).key() for f in FIXED}
    assert len(keys) == 3
    with pytest.raises(SimError, match="fixed_targets"):
        replace(base, fixed_targets="cups")
    for fixed, expected in (
        ("none", (False, False)),
        ("containers", (True, False)),
        ("all", (True, True)),
    ):
        settings = replace(base, fixed_targets=fixed)
        static = []
        for target in ("065-h_cups", "002_master_chef_can"):
            with DropScene(settings, render=False) as scene:
                scene.run(
                    catalog.resolve("048_hammer"), catalog.resolve(target), np.random.default_rng(1)
                )
                body = scene.bodies["target"].body_id
                mass = pybullet.getDynamicsInfo(body, -1, physicsClientId=scene.client)[0]
                position, _ = scene.object_pose("target")
            static.append(mass == 0.0)
            if mass == 0.0:  # it has not moved from where it was set
                assert (
                    np.hypot(position[0], position[1]) < 0.02 and abs(position[2] - 0.0005) < 1e-6
                )
        assert tuple(static) == expected


FIXED = ("none", "containers", "all")


def test_new_settings_key_only_when_set_and_scale_bounce(catalog: Catalog) -> None:
    """end_first, in_depth_fraction and restitution_scale at their as-built values keep the
    cache key; set, each changes it; the bounce scale reaches the bodies (capped at 1)."""
    from dataclasses import replace

    import numpy as np
    import pybullet

    from inon.experiments.engine.physics_prior import PriorConfig
    from inon.sim.scene import DropScene
    from inon.sim.settings import prior_settings

    base = prior_settings()
    same = replace(base, end_first=False, in_depth_fraction=0.4, restitution_scale=1.0)
    assert same.key_text() == base.key_text()
    changed = [
        replace(base, end_first=True),
        replace(base, in_depth_fraction=0.5),
        replace(base, restitution_scale=1.5),
    ]
    keys = {PriorConfig(settings=s).key() for s in [base, *changed]}
    assert len(keys) == 4
    ball = catalog.resolve("054_softball")  # restitution 0.3 in the catalog
    for scale, expected in ((1.0, 0.3), (0.5, 0.15), (5.0, 1.0)):
        with DropScene(replace(base, restitution_scale=scale), render=False) as scene:
            scene.run(ball, catalog.resolve("002_master_chef_can"), np.random.default_rng(0))
            body = scene.bodies["grasped"].body_id
            found = pybullet.getDynamicsInfo(body, -1, physicsClientId=scene.client)[5]
        assert abs(found - expected) < 1e-9


def test_end_first_puts_a_hammer_handle_down_into_a_cup(catalog: Catalog) -> None:
    """No turn of the hammer fits a 90 mm cup whole; with end_first the operator's hold puts
    the handle (which fits) down, the head up; without, the catalog's hold (lying flat)."""
    import numpy as np

    from inon.objects.shapes import quat_matrix
    from inon.sim.scene import choose_hold

    hammer, cup = catalog.resolve("048_hammer"), catalog.resolve("065-h_cups")
    flat = choose_hold(hammer, cup, 0.92, True)
    assert flat == choose_hold(hammer, cup, 0.92)  # as the catalog holds it
    upright = choose_hold(hammer, cup, 0.92, True, end_first=True)
    points = hammer.surface_points() @ np.array(quat_matrix(upright)).T
    head = hammer.parts[2].position  # the head's crosspiece, 100 mm along the handle
    head_z = (np.array(quat_matrix(upright)) @ np.array(head))[2]
    assert np.ptp(points[:, 2]) > 0.2 and head_z > points[:, 2].min() + 0.15


def test_no_test_scores_train_and_dev_only(ycb_root: Path, objects: ObjectTable) -> None:
    robot = load_robot_pairs(ycb_root, objects=objects)
    pairs = [p for p in robot.pairs if p.fold != "test"][:2] + [
        p for p in robot.pairs if p.fold == "test"
    ][:1]
    result = tune(pairs, (Candidate("as built", {}),), trials=1, test=False)
    assert result["test_of_chosen"] is None and result["chosen"] == "as built"
