"""Other objects on the table around O_T, each slid up to its wanted gap from O_T's outline
(measured by Bullet's closest points, so "touching" is within the contact tolerance whatever
the shapes), never overlapping another."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from inon.objects.shapes import euler_quat
from inon.sim._pybullet import pybullet
from inon.sim.world import ClutterPlacement

if TYPE_CHECKING:
    from inon.sim.scene import DropScene, Role

CLUTTER_ROLES: tuple[Role, ...] = ("clutter1", "clutter2", "clutter3", "clutter4")
START_DISTANCE_M = 0.6  # where a clutter object starts before it is slid in
MIN_CLEARANCE_M = 0.003  # between two clutter objects
_TRIES = 6  # directions tried (each a seventh of a turn on) before an object is left out
_SLIDES = 4


def _distance(scene: DropScene, a: int, b: int) -> float:
    points = pybullet.getClosestPoints(a, b, 2.0, physicsClientId=scene.client)
    return min((p[8] for p in points), default=math.inf)


def place_clutter(scene: DropScene, placements: tuple[ClutterPlacement, ...]) -> int:
    """Spawn each placement beside the target already in `scene`; returns how many found room
    (one that overlaps another clutter object in every direction tried is left out)."""
    target = scene.bodies["target"].body_id
    origin, _ = scene.object_pose("target")
    placed: list[int] = []
    for role, placement in zip(CLUTTER_ROLES, placements, strict=False):
        orientation = euler_quat(0.0, 0.0, placement.yaw_deg)
        handle = scene._spawn(role, placement.model, (0.0, 0.0, 10.0 + len(placed)), orientation)
        body = handle.body_id
        for attempt in range(_TRIES):
            angle = placement.angle_rad + attempt * 2 * math.pi / 7
            direction = (math.cos(angle), math.sin(angle))
            distance = START_DISTANCE_M
            for _ in range(_SLIDES):
                position = (
                    origin[0] + distance * direction[0],
                    origin[1] + distance * direction[1],
                    0.0005,
                )
                scene.set_object_pose(role, position, orientation)
                distance -= _distance(scene, body, target) - placement.gap_m
            position = (
                origin[0] + distance * direction[0],
                origin[1] + distance * direction[1],
                0.0005,
            )
            scene.set_object_pose(role, position, orientation)
            if all(_distance(scene, body, other) >= MIN_CLEARANCE_M for other in placed):
                placed.append(body)
                break
        else:
            scene.remove(role)
    return len(placed)
