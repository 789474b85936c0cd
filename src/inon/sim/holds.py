"""How the operator holds O_G over the target: the catalog's hold, or the turn that fits a
container's mouth (end-on, heavy end first, or the end that fits)."""

from __future__ import annotations

import numpy as np

from inon.objects.shapes import ObjectModel, Quat, Vec3, euler_quat, quat_matrix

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
