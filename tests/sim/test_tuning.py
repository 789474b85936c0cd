"""Choosing drop settings on train and dev only; the test fold scored for the chosen one."""

from __future__ import annotations

from pathlib import Path

from inon.data import ObjectTable, load_robot_pairs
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
    best = max(result["candidates"], key=lambda c: c["score"])
    assert result["chosen"] == best["name"]
    assert result["test_of_chosen"]["in"]["pairs"] == 2
