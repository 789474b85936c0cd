"""The object catalog: every object as a compound of convex primitives with size, mass, colours.

A catalog file is JSON: {"format": "inon-sim-catalog", "version": 1, "objects": [entry, ...]}.
Each entry has `name`, `shape`, `mass` (kg), `colors` (RGB in [0, 1]), `material` and `source`
(where its sizes come from), and optionally `hold` (euler degrees: how the robot holds it when
dropping), `friction`, `restitution` and `note`. Shapes, in metres, in the object's own frame
(origin at the centre of its base, z up, resting upright):

- `box` (size [x, y, z]), `cylinder` (radius, height, optional lip {height, wall}: a raised
  seam ring on the top, as on a can), `sphere` (radius);
- `container`: a hollow vessel with a bottom and walls made of `segments` slanted slabs
  (top_radius, bottom_radius, height, wall, bottom; optional `handle` {reach, height,
  thickness, z} and `stem` {height, radius, foot_radius} for a wine glass). Cups, bowls, mug,
  pitcher, plate and skillet are all containers: physically hollow, with an opening;
- `compound`: `parts`, each a box / cylinder / sphere with `pos`, `euler` (degrees), `color`.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from inon.errors import MAX_NAME_CHARS, echo
from inon.objects.errors import CatalogError
from inon.objects.shapes import (
    MATERIALS,
    ObjectModel,
    Opening,
    Primitive,
    Quat,
    euler_quat,
    quat_multiply,
)

CATALOG_FORMAT = "inon-sim-catalog"
CATALOG_VERSION = 1

# Largest plausible object for a tabletop drop; anything bigger is a unit mistake (mm for m).
_MAX_SIZE_M = 1.5
_MIN_SIZE_M = 0.0005
_MAX_MASS_KG = 25.0


class Catalog:
    """Object models by name; `resolve` fails with the closest names when one is unknown."""

    def __init__(self, models: Iterable[ObjectModel]) -> None:
        self._models: dict[str, ObjectModel] = {}
        for model in models:
            self._models[model.name] = model

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._models)

    def __contains__(self, name: object) -> bool:
        return name in self._models

    def __len__(self) -> int:
        return len(self._models)

    def resolve(self, name: str) -> ObjectModel:
        model = self._models.get(name)
        if model is None:
            close = (
                difflib.get_close_matches(name, self._models, n=3, cutoff=0.5)
                if len(name) <= MAX_NAME_CHARS
                else []
            )
            hint = f"; closest: {', '.join(close)}" if close else ""
            raise CatalogError(f"unknown object {echo(name)} (not in the simulator catalog){hint}")
        return model

    def merged(self, other: Catalog) -> Catalog:
        """This catalog with `other`'s entries added (a user entry replaces a built-in one)."""
        return Catalog([*self._models.values(), *other._models.values()])


def builtin_catalog_path() -> Path:
    return Path(str(resources.files("inon.objects") / "catalog" / "ycb.json"))


def load_catalog(extra: Iterable[str | Path] = ()) -> Catalog:
    """The built-in YCB catalog plus user catalog files (same form), later files winning."""
    catalog = read_catalog_file(builtin_catalog_path())
    for path in extra:
        catalog = catalog.merged(read_catalog_file(Path(path)))
    return catalog


def read_catalog_file(path: Path) -> Catalog:
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as error:
        raise CatalogError("catalog file not found", path) from error
    except (OSError, UnicodeDecodeError) as error:
        raise CatalogError(f"cannot read catalog: {error}", path) from error
    except json.JSONDecodeError as error:
        raise CatalogError(f"not valid JSON: {error}", path) from error
    if not isinstance(document, dict) or document.get("format") != CATALOG_FORMAT:
        raise CatalogError(f'not an {CATALOG_FORMAT} file (missing "format")', path)
    version = document.get("version")
    if not isinstance(version, int) or version > CATALOG_VERSION:
        raise CatalogError(
            f"catalog version {version!r} is not supported (this inon reads up to "
            f"{CATALOG_VERSION}; upgrade inon)",
            path,
        )
    entries = document.get("objects")
    if not isinstance(entries, list) or not entries:
        raise CatalogError('"objects" must be a non-empty list', path)
    models = []
    seen: set[str] = set()
    for index, entry in enumerate(entries):
        label = entry.get("name", f"#{index}") if isinstance(entry, dict) else f"#{index}"
        try:
            model = parse_object(entry)
        except _EntryError as error:
            raise CatalogError(f"object {label}: {error}", path) from None
        if model.name in seen:
            raise CatalogError(f"object {model.name} is listed twice", path)
        seen.add(model.name)
        models.append(model)
    return Catalog(models)


class _EntryError(Exception):
    """A problem inside one catalog entry; re-raised as CatalogError naming file and object."""


def _number(
    mapping: Mapping[str, Any], key: str, low: float, high: float, default: float | None = None
) -> float:
    value = mapping.get(key, default)
    if value is None:
        raise _EntryError(f"missing {key!r}")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _EntryError(f"{key!r} must be a number, got {value!r}")
    if not low <= value <= high:
        raise _EntryError(f"{key!r} = {value} is impossible (must be in [{low}, {high}])")
    return float(value)


def _size(mapping: Mapping[str, Any], key: str, default: float | None = None) -> float:
    return _number(mapping, key, _MIN_SIZE_M, _MAX_SIZE_M, default)


def _vector(value: object, key: str, length: int = 3) -> tuple[float, ...]:
    if (
        not isinstance(value, list | tuple)
        or len(value) != length
        or not all(isinstance(v, int | float) and math.isfinite(v) for v in value)
    ):
        raise _EntryError(f"{key!r} must be a list of {length} numbers, got {value!r}")
    return tuple(float(v) for v in value)


def parse_object(entry: object) -> ObjectModel:
    if not isinstance(entry, dict):
        raise _EntryError("an object entry must be a JSON object")
    name = entry.get("name")
    if not isinstance(name, str) or not name.strip() or "#" in name or "/" in name:
        raise _EntryError(f"name must be a non-empty string without '#' or '/', got {name!r}")
    material = entry.get("material")
    if material not in MATERIALS:
        raise _EntryError(f"material {material!r} is not one of {', '.join(MATERIALS)}")
    colors_raw = entry.get("colors")
    if not isinstance(colors_raw, list) or not colors_raw:
        raise _EntryError("colors must be a non-empty list of [r, g, b]")
    colors = []
    for color in colors_raw:
        rgb = _vector(color, "colors")
        if not all(0 <= c <= 1 for c in rgb):
            raise _EntryError(f"colour {list(rgb)} must have components in [0, 1]")
        colors.append((rgb[0], rgb[1], rgb[2]))
    source = entry.get("source")
    if not isinstance(source, str) or not source:
        raise _EntryError("source (where the sizes come from) is required")
    mass = _number(entry, "mass", 1e-4, _MAX_MASS_KG)
    shape = entry.get("shape")
    if not isinstance(shape, dict):
        raise _EntryError("shape must be an object with a 'type'")
    parts, opening = build_shape(shape, len(colors))
    hold = _vector(entry.get("hold", [0, 0, 0]), "hold")
    base = MATERIALS[material]
    return ObjectModel(
        name=name,
        parts=parts,
        mass=mass,
        colors=tuple(colors),
        material=material,
        friction=_number(entry, "friction", 0.0, 3.0, base.friction),
        restitution=_number(entry, "restitution", 0.0, 1.0, base.restitution),
        hold_euler_deg=(hold[0], hold[1], hold[2]),
        opening=opening,
        source=source,
        note=str(entry.get("note", "")),
    )


_IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)


def _box_size(raw: Mapping[str, Any], what: str) -> tuple[float, ...]:
    """A box's (x, y, z) size in metres, each one an object could have."""
    size = _vector(raw.get("size"), "size")
    for value in size:
        if not _MIN_SIZE_M <= value <= _MAX_SIZE_M:
            raise _EntryError(f"{what} size {value} m is impossible")
    return size


def build_shape(
    shape: Mapping[str, Any], n_colors: int
) -> tuple[tuple[Primitive, ...], Opening | None]:
    kind = shape.get("type")
    if kind == "box":
        x, y, z = _box_size(shape, "box")
        return (Primitive("box", (x / 2, y / 2, z / 2), (0, 0, z / 2), _IDENTITY, 0),), None
    if kind == "sphere":
        r = _size(shape, "radius")
        return (Primitive("sphere", (r, r, r), (0, 0, r), _IDENTITY, 0),), None
    if kind == "cylinder":
        r, h = _size(shape, "radius"), _size(shape, "height")
        parts = [Primitive("cylinder", (r, r, h / 2), (0, 0, h / 2), _IDENTITY, 0)]
        lip = shape.get("lip")
        if lip is not None:
            parts += _lip(lip, r, h, 1 if n_colors > 1 else 0)
        return tuple(parts), None
    if kind == "container":
        return _container(shape)
    if kind == "compound":
        raw_parts = shape.get("parts")
        if not isinstance(raw_parts, list) or not raw_parts:
            raise _EntryError("compound needs a non-empty 'parts' list")
        parts = [_compound_part(p, n_colors) for p in raw_parts]
        return tuple(parts), None
    raise _EntryError(
        f"shape type {kind!r} is not one of box, cylinder, sphere, container, compound"
    )


def _compound_part(raw: object, n_colors: int) -> Primitive:
    if not isinstance(raw, dict):
        raise _EntryError("each compound part must be an object")
    position = _vector(raw.get("pos", [0, 0, 0]), "pos")
    euler = _vector(raw.get("euler", [0, 0, 0]), "euler")
    color = raw.get("color", 0)
    if not isinstance(color, int) or not 0 <= color < n_colors:
        raise _EntryError(f"part colour index {color!r} is not an index into colors")
    quat = euler_quat(*euler)
    pos = (position[0], position[1], position[2])
    kind = raw.get("type")
    if kind == "box":
        x, y, z = _box_size(raw, "part box")
        return Primitive("box", (x / 2, y / 2, z / 2), pos, quat, color)
    if kind == "cylinder":
        r, h = _size(raw, "radius"), _size(raw, "height")
        return Primitive("cylinder", (r, r, h / 2), pos, quat, color)
    if kind == "sphere":
        r = _size(raw, "radius")
        return Primitive("sphere", (r, r, r), pos, quat, color)
    raise _EntryError(f"part type {kind!r} is not one of box, cylinder, sphere")


def _ring(
    radius_bottom: float,
    radius_top: float,
    z0: float,
    z1: float,
    wall: float,
    segments: int,
    color: int,
) -> list[Primitive]:
    """A slanted ring wall of `segments` slabs, outer surface from radius_bottom to radius_top."""
    slope = math.atan2(radius_top - radius_bottom, z1 - z0)
    # A slanted slab's inner bottom edge dips below its centre line: start it that much higher
    # so that the vessel stands flat on its base.
    z0 += wall / 2 * abs(math.sin(slope))
    height = z1 - z0
    slant = math.hypot(height, radius_top - radius_bottom)
    mid_radius = (radius_top + radius_bottom) / 2 - wall / 2 * math.cos(slope)
    # Slabs slightly wider than the chord so that neighbours overlap: no gaps at the joints.
    half_width = mid_radius * math.tan(math.pi / segments) * 1.08 + wall / 2
    parts = []
    for index in range(segments):
        angle = 2 * math.pi * index / segments
        quat = quat_multiply(
            euler_quat(0, 0, math.degrees(angle)), euler_quat(0, math.degrees(slope), 0)
        )
        position = (mid_radius * math.cos(angle), mid_radius * math.sin(angle), (z0 + z1) / 2)
        parts.append(Primitive("box", (wall / 2, half_width, slant / 2), position, quat, color))
    return parts


def _lip(lip: object, radius: float, height: float, color: int) -> list[Primitive]:
    if not isinstance(lip, dict):
        raise _EntryError("lip must be an object {height, wall}")
    lip_height, wall = _size(lip, "height"), _size(lip, "wall")
    if wall >= radius:
        raise _EntryError(f"lip wall {wall} m is not thinner than the radius {radius} m")
    return _ring(radius, radius, height, height + lip_height, wall, 16, color)


def _container(shape: Mapping[str, Any]) -> tuple[tuple[Primitive, ...], Opening]:
    top = _size(shape, "top_radius")
    bottom_radius = _size(shape, "bottom_radius")
    height = _size(shape, "height")
    wall = _size(shape, "wall")
    floor = _size(shape, "bottom")
    segments = shape.get("segments", 16)
    if not isinstance(segments, int) or not 8 <= segments <= 64:
        raise _EntryError(f"segments must be an integer in [8, 64], got {segments!r}")
    if wall * 2 >= min(top, bottom_radius):
        raise _EntryError(
            f"wall {wall} m is impossible: the walls would fill the opening (radius {top} m)"
        )
    if floor >= height:
        raise _EntryError(f"bottom {floor} m is impossible: not below the rim ({height} m)")
    lift = 0.0
    parts: list[Primitive] = []
    stem = shape.get("stem")
    if stem is not None:
        if not isinstance(stem, dict):
            raise _EntryError("stem must be an object {height, radius, foot_radius}")
        lift = _size(stem, "height")
        stem_radius, foot = _size(stem, "radius"), _size(stem, "foot_radius")
        foot_thickness = 0.004
        parts.append(
            Primitive(
                "cylinder",
                (foot, foot, foot_thickness / 2),
                (0, 0, foot_thickness / 2),
                _IDENTITY,
                0,
            )
        )
        parts.append(
            Primitive(
                "cylinder", (stem_radius, stem_radius, lift / 2), (0, 0, lift / 2), _IDENTITY, 0
            )
        )
    parts.append(
        Primitive(
            "cylinder",
            (bottom_radius, bottom_radius, floor / 2),
            (0, 0, lift + floor / 2),
            _IDENTITY,
            0,
        )
    )
    parts += _ring(bottom_radius, top, lift, lift + height, wall, segments, 0)
    handle = shape.get("handle")
    if handle is not None:
        parts += _handle(handle, top, bottom_radius, lift + height)
    opening = Opening(inner_radius=top - wall, rim_z=lift + height, floor_z=lift + floor)
    return tuple(parts), opening


def _handle(handle: object, top: float, bottom: float, rim_z: float) -> list[Primitive]:
    if not isinstance(handle, dict):
        raise _EntryError("handle must be an object {reach, height, thickness}")
    reach, height, thick = (
        _size(handle, "reach"),
        _size(handle, "height"),
        _size(handle, "thickness"),
    )
    side = (top + bottom) / 2
    z = _number(handle, "z", 0.0, _MAX_SIZE_M, rim_z / 2)
    color = 0
    if height <= thick * 1.5:
        # A pan handle: one flat bar sticking out sideways.
        return [
            Primitive(
                "box", (reach / 2, thick / 2, height / 2), (top + reach / 2, 0, z), _IDENTITY, color
            )
        ]
    # A mug handle: a vertical grip and two arms joining it to the wall.
    grip_x = side + reach - thick / 2
    arm = (reach / 2, thick / 2, thick / 2)
    return [
        Primitive("box", (thick / 2, thick / 2, height / 2), (grip_x, 0, z), _IDENTITY, color),
        Primitive("box", arm, (side + reach / 2, 0, z + height / 2 - thick / 2), _IDENTITY, color),
        Primitive("box", arm, (side + reach / 2, 0, z - height / 2 + thick / 2), _IDENTITY, color),
    ]


def catalog_summary(catalog: Catalog) -> list[dict[str, Any]]:
    """One row per object: name, size (m), mass, material, container: for `inon sim catalog`."""
    rows = []
    for name in catalog.names:
        model = catalog.resolve(name)
        low, high = model.bounds()
        rows.append(
            {
                "name": name,
                "size_m": [round(h - lo, 4) for lo, h in zip(low, high, strict=True)],
                "mass_kg": model.mass,
                "material": model.material,
                "container": model.opening is not None,
                "source": model.source,
            }
        )
    return rows
