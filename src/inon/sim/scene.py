"""The drop trial in PyBullet: a table, the target at the origin, the grasped object released
1 cm above the target's top (the paper: within 3 cm), simulated until at rest; the outcome read
from the end state."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from inon.objects.shapes import (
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
from inon.sim._pybullet import pybullet
from inon.sim.clutter import place_clutter
from inon.sim.errors import SimError
from inon.sim.holds import _com_height as _com_height
from inon.sim.holds import choose_hold as choose_hold
from inon.sim.holds import footprint_radius as footprint_radius
from inon.sim.settings import FIXED_TARGETS as FIXED_TARGETS
from inon.sim.settings import DropSettings as DropSettings
from inon.sim.world import Release, World

Role = Literal["table", "target", "grasped", "clutter1", "clutter2", "clutter3", "clutter4"]

TABLE_SIZE_M = (1.2, 1.0, 0.04)
TABLE_COLOR: Rgb = (0.62, 0.6, 0.56)
FLOOR_DROP_M = 0.75
FLOOR_COLOR: Rgb = (0.3, 0.3, 0.32)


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


def _shape_arrays(
    parts: tuple[Primitive, ...], offset: Vec3, frame: Literal["collision", "visual"]
) -> dict[str, list]:
    """The keyword arguments of pybullet's create{Collision,Visual}ShapeArray for `parts`,
    their frames relative to `offset` (`frame` names which call's frame arguments)."""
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
        f"{frame}FramePositions": positions,
        f"{frame}FrameOrientations": orientations,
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
    def _reset(self, table_color: Rgb = TABLE_COLOR) -> None:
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
                pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[*table_color, 1], physicsClientId=c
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
        collision = pybullet.createCollisionShapeArray(
            **_shape_arrays(model.parts, com, "collision"), physicsClientId=c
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
        if role.startswith("clutter"):
            # Other objects stand still where they are put (static bodies: a dynamic one
            # costs every step of the drop its contacts with the table, 4x slower with four).
            mass = 0.0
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
            visual = pybullet.createVisualShapeArray(
                **_shape_arrays(parts, com, "visual"), physicsClientId=self.client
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

    def set_object_pose(self, role: Role, origin: Vec3, orientation: Quat) -> None:
        """Put the object frame (base centre) of the body with `role` at `origin`, at rest."""
        handle = self.bodies[role]
        com = _add(origin, _rotate(orientation, handle.com_offset))
        c = self.client
        pybullet.resetBasePositionAndOrientation(
            handle.body_id, com, orientation, physicsClientId=c
        )
        pybullet.resetBaseVelocity(handle.body_id, [0, 0, 0], [0, 0, 0], physicsClientId=c)

    def remove(self, role: Role) -> None:
        """Take the body with `role` (and its visual bodies) out of the scene."""
        handle = self.bodies.pop(role)
        ghosts = [ghost for ghost, owner, _ in self._visuals if owner is handle]
        self._visuals = [v for v in self._visuals if v[1] is not handle]
        for body in (handle.body_id, *ghosts):
            self.segment_roles.pop(body, None)
            pybullet.removeBody(body, physicsClientId=self.client)

    # --- the trial
    def run(
        self,
        grasped: ObjectModel,
        target: ObjectModel,
        rng: np.random.Generator,
        capture_pre: Capture | None = None,
        capture_post: Capture | None = None,
        world: World | None = None,
    ) -> tuple[Outcome, object, object]:
        """Perform one drop; returns the outcome and what the two captures returned. `world`
        adds what a trial's domains put in the scene (other objects, the table's colour, where
        the arm lets go); None: as today."""
        s = self.settings
        self._reset(
            TABLE_COLOR if world is None or world.table_color is None else world.table_color
        )
        jitter = rng.normal(0.0, s.target_jitter_m, size=2)
        target_yaw = rng.uniform(-s.target_yaw_jitter_deg, s.target_yaw_jitter_deg)
        # A hair above the table: no initial interpenetration.
        self._spawn(
            "target",
            target,
            (float(jitter[0]), float(jitter[1]), 0.0005),
            euler_quat(0, 0, target_yaw),
        )
        if world is not None and world.clutter:
            place_clutter(self, world.clutter)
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
        if world is not None and world.release is not None:
            shift = _released(
                shift, world.release, (low, high), self._aabb(self.bodies["target"].body_id)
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


def _released(
    shift: Vec3, release: Release, grasped: tuple[Vec3, Vec3], target: tuple[Vec3, Vec3]
) -> Vec3:
    """`shift` moved out by the release's fractions of the two half sizes, and raised."""

    def half(box: tuple[Vec3, Vec3]) -> float:
        return max(box[1][0] - box[0][0], box[1][1] - box[0][1]) / 2

    out = release.target_fraction * half(target) + release.grasped_fraction * half(grasped)
    return (
        shift[0] + out * math.cos(release.angle_rad),
        shift[1] + out * math.sin(release.angle_rad),
        shift[2] + release.extra_height_m,
    )


def _add(a: tuple[float, ...], b: tuple[float, ...]) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _sub(a: tuple[float, ...], b: tuple[float, ...]) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])
