"""The two readings of the robot's ON labels, on the real label files."""

from __future__ import annotations

from pathlib import Path

import pytest

from inon.data import DataError, RobotPair, load_robot_pairs
from inon.data.readings import ON_READINGS, changed_pairs, read_on, read_pair
from inon.objects import ObjectTable


def test_paper_reading_makes_in_pairs_on_and_changes_train_only(
    ycb_root: Path, objects: ObjectTable
) -> None:
    labelled = load_robot_pairs(ycb_root, objects=objects)
    assert labelled.on_reading == "labelled"
    paper = read_on(labelled, "paper")
    assert paper.on_reading == "paper" and labelled.on_reading == "labelled"
    # The data fact the reading is for: in train, IN pairs are mostly ON = no; not in dev/test.
    assert changed_pairs(labelled, "paper") == {"train": 91, "dev": 0, "test": 0}
    for before, after in zip(labelled.pairs, paper.pairs, strict=True):
        assert after.label_in == before.label_in and after.raw_on == before.raw_on
        expected = before.label_on or (before.label_in or 0)
        assert after.label_on == expected
    assert sum(p.label_on for p in paper.get("train", "on")) == 161
    assert sum(p.label_on for p in labelled.get("train", "on")) == 70
    assert read_on(labelled, "labelled").pairs == labelled.pairs


def test_three_class_labels_take_the_larger() -> None:
    maybe_in = RobotPair("a", "cup", "train", 1, 0, "m", "n")
    assert read_pair(maybe_in, "paper").label_on == 1
    not_container = RobotPair("a", "box", "train", None, 0, "", "n")
    assert read_pair(not_container, "paper").label_on == 0


def test_unknown_reading_is_a_clear_error(ycb_root: Path, objects: ObjectTable) -> None:
    labelled = load_robot_pairs(ycb_root, objects=objects)
    with pytest.raises(DataError, match="labelled, paper"):
        read_on(labelled, "on_top")
    assert ON_READINGS == ("labelled", "paper")
