"""The outcome domain: where and how high the arm lets go, so that the hard answers are common.

At level 1 each trial draws one of four releases: over the middle (as today), over the rim or
edge (O_G's centre near O_T's outline: perched on the rim, or tipped off), beside O_T (on the
table), or from higher up (a bounce off O_T). The weights differ for a target with an opening
(which must keep enough IN answers) and one without, and were set on the train-fold Robot
Pairs alone (`benchmarks/bench_hard_balance.py --fold train`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from inon.objects.catalog import Catalog
from inon.objects.shapes import ObjectModel
from inon.sim.holds import choose_hold, footprint_radius
from inon.sim.world import Release

Pair = tuple[str, str]


@dataclass(frozen=True)
class ReleaseKind:
    name: str
    target_fraction: tuple[float, float]  # of O_T's half size out from the aim point
    grasped_fraction: tuple[float, float]  # plus this much of O_G's
    extra_height_m: tuple[float, float]


KINDS = (
    ReleaseKind("middle", (0.0, 0.0), (0.0, 0.0), (0.0, 0.02)),
    ReleaseKind("rim", (0.7, 1.05), (0.0, 0.3), (0.0, 0.02)),
    ReleaseKind("beside", (1.0, 1.0), (1.05, 1.6), (0.0, 0.02)),
    ReleaseKind("high", (0.0, 0.4), (0.0, 0.0), (0.08, 0.2)),
)
# The chance of each kind (in KINDS' order) for a target with an opening, and one without.
# First set on the train-fold Robot Pairs alone (every 2nd pair, hard domains, two trials of a
# pair whose O_T has an opening: `bench_hard_balance.py --fold train --every 2`): containers
# (.85, .05, .1, 0) gave IN yes .591, ON yes .780 (132 trials), flat targets ON yes .156 (32).
# Only a container holds anything, and many of a fold's container pairs cannot hold their O_G
# (a cup in a smaller cup, a hammer), so a hard set adds the fold's pairs whose O_G fits
# (`fitting_pairs`); on the dev fold so (`--fold dev --with-fitting`) containers at .85 gave
# IN .541, ON .729 (133 trials), and at (.7, .05, .25, 0) IN .459, ON .602: chosen on dev.
CONTAINER_WEIGHTS: tuple[float, ...] = (0.7, 0.05, 0.25, 0.0)
FLAT_WEIGHTS: tuple[float, ...] = (0.05, 0.25, 0.5, 0.2)


def draw_release(rng: np.random.Generator, level: int, target: ObjectModel) -> Release | None:
    """The trial's release at `level` (None at 0: today's). Every draw is made at any level."""
    unit = rng.random(5)
    if level == 0:
        return None
    weights = CONTAINER_WEIGHTS if target.opening is not None else FLAT_WEIGHTS
    kind = KINDS[min(int(np.searchsorted(np.cumsum(weights), unit[0] * sum(weights))), 3)]

    def pick(span: tuple[float, float], u: float) -> float:
        return span[0] + (span[1] - span[0]) * float(u)

    return Release(
        target_fraction=pick(kind.target_fraction, unit[1]),
        grasped_fraction=pick(kind.grasped_fraction, unit[2]),
        angle_rad=2 * math.pi * float(unit[3]),
        extra_height_m=pick(kind.extra_height_m, unit[4]),
    )


def fitting_pairs(names: Sequence[str], catalog: Catalog, fit_margin: float = 0.92) -> list[Pair]:
    """Every ordered pair of `names` whose O_T has an opening that O_G fits through as the
    operator holds it (`choose_hold`: its footprint within `fit_margin` of the mouth's radius);
    from the catalog's geometry alone. A hard set adds them to a fold's Robot Pairs, whose
    containers mostly cannot hold their O_G."""
    pairs: list[Pair] = []
    for target in names:
        model = catalog.resolve(target)
        if model.opening is None:
            continue
        room = model.opening.inner_radius * fit_margin
        for grasped in names:
            if grasped == target:
                continue
            held = catalog.resolve(grasped)
            hold = choose_hold(held, model, fit_margin, heavy_end_first=True)
            if footprint_radius(held, hold) <= room:
                pairs.append((grasped, target))
    return pairs
