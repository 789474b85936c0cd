"""An object model and its geometry: materials, convex primitives, a container's opening,
and the quaternions that pose the parts (x, y, z, w, as pybullet)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

PrimitiveKind = Literal["box", "cylinder", "sphere"]
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Rgb = tuple[float, float, float]


@dataclass(frozen=True)
class Material:
    """Contact and sensor behaviour of a surface class."""

    friction: float
    restitution: float
    specular: float  # 0..1, how shiny in colour
    depth_dropout: float  # fraction of the object's pixels with no depth return
    false_depth: float  # fraction of pixels with a wrong depth (specular bounce, see-through)
    see_through: bool  # false depth is the surface behind the object (transparent)


# Bullet multiplies the two bodies' friction coefficients at a contact: these are square roots
# of typical pair values (cardboard on plastic ~0.7, plastic on plastic ~0.55, metal ~0.4).
MATERIALS: dict[str, Material] = {
    # Cardboard, fruit, wood, foam: diffuse, grippy, dead.
    "matte": Material(0.9, 0.1, 0.05, 0.0, 0.0, False),
    "plastic": Material(0.75, 0.3, 0.3, 0.01, 0.0, False),
    "glossy": Material(0.65, 0.3, 0.8, 0.05, 0.03, False),
    # Stereo depth fails on mirror-like surfaces: holes and scattered wrong values.
    "metal": Material(0.6, 0.2, 1.0, 0.3, 0.15, False),
    # The projector pattern passes through: mostly holes, or the table behind.
    "transparent": Material(0.6, 0.3, 0.6, 0.45, 0.4, True),
}


@dataclass(frozen=True)
class Primitive:
    """One convex piece, its pose in the object frame."""

    kind: PrimitiveKind
    half_extents: Vec3  # box: half sizes; cylinder: (radius, radius, half height); sphere: r
    position: Vec3
    orientation: Quat  # x, y, z, w
    color: int

    @property
    def radius(self) -> float:
        return self.half_extents[0]

    @property
    def length(self) -> float:
        return 2 * self.half_extents[2]

    @property
    def volume(self) -> float:
        hx, hy, hz = self.half_extents
        if self.kind == "box":
            return 8 * hx * hy * hz
        if self.kind == "cylinder":
            return math.pi * hx * hx * 2 * hz
        return 4 / 3 * math.pi * hx**3


@dataclass(frozen=True)
class Opening:
    """The mouth of a container in its own frame: what `IN` is measured against."""

    inner_radius: float  # at the rim
    rim_z: float
    floor_z: float

    @property
    def depth(self) -> float:
        return self.rim_z - self.floor_z


@dataclass(frozen=True)
class ObjectModel:
    name: str
    parts: tuple[Primitive, ...]
    mass: float
    colors: tuple[Rgb, ...]
    material: str
    friction: float
    restitution: float
    hold_euler_deg: Vec3
    opening: Opening | None
    source: str
    note: str

    @property
    def material_class(self) -> Material:
        return MATERIALS[self.material]

    def bounds(self) -> tuple[Vec3, Vec3]:
        """Axis-aligned bounds of the object in its own frame (conservative for rotated parts)."""
        lows = [math.inf] * 3
        highs = [-math.inf] * 3
        for part in self.parts:
            extent = _rotated_extent(part)
            for axis in range(3):
                lows[axis] = min(lows[axis], part.position[axis] - extent[axis])
                highs[axis] = max(highs[axis], part.position[axis] + extent[axis])
        return (lows[0], lows[1], lows[2]), (highs[0], highs[1], highs[2])

    def surface_points(self) -> np.ndarray:
        """Points on the surface of every part (N x 3, object frame): corners of boxes, rims of
        cylinders, a shell of points on spheres. Enough to find what lies below a rim."""
        points = [_part_points(part) for part in self.parts]
        return np.concatenate(points, axis=0)

    def center_of_mass(self) -> Vec3:
        """Volume-weighted centroid of the parts (uniform density)."""
        total = sum(p.volume for p in self.parts)
        return tuple(  # type: ignore[return-value]
            sum(p.position[axis] * p.volume for p in self.parts) / total for axis in range(3)
        )


_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
_RING = np.array(
    [[math.cos(a), math.sin(a)] for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
)
_SHELL = np.array(
    [v for v in ([x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)) if any(v)],
    float,
)
_SHELL /= np.linalg.norm(_SHELL, axis=1, keepdims=True)


def _part_points(part: Primitive) -> np.ndarray:
    if part.kind == "box":
        local = _CORNERS * np.array(part.half_extents)
    elif part.kind == "cylinder":
        r, hz = part.radius, part.half_extents[2]
        local = np.concatenate(
            [np.column_stack([_RING * r, np.full(len(_RING), z)]) for z in (-hz, hz)]
        )
    else:
        local = _SHELL * part.radius
    rotation = np.array(quat_matrix(part.orientation))
    return local @ rotation.T + np.array(part.position)


def _rotated_extent(part: Primitive) -> Vec3:
    matrix = quat_matrix(part.orientation)
    if part.kind == "sphere":
        r = part.radius
        return (r, r, r)
    if part.kind == "cylinder":
        r, hz = part.radius, part.half_extents[2]
        # A cylinder's support along a world axis: r*sqrt(1 - a_z^2) + hz*|a_z|.
        out = []
        for row in matrix:
            axial = abs(row[2])
            out.append(r * math.sqrt(max(0.0, 1 - axial * axial)) + hz * axial)
        return (out[0], out[1], out[2])
    hx, hy, hz = part.half_extents
    return tuple(  # type: ignore[return-value]
        abs(row[0]) * hx + abs(row[1]) * hy + abs(row[2]) * hz for row in matrix
    )


def euler_quat(roll_deg: float, pitch_deg: float, yaw_deg: float) -> Quat:
    """Quaternion (x, y, z, w) of extrinsic x-y-z rotations (as getQuaternionFromEuler)."""
    r, p, y = (math.radians(v) / 2 for v in (roll_deg, pitch_deg, yaw_deg))
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def quat_multiply(a: Quat, b: Quat) -> Quat:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_matrix(q: Quat) -> tuple[Vec3, Vec3, Vec3]:
    x, y, z, w = q
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )
