"""Physical sanity of the drop: outcomes must come from the geometry, not from labels."""

from __future__ import annotations

import pytest

from inon.sim.runner import TrialSimulator


def _outcomes(physics: TrialSimulator, grasped: str, target: str, trials: int = 3) -> list:
    return [physics.outcome(grasped, target, trial) for trial in range(trials)]


def test_a_marble_dropped_over_a_big_cup_ends_inside(physics: TrialSimulator) -> None:
    for outcome in _outcomes(physics, "063-b_marbles", "065-j_cups"):
        assert outcome.label_in == 1
        assert outcome.rests_on_floor and not outcome.touches_table
        assert outcome.settled


def test_a_cracker_box_lands_on_a_small_cup_not_in_it(physics: TrialSimulator) -> None:
    outcomes = _outcomes(physics, "003_cracker_box", "065-a_cups", trials=5)
    assert all(o.label_in == 0 for o in outcomes)
    # Balanced on a 55 mm cup it stays on in most trials; when it slides off it is on the
    # table, never inside.
    assert sum(o.label_on for o in outcomes) >= 3
    assert all(o.depth_below_rim_m < 0.01 for o in outcomes)


@pytest.mark.parametrize(
    "grasped, target",
    [
        ("054_softball", "065-a_cups"),  # 96 mm ball, 55 mm cup
        ("053_mini_soccer_ball", "065-j_cups"),  # 140 mm ball, 100 mm cup
        ("002_master_chef_can", "065-e_cups"),  # 102 mm can, 75 mm cup
        ("003_cracker_box", "024_bowl"),  # no face of 60 x 158 x 210 mm fits 151 mm
    ],
)
def test_wider_than_the_opening_is_never_in(
    physics: TrialSimulator, grasped: str, target: str
) -> None:
    for outcome in _outcomes(physics, grasped, target):
        assert outcome.label_in == 0


def test_nothing_is_in_a_target_without_an_opening(physics: TrialSimulator) -> None:
    for outcome in _outcomes(physics, "062_dice", "002_master_chef_can", trials=2):
        assert outcome.label_in == 0


def test_a_ball_dropped_onto_a_can_stays_on_it(physics: TrialSimulator) -> None:
    outcomes = _outcomes(physics, "056_tennis_ball", "002_master_chef_can")
    assert sum(o.label_on for o in outcomes) >= 2


def test_outcomes_are_deterministic_per_trial(physics: TrialSimulator) -> None:
    first = physics.outcome("073-d_lego_duplo", "065-h_cups", 3)
    physics.outcome("055_baseball", "065-b_cups", 0)  # whatever ran before does not matter
    again = physics.outcome("073-d_lego_duplo", "065-h_cups", 3)
    assert first == again


def test_the_mustard_bottle_fits_the_largest_cup_but_not_a_small_one(
    physics: TrialSimulator,
) -> None:
    """Its 50 x 85 mm body has round ends (no corners to catch the rim): it goes into the
    100 mm cup, as the robot's did ("in/on"), and rests on the 60 mm cup's rim."""
    assert all(o.label_in == 1 for o in _outcomes(physics, "006_mustard_bottle", "065-j_cups"))
    small = _outcomes(physics, "006_mustard_bottle", "065-b_cups")
    assert all(o.label_in == 0 for o in small)
    assert all(o.label_on == 1 for o in small)
