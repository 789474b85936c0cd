"""How a row's settings are chosen without the test fold: on dev, or by cross-validation over
train+dev grouped by object.

`--select dev` (the honest protocol): fit on train, choose on dev. Dev holds few Robot Pairs
(47 IN, 58 ON) of 18 objects, so a choice made there is noisy.

`--select cv`: k-fold cross-validation over the train and dev pairs together, grouped by
object as the paper's folds are: each repeat deals the objects at random into k groups; for
group j the held-out part is every pair whose two objects are both in j, the fitting part every
pair with neither object in j (pairs with one object in j are left out of that fold), so no
object is shared between a fold's fitting and held-out parts. The score of a setting is its
accuracy pooled over every held-out pair of every fold and repeat. The chosen setting is then
fitted on train+dev and read on test. Test is never read to choose.

The folds are dealt from the objects' names and a seed only: they never look at labels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from inon.choices import one_of
from inon.experiments.engine.errors import ExperimentError

Selection = Literal["dev", "cv"]
SELECTIONS: tuple[Selection, ...] = get_args(Selection)


def check_selection(value: str) -> Selection:
    selection = one_of(value, SELECTIONS)
    if selection is None:
        raise ExperimentError(f"selection must be one of {', '.join(SELECTIONS)}, not {value!r}")
    return selection


@dataclass(frozen=True)
class CVConfig:
    """k groups of objects, dealt `repeats` times from `seed`."""

    k: int = 5
    repeats: int = 10
    seed: int = 0

    def __post_init__(self) -> None:
        if self.k < 2:
            raise ExperimentError(f"cross-validation needs k >= 2 groups, got {self.k}")
        if self.repeats < 1:
            raise ExperimentError(f"cross-validation needs repeats >= 1, got {self.repeats}")

    def as_dict(self) -> dict[str, object]:
        return {"k": self.k, "repeats": self.repeats, "seed": self.seed, "grouped_by": "object"}


@dataclass(frozen=True)
class Split:
    """One fold of one repeat: indices into the pairs (fitting part, held-out part)."""

    repeat: int
    group: int
    fit: np.ndarray
    held_out: np.ndarray


def object_splits(pairs: Sequence[tuple[str, str]], config: CVConfig = CVConfig()) -> list[Split]:
    """The folds of grouped cross-validation over `pairs` ((grasped, target) each): for every
    repeat and group, the pairs with neither object in the group (fit) and those with both in
    it (held out). Folds with an empty part are left out; no fold shares an object between its
    two parts."""
    objects = sorted({name for pair in pairs for name in pair})
    if len(objects) < config.k:
        raise ExperimentError(f"{len(objects)} objects cannot make {config.k} object groups")
    rng = np.random.default_rng(config.seed)
    grasped = np.array([o for o, _ in pairs])
    target = np.array([o for _, o in pairs])
    splits = []
    for repeat in range(config.repeats):
        group_of = dict(zip(objects, rng.permutation(len(objects)) % config.k, strict=True))
        g = np.array([group_of[o] for o in grasped], dtype=np.int64)
        t = np.array([group_of[o] for o in target], dtype=np.int64)
        for group in range(config.k):
            held = np.flatnonzero((g == group) & (t == group))
            fit = np.flatnonzero((g != group) & (t != group))
            if len(held) and len(fit):
                splits.append(Split(repeat, group, fit, held))
    if not splits:
        raise ExperimentError("no cross-validation fold has pairs in both parts")
    return splits


def held_out_coverage(splits: Sequence[Split], n_pairs: int) -> dict[str, object]:
    """How many held-out evaluations the folds make, and how many pairs are never held out."""
    counts = np.zeros(n_pairs, dtype=np.int64)
    for split in splits:
        counts[split.held_out] += 1
    return {
        "folds": len(splits),
        "held_out_evaluations": int(counts.sum()),
        "pairs_never_held_out": int((counts == 0).sum()),
        "mean_fit_pairs": float(np.mean([len(s.fit) for s in splits])),
    }
