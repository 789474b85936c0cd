"""The drop trial in PyBullet: a table, the target at the origin, the grasped object released
1 cm above the target's top (the paper: within 3 cm), simulated until at rest; the outcome read
from the end state."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pybullet

from inon.sim.catalog import (
    ObjectModel,
    Opening,
    Primitive,
    Quat,
    Rgb,
    Vec3,
    euler_quat,
    quat_matrix,
    quat_multiply,
)
from inon.sim.errors import SimError

Role = Literal["table", "target", "grasped"]

TABLE_SIZE_M = (1.2, 1.0, 0.04)
TABLE_COLOR: Rgb = (0.62, 0.6, 0.56)
FLOOR_DROP_M = 0.75
FLOOR_COLOR: Rgb = (0.3, 0.3, 0.32)
FIXED_TARGETS = ("none", "containers", "all")


@dataclass(frozen=True)
class DropSettings:
    """How the robot performs the drop and when the physics counts as settled."""

    # The paper: held within 3 cm of the target's top. 1 cm (with leaning_counts_in and
    # heavy_end_first) was chosen by `inon sim tune` on the train and dev Robot Pairs only
    # (third session; see leaning_counts_in); 3 cm was the default before.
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
    # longest horizontal extent as held; the cap grows in proportion (0: as built). Left out
    # of the repr when 0, so the caches keyed by the repr of earlier settings stay valid.
    placement_error_per_m: float = field(default=0.0, repr=False)
    # Scales the mass of a target with an opening (the catalog estimates a stacking cup's
    # mass from its wall area; a light cup tips when a long object leans in it). 1: as built;
    # left out of the repr then.
    container_mass_scale: float = field(default=1.0, repr=False)
    # A long object the robot left leaning in a container, its lower end inside the mouth
    # and its upper end on the table, counts as IN when this is on: its deepest point inside
    # the mouth is at least 40% of the container's depth below the rim (the paper's robot
    # labels a spoon or a hammer leaning in a cup IN). Off: IN needs O_G clear of the table.
    # On (with the 1 cm release and heavy_end_first) by `inon sim tune`, train+dev Robot
    # Pairs only, 3 drops a pair: .918 against the earlier default's .888 (IN 220/243, ON
    # 221/254); leaning alone .900 (224, 223), with the 1 cm release .906 (225, 225). Left
    # out of the repr.
    leaning_counts_in: bool = field(default=True, repr=False)
    # The operator turning O_G end-on to fit a mouth puts its heavy end first (a spoon
    # bowl-down, the way its centre of mass is lower); off: the one turn of the catalog's
    # axes, whichever end that puts down. On by `inon sim tune` (train+dev Robot Pairs only,
    # third session): with leaning_counts_in and the 1 cm release, score .918 (IN 228/243, ON
    # paper's reading 228/254) against .906 without it. Left out of the repr.
    heavy_end_first: bool = field(default=True, repr=False)
    # Which targets are fixed to the table (static, as the robot's cups were: "puts some
    # strain on the cup fixed to table", the robot's notes on 048_hammer + 065-h_cups):
    # "none" (every target free, as built), "containers" (targets with an opening) or "all".
    # Left out of the repr when "none".
    fixed_targets: str = field(default="none", repr=False)
    # Scales every object's catalog restitution (how much a drop bounces). 1: as built; left
    # out of the repr then.
    restitution_scale: float = field(default=1.0, repr=False)
    # When no turn of O_G fits a container's mouth whole, the operator puts in the end that
    # fits (a hammer handle-down, its head left out): an end-on turn whose lowest part, as
    # deep as the container, fits the mouth. Off: the catalog's hold then. Left out of the
    # repr when off.
    end_first: bool = field(default=False, repr=False)
    # How far O_G must have sunk below the rim to be inside: this fraction of the smaller of
    # its own height and the container's depth (a cube wedged in a cup's mouth counts; a can
    # perched on the rim does not). Left out of the repr at 0.4, the value since the first
    # session.
    in_depth_fraction: float = field(default=0.4, repr=False)

    def __post_init__(self) -> None:
        if self.fixed_targets not in FIXED_TARGETS:
            raise SimError(
                f"fixed_targets must be one of {', '.join(FIXED_TARGETS)}, "
                f"got {self.fixed_targets!r}"
            )

    def key_text(self) -> str:
        """The repr, with the settings that are left out of it when at their no-op value."""
        text = repr(self)
        if self.placement_error_per_m:
            text += f"+placement_error_per_m={self.placement_error_per_m!r}"
        if self.container_mass_scale != 1.0:
            text += f"+container_mass_scale={self.container_mass_scale!r}"
        if self.leaning_counts_in:
            text += "+leaning_counts_in=True"
        if self.heavy_end_first:
            text += "+heavy_end_first=True"
        if self.end_first:
            text += "+end_first=True"
        if self.in_depth_fraction != 0.4:
            text += f"+in_depth_fraction={self.in_depth_fraction!r}"
        if self.restitution_scale != 1.0:
            text += f"+restitution_scale={self.restitution_scale!r}"
        if self.fixed_targets != "none":
            text += f"+fixed_targets={self.fixed_targets!r}"
        return text

    def target_is_fixed(self, model: ObjectModel) -> bool:
        """Whether this target is fixed to the table (a static body)."""
        if self.fixed_targets == "all":
            return True
        return self.fixed_targets == "containers" and model.opening is not None


# The size-proportional placement error is capped as the arm's own is (15 mm at 4 mm sigma).
_PLACEMENT_CAP_RATIO = 0.015 / 0.004


@dataclass(frozen=True)
class Outcome:
    """The physical end state of one drop."""

    label_in: int  # 1: O_G inside O_T's opening, below its rim
    label_on: int  # 1: O_G supported by O_T and not touching the table
    touches_target: bool
    touches_table: bool
    lateral_offset_m: float  # O_G's centre from O_T's axis at rest
    depth_below_rim_m: float  # how far O_G's lowest point is below the rim (neg: above)
    rests_on_floor: bool  # O_G touches the container's floor (contained, not perched)
    settle_time_s: float
    settled: bool


@dataclass(frozen=True)
class BodyHandle:
    body_id: int
    model: ObjectModel
    com_offset: Vec3  # the centre of mass in the object frame


Capture = Callable[["DropScene"], object]


def _shape_arrays(parts: tuple[Primitive, ...], offset: Vec3) -> dict[str, list]:
    types, radii, halves, lengths, positions, orientations = [], [], [], [], [], []
    for part in parts:
        types.append(
            {
                "box": pybullet.GEOM_BOX,
                "cylinder": pybullet.GEOM_CYLINDER,
                "sphere": pybullet.GEOM_SPHERE,
            }[part.kind]
        )
        radii.append(part.radius)
        halves.append(list(part.half_extents))
        lengths.append(part.length)
        positions.append([part.position[i] - offset[i] for i in range(3)])
        orientations.append(list(part.orientation))
    return {
        "shapeTypes": types,
        "radii": radii,
        "halfExtents": halves,
        "lengths": lengths,
        "frame_positions": positions,
        "frame_orientations": orientations,
    }


def _rotate(q: Quat, v: Vec3) -> Vec3:
    m = quat_matrix(q)
    return (
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    )


class DropScene:
    """One PyBullet client (DIRECT, CPU) that runs drop trials one after another.

    With `render=True` every object also gets visual-only bodies (one per colour), posed onto
    the physics body before each capture; the physics-only mode skips them entirely.
    """

    def __init__(self, settings: DropSettings | None = None, render: bool = True) -> None:
        self.settings = settings or DropSettings()
        self.render = render
        self.client = pybullet.connect(pybullet.DIRECT)
        if self.client < 0:
            raise SimError("cannot start a PyBullet DIRECT client")
        self.bodies: dict[str, BodyHandle] = {}
        self.segment_roles: dict[int, Role] = {}
        self._visuals: list[tuple[int, BodyHandle, int]] = []  # (visual body, owner, colour)
        self.table_id = -1

    def close(self) -> None:
        if self.client >= 0:
            pybullet.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> DropScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- building
    def _reset(self) -> None:
        c = self.client
        pybullet.resetSimulation(physicsClientId=c)
        pybullet.setGravity(0, 0, -9.81, physicsClientId=c)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=self.settings.time_step_s,
            numSolverIterations=60,
            deterministicOverlappingPairs=1,
            physicsClientId=c,
        )
        self.bodies = {}
        self.segment_roles = {}
        self._visuals = []
        half = [s / 2 for s in TABLE_SIZE_M]
        collision = pybullet.createCollisionShape(
            pybullet.GEOM_BOX, halfExtents=half, physicsClientId=c
        )
        visual = -1
        if self.render:
            visual = pybullet.createVisualShape(
                pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[*TABLE_COLOR, 1], physicsClientId=c
            )
        self.table_id = pybullet.createMultiBody(
            0, collision, visual, [0, 0, -half[2]], physicsClientId=c
        )
        pybullet.changeDynamics(
            self.table_id, -1, lateralFriction=0.8, restitution=0.2, physicsClientId=c
        )
        self.segment_roles[self.table_id] = "table"
        if self.render:
            floor = pybullet.createVisualShape(
                pybullet.GEOM_BOX,
                halfExtents=[3, 3, 0.01],
                rgbaColor=[*FLOOR_COLOR, 1],
                physicsClientId=c,
            )
            pybullet.createMultiBody(0, -1, floor, [0, 0, -FLOOR_DROP_M], physicsClientId=c)

    def _spawn(
        self, role: Role, model: ObjectModel, position: Vec3, orientation: Quat
    ) -> BodyHandle:
        """Create the body with its object-frame origin at `position` (orientation applied)."""
        c = self.client
        com = model.center_of_mass()
        arrays = _shape_arrays(model.parts, com)
        collision = pybullet.createCollisionShapeArray(
            shapeTypes=arrays["shapeTypes"],
            radii=arrays["radii"],
            halfExtents=arrays["halfExtents"],
            lengths=arrays["lengths"],
            collisionFramePositions=arrays["frame_positions"],
            collisionFrameOrientations=arrays["frame_orientations"],
            physicsClientId=c,
        )
        com_world = _add(position, _rotate(orientation, com))
        # The first colour's parts are the body's own visual (a body without one would be drawn
        # from its collision shapes); each further colour is a visual-only body kept on it.
        visuals = self._visual_shapes(model, com) if self.render else []
        own_visual = visuals[0][1] if visuals else -1
        mass = model.mass
        if role == "target" and model.opening is not None:
            mass *= self.settings.container_mass_scale
        if role == "target" and self.settings.target_is_fixed(model):
            mass = 0.0  # fixed to the table: a static body
        body = pybullet.createMultiBody(
            mass, collision, own_visual, list(com_world), list(orientation), physicsClientId=c
        )
        smallest = min(min(p.half_extents) for p in model.parts)
        pybullet.changeDynamics(
            body,
            -1,
            lateralFriction=model.friction * self.settings.friction_scale,
            restitution=min(1.0, model.restitution * self.settings.restitution_scale),
            rollingFriction=0.0004,
            spinningFriction=0.001,
            # Continuous collision for fast small pieces against thin walls.
            ccdSweptSphereRadius=max(0.0008, 0.5 * smallest),
            physicsClientId=c,
        )
        handle = BodyHandle(body, model, com)
        self.bodies[role] = handle
        self.segment_roles[body] = role
        for index, (color_index, visual) in enumerate(visuals):
            if index == 0:
                ghost = body
            else:
                ghost = pybullet.createMultiBody(
                    0, -1, visual, list(com_world), list(orientation), physicsClientId=c
                )
                self._visuals.append((ghost, handle, color_index))
                self.segment_roles[ghost] = role
            pybullet.changeVisualShape(
                ghost, -1, rgbaColor=[*model.colors[color_index], 1], physicsClientId=c
            )
        return handle

    def _visual_shapes(self, model: ObjectModel, com: Vec3) -> list[tuple[int, int]]:
        """(colour index, visual shape) for each colour that some part has."""
        shapes = []
        for color_index in range(len(model.colors)):
            parts = tuple(p for p in model.parts if p.color == color_index)
            if not parts:
                continue
            arrays = _shape_arrays(parts, com)
            visual = pybullet.createVisualShapeArray(
                shapeTypes=arrays["shapeTypes"],
                radii=arrays["radii"],
                halfExtents=arrays["halfExtents"],
                lengths=arrays["lengths"],
                visualFramePositions=arrays["frame_positions"],
                visualFrameOrientations=arrays["frame_orientations"],
                physicsClientId=self.client,
            )
            shapes.append((color_index, visual))
        return shapes

    def sync_visuals(self) -> None:
        """Put every visual body onto its physics body (called before each capture)."""
        for ghost, owner, _ in self._visuals:
            position, orientation = pybullet.getBasePositionAndOrientation(
                owner.body_id, physicsClientId=self.client
            )
            pybullet.resetBasePositionAndOrientation(
                ghost, position, orientation, physicsClientId=self.client
            )

    def object_pose(self, role: Role) -> tuple[Vec3, Quat]:
        """Pose of the object frame (base centre) of the body with `role`."""
        handle = self.bodies[role]
        com, orientation = pybullet.getBasePositionAndOrientation(
            handle.body_id, physicsClientId=self.client
        )
        origin = _sub(tuple(com), _rotate(tuple(orientation), handle.com_offset))
        return origin, tuple(orientation)  # type: ignore[return-value]

    # --- the trial
    def run(
        self,
        grasped: ObjectModel,
        target: ObjectModel,
        rng: np.random.Generator,
        capture_pre: Capture | None = None,
        capture_post: Capture | None = None,
    ) -> tuple[Outcome, object, object]:
        """Perform one drop; returns the outcome and what the two captures returned."""
        s = self.settings
        self._reset()
        jitter = rng.normal(0.0, s.target_jitter_m, size=2)
        target_yaw = rng.uniform(-s.target_yaw_jitter_deg, s.target_yaw_jitter_deg)
        # A hair above the table: no initial interpenetration.
        self._spawn(
            "target",
            target,
            (float(jitter[0]), float(jitter[1]), 0.0005),
            euler_quat(0, 0, target_yaw),
        )
        self._settle(max_time_s=0.5)  # let it sit (a tall bottle may rock)
        self.sync_visuals()
        pre = capture_pre(self) if capture_pre is not None else None

        tilt = rng.normal(0.0, s.hold_tilt_sigma_deg, size=2)
        yaw = rng.uniform(-s.hold_yaw_range_deg, s.hold_yaw_range_deg)
        hold = choose_hold(grasped, target, s.fit_margin, s.heavy_end_first, s.end_first)
        orientation = quat_multiply(euler_quat(float(tilt[0]), float(tilt[1]), yaw), hold)
        handle = self._spawn("grasped", grasped, (0.0, 0.0, 2.0), orientation)
        low, high = self._aabb(handle.body_id)
        _, target_high = self._aabb(self.bodies["target"].body_id)
        aim = self._drop_point(target)
        # Placement error: the arm's own, and the operator's, which grows with O_G's size.
        extra = s.placement_error_per_m * max(high[0] - low[0], high[1] - low[1])
        sigma = s.lateral_sigma_m + extra
        cap = s.lateral_max_m + _PLACEMENT_CAP_RATIO * extra
        offset = rng.normal(0.0, sigma, size=2)
        norm = float(np.hypot(*offset))
        if norm > cap:
            offset = offset * (cap / norm)
        com, quat = pybullet.getBasePositionAndOrientation(
            handle.body_id, physicsClientId=self.client
        )
        # The arm centres the middle of what it holds over the target (the operator puts
        # objects in the gripper by eye, not at their balance point).
        middle = ((low[0] + high[0]) / 2, (low[1] + high[1]) / 2)
        shift = (
            aim[0] + float(offset[0]) - middle[0],
            aim[1] + float(offset[1]) - middle[1],
            target_high[2] + s.drop_gap_m - low[2],
        )
        pybullet.resetBasePositionAndOrientation(
            handle.body_id, _add(tuple(com), shift), quat, physicsClientId=self.client
        )
        push = rng.normal(0.0, s.release_speed_sigma_mps, size=2)
        spin = rng.normal(0.0, s.release_spin_sigma_rps, size=3)
        pybullet.resetBaseVelocity(
            handle.body_id,
            [float(push[0]), float(push[1]), 0.0],
            spin.tolist(),
            physicsClientId=self.client,
        )
        settle_time, settled = self._settle(max_time_s=s.max_time_s)
        outcome = self.outcome(settle_time, settled)
        self.sync_visuals()
        post = capture_post(self) if capture_post is not None else None
        return outcome, pre, post

    def _drop_point(self, target: ObjectModel) -> Vec3:
        """Where the arm aims: the opening's centre, else the middle of the target's top."""
        origin, orientation = self.object_pose("target")
        if target.opening is not None:
            local: Vec3 = (0.0, 0.0, 0.0)
        else:
            low, high = target.bounds()
            local = ((low[0] + high[0]) / 2, (low[1] + high[1]) / 2, 0.0)
        return _add(origin, _rotate(orientation, local))

    def _aabb(self, body: int) -> tuple[Vec3, Vec3]:
        low, high = pybullet.getAABB(body, physicsClientId=self.client)
        return tuple(low), tuple(high)  # type: ignore[return-value]

    def _settle(self, max_time_s: float) -> tuple[float, bool]:
        """Step until every dynamic body has been still for rest_time_s, or the time cap."""
        s = self.settings
        c = self.client
        check_every = 8
        still_needed = max(1, round(s.rest_time_s / (s.time_step_s * check_every)))
        still = 0
        steps = 0
        max_steps = round(max_time_s / s.time_step_s)
        dynamic = [h.body_id for h in self.bodies.values()]
        while steps < max_steps:
            for _ in range(check_every):
                pybullet.stepSimulation(physicsClientId=c)
            steps += check_every
            moving = False
            for body in dynamic:
                linear, angular = pybullet.getBaseVelocity(body, physicsClientId=c)
                if (
                    math.hypot(*linear) > s.rest_linear_mps
                    or math.hypot(*angular) > s.rest_angular_rps
                ):
                    moving = True
                    break
            still = 0 if moving else still + 1
            if still >= still_needed:
                return steps * s.time_step_s, True
        return steps * s.time_step_s, False

    def _touching(self, a: int, b: int) -> bool:
        return bool(
            pybullet.getClosestPoints(
                a, b, self.settings.contact_tolerance_m, physicsClientId=self.client
            )
        )

    def _touches_floor(self, opening: Opening) -> bool:
        """Whether O_G's contacts with O_T include one on the container's floor."""
        origin, orientation = self.object_pose("target")
        rotation = np.array(quat_matrix(orientation))
        contacts = pybullet.getClosestPoints(
            self.bodies["grasped"].body_id,
            self.bodies["target"].body_id,
            self.settings.contact_tolerance_m,
            physicsClientId=self.client,
        )
        for contact in contacts:
            point = (np.array(contact[6]) - np.array(origin)) @ rotation
            if point[2] < opening.floor_z + 0.01:
                return True
        return False

    def outcome(self, settle_time_s: float, settled: bool) -> Outcome:
        """IN / ON from the physical end state."""
        grasped = self.bodies["grasped"]
        target = self.bodies["target"]
        touches_target = self._touching(grasped.body_id, target.body_id)
        touches_table = self._touching(grasped.body_id, self.table_id)
        on = touches_target and not touches_table

        origin, orientation = self.object_pose("target")
        rotation = np.array(quat_matrix(orientation))
        g_origin, g_orientation = self.object_pose("grasped")
        points = grasped.model.surface_points() @ np.array(quat_matrix(g_orientation)).T + np.array(
            g_origin
        )
        local = (points - np.array(origin)) @ rotation  # O_G's points in O_T's frame
        centre = (local.min(axis=0) + local.max(axis=0)) / 2
        lateral = float(np.hypot(centre[0], centre[1]))
        opening = target.model.opening
        depth_below_rim = -math.inf
        inside = False
        on_floor = False
        if opening is not None:
            upright = rotation[2, 2] >= math.cos(math.radians(self.settings.max_container_tilt_deg))
            depth_below_rim = opening.rim_z - float(local[:, 2].min())
            extent = float(np.ptp(local[:, 2]))
            below = local[local[:, 2] < opening.rim_z]
            radial = np.hypot(below[:, 0], below[:, 1]) if len(below) else np.zeros(1)
            # Inside: whatever of O_G is below the rim is within the mouth, and O_G has sunk
            # below the rim by at least 40% (in_depth_fraction) of the smaller of its own
            # height and the container's depth (a cube wedged in a cup's mouth counts; a can
            # perched on the rim with most of it sticking out does not).
            needed = self.settings.in_depth_fraction * min(extent, opening.depth)
            inside = bool(
                upright
                and touches_target
                and not touches_table
                and float(radial.max()) < opening.inner_radius + 0.003
                and depth_below_rim >= needed
            )
            on_floor = bool(inside) and self._touches_floor(opening)
            if self.settings.leaning_counts_in and not inside and upright and touches_target:
                mouth = local[
                    (local[:, 2] < opening.rim_z)
                    & (np.hypot(local[:, 0], local[:, 1]) < opening.inner_radius)
                ]
                deepest = opening.rim_z - float(mouth[:, 2].min()) if len(mouth) else -math.inf
                inside = deepest >= 0.4 * opening.depth
        return Outcome(
            label_in=int(inside),
            label_on=int(on),
            touches_target=touches_target,
            touches_table=touches_table,
            lateral_offset_m=lateral,
            depth_below_rim_m=depth_below_rim,
            rests_on_floor=on_floor,
            settle_time_s=settle_time_s,
            settled=settled,
        )


_AXIS_HOLDS: tuple[Vec3, ...] = ((0.0, 0.0, 0.0), (90.0, 0.0, 0.0), (0.0, 90.0, 0.0))


def footprint_radius(model: ObjectModel, orientation: Quat, lowest_m: float | None = None) -> float:
    """Radius of the smallest centred circle around O_G's horizontal footprint when held so
    (`lowest_m`: of its lowest part that high only, centred on the whole's middle)."""
    points = model.surface_points() @ np.array(quat_matrix(orientation)).T
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    if lowest_m is not None:
        points = points[points[:, 2] <= points[:, 2].min() + lowest_m]
    return float(np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1]).max())


def choose_hold(
    grasped: ObjectModel,
    target: ObjectModel,
    fit_margin: float,
    heavy_end_first: bool = False,
    end_first: bool = False,
) -> Quat:
    """The operator's grasp: the catalog's hold, unless the target has an opening that O_G
    fits through only when turned (a spoon end-on, a box on end); then that turn, with
    `heavy_end_first` the way round that puts its heavy end down. With `end_first`, when no
    turn fits whole, the end-on turn whose lowest part (as deep as the container) fits
    the mouth best, if one does (a hammer handle-down)."""
    default = euler_quat(*grasped.hold_euler_deg)
    opening = target.opening
    if opening is None:
        return default
    room = opening.inner_radius * fit_margin
    if footprint_radius(grasped, default) <= room:
        return default
    candidates = sorted(
        (footprint_radius(grasped, q), index, q)
        for index, q in enumerate(euler_quat(*e) for e in _AXIS_HOLDS)
    )
    radius, index, best = candidates[0]
    if radius > room:
        return _end_first(grasped, opening.depth, room) if end_first else default
    if heavy_end_first and index in _END_ON_FLIPS:
        # The same end-on turn the other way round has the same footprint: the operator puts
        # the heavy end first (a spoon bowl-down), the lower centre of mass.
        flipped = euler_quat(*_END_ON_FLIPS[index])
        if _com_height(grasped, flipped) < _com_height(grasped, best) - 1e-6:
            return flipped
    return best


def _end_first(grasped: ObjectModel, depth: float, room: float) -> Quat:
    """The end-on turn (either way round) whose lowest `depth` fits within `room` best; the
    catalog's hold when none does."""
    turns = [*(_AXIS_HOLDS[i] for i in _END_ON_FLIPS), *_END_ON_FLIPS.values()]
    radius, index = min(
        (footprint_radius(grasped, euler_quat(*e), depth), index) for index, e in enumerate(turns)
    )
    return euler_quat(*turns[index]) if radius <= room else euler_quat(*grasped.hold_euler_deg)


# The end-on turns of _AXIS_HOLDS (by index) the other way round.
_END_ON_FLIPS: dict[int, Vec3] = {1: (-90.0, 0.0, 0.0), 2: (0.0, -90.0, 0.0)}


def _com_height(model: ObjectModel, orientation: Quat) -> float:
    """How high O_G's centre of mass is above its lowest point when held so."""
    rotation = np.array(quat_matrix(orientation))
    points = model.surface_points() @ rotation.T
    return float((rotation @ np.array(model.center_of_mass()))[2] - points[:, 2].min())


def _add(a: tuple[float, ...], b: tuple[float, ...]) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _sub(a: tuple[float, ...], b: tuple[float, ...]) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])
