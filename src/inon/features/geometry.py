"""Geometry (G): a third kind of static object data, read from the simulator's catalog.

Per object: its extents (largest to smallest), bounding volume, mass, whether it is a
container, its opening (radius, depth), the smallest horizontal cross-section it can be turned
to (the narrowest way it goes into a mouth), its upright footprint and height, and whether
its top is flat. Per pair, what decides fit and support: does O_G's smallest cross-section
pass O_T's opening (and by how much), is O_G deep enough to sink in, size and mass ratios,
does O_G overhang O_T's top.

Every feature comes from the catalog's geometry alone (no labels). Columns are standardised
over the objects (per object) and over every ordered pair of the table (per pair), which is
static data too. Logs are of sizes in centimetres and masses in grams.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from inon.features.errors import FeatureError
from inon.objects.catalog import Catalog, load_catalog
from inon.objects.shapes import ObjectModel, euler_quat, quat_matrix

OBJECT_FEATURES = (
    "log_extent_large",
    "log_extent_middle",
    "log_extent_small",
    "log_volume",
    "log_mass",
    "container",
    "log_opening_radius",
    "log_opening_depth",
    "log_narrowest_radius",
    "log_footprint_area",
    "log_height",
    "flat_top",
)
PAIR_FEATURES = (
    "fits_opening",  # O_G's narrowest cross-section passes O_T's mouth
    "fit_margin",  # O_T's opening radius minus O_G's narrowest radius, in cm (0: no opening)
    "log_fit_ratio",  # log of O_G's narrowest radius over O_T's opening radius
    "sinks_ratio",  # O_T's opening depth over O_G's height when turned to fit
    "log_mass_ratio",
    "log_volume_ratio",
    "log_height_ratio",
    "overhang",  # log of O_G's footprint over O_T's footprint (above 0: O_G overhangs)
    "log_length_over_width",  # O_G's longest extent over O_T's width: can it tip O_T?
)
GEOMETRY_DIM = 2 * len(OBJECT_FEATURES) + len(PAIR_FEATURES)
_HOLDS = ((0.0, 0.0, 0.0), (90.0, 0.0, 0.0), (0.0, 90.0, 0.0))
# The operator's fit margin of the simulator (`DropSettings.fit_margin`).
FIT_MARGIN = 0.92
_NO_OPENING_CM = 0.05  # "radius" and "depth" of a target without an opening, for the logs


def _cm(metres: float) -> float:
    return max(metres * 100.0, 1e-3)


@dataclass(frozen=True)
class ObjectGeometry:
    """The raw (unstandardised) physical facts of one object, in metres and kilograms."""

    name: str
    extents: tuple[float, float, float]  # largest first
    mass: float
    opening_radius: float  # 0 without an opening
    opening_depth: float
    narrowest_radius: float  # the smallest footprint radius over the axis turns
    narrowest_height: float  # its height when turned so
    footprint: tuple[float, float]  # upright x, y size
    height: float
    flat_top: bool

    @property
    def container(self) -> bool:
        return self.opening_radius > 0

    @property
    def volume(self) -> float:
        x, y, z = self.extents
        return x * y * z

    def vector(self) -> np.ndarray:
        large, middle, small = self.extents
        opening = self.opening_radius if self.container else _NO_OPENING_CM / 100
        depth = self.opening_depth if self.container else _NO_OPENING_CM / 100
        return np.array(
            [
                math.log(_cm(large)),
                math.log(_cm(middle)),
                math.log(_cm(small)),
                math.log(_cm(large) * _cm(middle) * _cm(small)),
                math.log(max(self.mass * 1000.0, 1e-3)),
                float(self.container),
                math.log(_cm(opening)),
                math.log(_cm(depth)),
                math.log(_cm(self.narrowest_radius)),
                math.log(_cm(self.footprint[0]) * _cm(self.footprint[1])),
                math.log(_cm(self.height)),
                float(self.flat_top),
            ],
            dtype=np.float64,
        )


def object_geometry(model: ObjectModel) -> ObjectGeometry:
    """The physical facts of one catalog object."""
    low, high = model.bounds()
    size = [h - lo for lo, h in zip(low, high, strict=True)]
    extents = sorted(size, reverse=True)
    turns = []
    for euler in _HOLDS:
        # As `inon.sim.scene.footprint_radius`: the smallest centred circle around the
        # horizontal footprint when held so (kept here so that geometry needs no pybullet).
        points = model.surface_points() @ np.array(quat_matrix(euler_quat(*euler))).T
        centre = (points.min(axis=0) + points.max(axis=0)) / 2
        radius = float(np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1]).max())
        turns.append((radius, float(np.ptp(points[:, 2]))))
    narrowest, narrowest_height = min(turns)
    opening = model.opening
    top = max(model.parts, key=lambda p: p.position[2] + p.half_extents[2])
    flat_top = top.kind == "box" or (
        top.kind == "cylinder" and abs(quat_matrix(top.orientation)[2][2]) > 0.9
    )
    return ObjectGeometry(
        name=model.name,
        extents=(extents[0], extents[1], extents[2]),
        mass=model.mass,
        opening_radius=opening.inner_radius if opening else 0.0,
        opening_depth=opening.depth if opening else 0.0,
        narrowest_radius=narrowest,
        narrowest_height=narrowest_height,
        footprint=(size[0], size[1]),
        height=size[2],
        flat_top=bool(flat_top or opening is not None),
    )


def pair_vector(grasped: ObjectGeometry, target: ObjectGeometry) -> np.ndarray:
    """What decides fit and support for O_G dropped onto O_T (raw, unstandardised)."""
    if target.container:
        room = target.opening_radius * FIT_MARGIN
        fits = float(grasped.narrowest_radius <= room)
        margin = (target.opening_radius - grasped.narrowest_radius) * 100.0
        fit_ratio = math.log(_cm(grasped.narrowest_radius) / _cm(target.opening_radius))
        sinks = target.opening_depth / max(grasped.narrowest_height, 1e-3)
    else:
        fits, margin, fit_ratio, sinks = (
            0.0,
            0.0,
            math.log(_cm(grasped.narrowest_radius) / 0.05),
            0.0,
        )
    g_area = _cm(grasped.footprint[0]) * _cm(grasped.footprint[1])
    t_area = _cm(target.footprint[0]) * _cm(target.footprint[1])
    return np.array(
        [
            fits,
            margin,
            fit_ratio,
            min(sinks, 5.0),
            math.log(grasped.mass / target.mass),
            math.log(grasped.volume / target.volume),
            math.log(_cm(grasped.height) / _cm(target.height)),
            math.log(g_area / t_area),
            math.log(_cm(grasped.extents[0]) / _cm(min(target.footprint))),
        ],
        dtype=np.float64,
    )


@dataclass(frozen=True)
class GeometryFeatures:
    """Standardised geometry of every object, and the pair features of any pair of them."""

    names: tuple[str, ...]
    objects: np.ndarray  # (n_objects, len(OBJECT_FEATURES)), standardised
    raw: dict[str, ObjectGeometry]
    pair_mean: np.ndarray
    pair_std: np.ndarray
    digest: str  # what the features were computed from (the catalog entries)

    def _row(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise FeatureError(f"no geometry for object {name!r} (not in the catalog)") from None

    def pairs(self, grasped: Sequence[str], target: Sequence[str]) -> np.ndarray:
        """(N, GEOMETRY_DIM) float32: O_G's features, O_T's, and the pair's, standardised."""
        if len(grasped) != len(target):
            raise FeatureError("grasped and target lists differ in length")
        rows = []
        for g, t in zip(grasped, target, strict=True):
            g_row, t_row = self._row(g), self._row(t)  # unknown names: a FeatureError
            pair = (pair_vector(self.raw[g], self.raw[t]) - self.pair_mean) / self.pair_std
            rows.append(np.concatenate([self.objects[g_row], self.objects[t_row], pair]))
        if not rows:
            return np.zeros((0, GEOMETRY_DIM), dtype=np.float32)
        return np.stack(rows).astype(np.float32)


def _standardise(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = values.mean(axis=0)
    std = values.std(axis=0)
    return mean, np.where(std > 1e-9, std, 1.0)


def geometry_features(
    names: Sequence[str],
    catalog: Catalog | None = None,
    groups: Sequence[Sequence[str]] | None = None,
    standardise_over: Sequence[str] | None = None,
) -> GeometryFeatures:
    """Geometry of `names` from the catalog (the built-in one by default). The pair columns
    are standardised over every ordered pair within each of `groups` (the folds; default: all
    of `names` as one group), the object columns over `standardise_over` (default: `names`;
    the paper's objects, so that registered objects change none of the paper's features)."""
    catalog = catalog or load_catalog()
    names = tuple(names)
    missing = [n for n in names if n not in catalog]
    if missing:
        raise FeatureError(
            f"{len(missing)} object(s) have no simulator catalog entry, so no geometry: "
            f"{', '.join(missing[:5])}"
        )
    raw = {n: object_geometry(catalog.resolve(n)) for n in names}
    objects = np.stack([raw[n].vector() for n in names])
    over = names if standardise_over is None else tuple(standardise_over)
    mean, std = _standardise(np.stack([raw[n].vector() for n in over]))
    pair_rows = [
        pair_vector(raw[g], raw[t]) for group in (groups or [names]) for g in group for t in group
    ]
    pair_mean, pair_std = _standardise(np.stack(pair_rows))
    digest = hashlib.sha256(
        repr([(raw[n], n) for n in names]).encode() + repr(PAIR_FEATURES).encode()
    ).hexdigest()[:16]
    return GeometryFeatures(
        names, ((objects - mean) / std).astype(np.float32), raw, pair_mean, pair_std, digest
    )
