"""What a trial's domains put into the scene beyond today's drop: other objects on the table,
the table's colour and where and how high the arm lets go. Plain values, drawn beforehand from
the trial's seed (`inon.sim.domains`), so the scene itself draws nothing for them."""

from __future__ import annotations

import math
from dataclasses import dataclass

from inon.objects.shapes import ObjectModel, Rgb
from inon.sim.errors import SimError

MAX_CLUTTER = 4


@dataclass(frozen=True)
class ClutterPlacement:
    """One other object on the table: `gap_m` from O_T's outline (0: touching it), in the
    direction `angle_rad` from O_T's centre, turned `yaw_deg` about the vertical."""

    model: ObjectModel
    angle_rad: float
    gap_m: float
    yaw_deg: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gap_m) and 0 <= self.gap_m <= 0.3):
            raise SimError(f"a clutter gap must be 0 to 0.3 m, got {self.gap_m}")


@dataclass(frozen=True)
class Release:
    """Where the arm lets O_G go instead of over O_T's middle: out from the aim point by
    `target_fraction` of O_T's horizontal half size plus `grasped_fraction` of O_G's (1 and 1:
    their outlines just meet), in the direction `angle_rad`, and `extra_height_m` higher than
    the usual gap."""

    target_fraction: float
    grasped_fraction: float
    angle_rad: float
    extra_height_m: float

    def __post_init__(self) -> None:
        values = (self.target_fraction, self.grasped_fraction, self.angle_rad, self.extra_height_m)
        if not all(math.isfinite(v) for v in values):
            raise SimError(f"a release needs finite values, got {values}")
        if not (
            0 <= self.target_fraction <= 3
            and 0 <= self.grasped_fraction <= 3
            and 0 <= self.extra_height_m <= 0.5
        ):
            raise SimError(
                f"a release is 0 to 3 half sizes out and 0 to 0.5 m higher, got {values}"
            )


@dataclass(frozen=True)
class World:
    """A trial's scene beyond O_G and O_T (None fields: as today)."""

    clutter: tuple[ClutterPlacement, ...] = ()
    table_color: Rgb | None = None
    release: Release | None = None

    def __post_init__(self) -> None:
        if len(self.clutter) > MAX_CLUTTER:
            raise SimError(f"at most {MAX_CLUTTER} clutter objects, got {len(self.clutter)}")
