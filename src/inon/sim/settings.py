"""How the robot performs a drop and when the physics counts as settled."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from inon.objects.shapes import ObjectModel
from inon.sim.errors import SimError
from inon.sim.keys import check_key_fields, key_text, later_field

FIXED_TARGETS = ("none", "containers", "all")


@dataclass(frozen=True)
class DropSettings:
    """How the robot performs the drop and when the physics counts as settled."""

    # The paper: held within 3 cm of the target's top. 1 cm (with leaning_counts_in and
    # heavy_end_first) was chosen by `inon sim tune` on the train and dev Robot Pairs only
    # (see leaning_counts_in), against 3 cm.
    drop_gap_m: float = 0.01
    lateral_sigma_m: float = 0.004  # placement error of the arm, per axis
    lateral_max_m: float = 0.015
    target_jitter_m: float = 0.004  # the operator sets the target roughly at the origin
    target_yaw_jitter_deg: float = 10.0
    hold_tilt_sigma_deg: float = 2.0  # the grasp is never perfectly level
    hold_yaw_range_deg: float = 30.0
    time_step_s: float = 1 / 960  # small: a 2 mm key must not tunnel through a 3 mm cup floor
    max_time_s: float = 4.0
    rest_linear_mps: float = 0.008
    rest_angular_rps: float = 0.08
    rest_time_s: float = 0.15
    contact_tolerance_m: float = 0.002
    # Opening the gripper never lets go perfectly: a small push and spin at release.
    release_speed_sigma_mps: float = 0.015
    release_spin_sigma_rps: float = 0.3
    # The operator turns O_G to fit a container's mouth when some orientation does: the
    # footprint must fit within this fraction of the opening's radius.
    fit_margin: float = 0.92
    # A body this tilted no longer holds anything: its opening is no longer up.
    max_container_tilt_deg: float = 35.0
    # Scales every object's catalog friction. 0.6 was chosen by `inon sim tune` on the train
    # and dev Robot Pairs' agreement with the robot only (results/sim_tuning.json; the
    # catalog's values, 1.0, came second): objects slide off small targets a little more.
    friction_scale: float = 0.6
    # The operator puts O_G in the gripper by eye, so the arm misses the target's middle by
    # more for a larger object: extra placement error (per axis, sigma) per metre of O_G's
    # longest horizontal extent as held; the cap grows in proportion (0: as built).
    # The fields from here on joined the settings after their first key layout: each keys
    # only when not at its no-op value (`later_field`, `LATER_KEYS`).
    placement_error_per_m: float = later_field(0.0)
    # Scales the mass of a target with an opening (the catalog estimates a stacking cup's
    # mass from its wall area; a light cup tips when a long object leans in it). 1: as built.
    container_mass_scale: float = later_field(1.0)
    # A long object the robot left leaning in a container, its lower end inside the mouth
    # and its upper end on the table, counts as IN when this is on: its deepest point inside
    # the mouth is at least 40% of the container's depth below the rim (the paper's robot
    # labels a spoon or a hammer leaning in a cup IN). Off: IN needs O_G clear of the table.
    # On (with the 1 cm release and heavy_end_first) by `inon sim tune`, train+dev Robot
    # Pairs only, 3 drops a pair: .918 against .888 with it off and a 3 cm release (IN
    # 220/243, ON 221/254); leaning alone .900 (224, 223), with the 1 cm release .906 (225,
    # 225). Keys when on.
    leaning_counts_in: bool = later_field(True, no_op=False)
    # The operator turning O_G end-on to fit a mouth puts its heavy end first (a spoon
    # bowl-down, the way its centre of mass is lower); off: the one turn of the catalog's
    # axes, whichever end that puts down. On by `inon sim tune` (train+dev Robot Pairs only):
    # with leaning_counts_in and the 1 cm release, score .918 (IN 228/243, ON
    # paper's reading 228/254) against .906 without it. Keys when on.
    heavy_end_first: bool = later_field(True, no_op=False)
    # Which targets are fixed to the table (static, as the robot's cups were: "puts some
    # strain on the cup fixed to table", the robot's notes on 048_hammer + 065-h_cups):
    # "none" (every target free, as built), "containers" (targets with an opening) or "all".
    fixed_targets: str = later_field("none")
    # Scales every object's catalog restitution (how much a drop bounces). 1: as built.
    restitution_scale: float = later_field(1.0)
    # When no turn of O_G fits a container's mouth whole, the operator puts in the end that
    # fits (a hammer handle-down, its head left out): an end-on turn whose lowest part, as
    # deep as the container, fits the mouth. Off: the catalog's hold then.
    end_first: bool = later_field(False)
    # How far O_G must have sunk below the rim to be inside: this fraction of the smaller of
    # its own height and the container's depth (a cube wedged in a cup's mouth counts; a can
    # perched on the rim does not).
    in_depth_fraction: float = later_field(0.4)

    # The settings added since the first key layout, in the order they joined the key: each
    # is in a key only when set (`inon.sim.keys`), so the keys written before it stay valid.
    LATER_KEYS: ClassVar[tuple[str, ...]] = (
        "placement_error_per_m",
        "container_mass_scale",
        "leaning_counts_in",
        "heavy_end_first",
        "end_first",
        "in_depth_fraction",
        "restitution_scale",
        "fixed_targets",
    )

    def __post_init__(self) -> None:
        if self.fixed_targets not in FIXED_TARGETS:
            raise SimError(
                f"fixed_targets must be one of {', '.join(FIXED_TARGETS)}, "
                f"got {self.fixed_targets!r}"
            )

    def key_text(self) -> str:
        """What names a cache after these settings (`inon.sim.keys.key_text`)."""
        return key_text(self)

    def target_is_fixed(self, model: ObjectModel) -> bool:
        """Whether this target is fixed to the table (a static body)."""
        if self.fixed_targets == "all":
            return True
        return self.fixed_targets == "containers" and model.opening is not None


# Physics-only drops at half the simulated set's time step: about half the cost per drop; the
# outcome agreed with the 1/960 s step on 59 of 60 sampled Robot Pair drops.
PRIOR_TIME_STEP_S = 1 / 480


check_key_fields(DropSettings)


def prior_settings(**changes: object) -> DropSettings:
    """The drop settings of physics-only runs (the physics prior, `inon sim tune`): the
    simulator's at the prior's time step (and any `changes`)."""
    return DropSettings(**{"time_step_s": PRIOR_TIME_STEP_S, **changes})  # type: ignore[arg-type]
