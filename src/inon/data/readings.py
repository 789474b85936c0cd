"""Two readings of the robot's ON labels, chosen explicitly, never applied silently.

The robot's ON labels do not mean the same thing in every fold: in train an object that landed
IN a cup is mostly labelled ON = no (94 of 105 pairs), in dev and test always ON = yes. The
paper's analysis names two modalities of ON (resting on top, nested inside). So:

- `labelled`: the label files as they are (the paper's tables);
- `paper`: ON as the paper defines it, ON := ON or IN, in every fold (it changes train only).

IN labels are the same under both readings.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Literal, get_args

from inon.choices import one_of
from inon.data.errors import DataError
from inon.data.pairs import RobotPair, RobotPairs

OnReading = Literal["labelled", "paper"]
ON_READINGS: tuple[OnReading, ...] = get_args(OnReading)
DEFAULT_ON_READING: OnReading = "labelled"
READING_TITLES: dict[str, str] = {
    "labelled": "ON as labelled",
    "paper": "ON as the paper defines it (ON or IN)",
}


def check_reading(reading: str) -> OnReading:
    """`reading` as an OnReading, or a DataError naming the choices."""
    found = one_of(reading, ON_READINGS)
    if found is None:
        raise DataError(f"ON reading must be one of {', '.join(ON_READINGS)}, not {reading!r}")
    return found


def read_pair(pair: RobotPair, reading: OnReading) -> RobotPair:
    """One pair under `reading`: with `paper`, ON is yes when ON or IN is (three-class labels
    take the larger of the two, so IN yes makes ON yes and IN maybe lifts ON no to maybe)."""
    if reading == "labelled" or pair.label_in is None:
        return pair
    return replace(pair, label_on=max(pair.label_on, pair.label_in))


def read_on(robot_pairs: RobotPairs, reading: str) -> RobotPairs:
    """The Robot Pairs with their ON labels under `reading` (a new object; the raw file
    values stay in `raw_on`)."""
    checked = check_reading(reading)
    if robot_pairs.on_reading != "labelled" and checked != robot_pairs.on_reading:
        raise DataError(
            f"these Robot Pairs are already read as {robot_pairs.on_reading!r}; "
            "start from the labels as loaded"
        )
    return RobotPairs(
        [read_pair(p, checked) for p in robot_pairs.pairs],
        list(robot_pairs.skipped),
        robot_pairs.keep_maybe,
        checked,
    )


def changed_pairs(robot_pairs: RobotPairs, reading: str) -> dict[str, int]:
    """Per fold, how many pairs' ON label `reading` changes (what the reading does)."""
    checked = check_reading(reading)
    counts: dict[str, int] = {}
    for pair in robot_pairs.pairs:
        counts.setdefault(pair.fold, 0)
        if read_pair(pair, checked).label_on != pair.label_on:
            counts[pair.fold] += 1
    return counts
