"""A registered object's geometry: what the simulator needs to build it, checked to be a
plausible tabletop object, and its entry in the simulator's catalog."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from inon.objects.errors import RegistryError

Shape = Literal["box", "cylinder", "sphere", "container"]
SHAPES: tuple[str, ...] = ("box", "cylinder", "sphere", "container")
MATERIALS: tuple[str, ...] = ("matte", "plastic", "glossy", "metal", "transparent")
_MIN_SIZE_M, _MAX_SIZE_M = 0.002, 1.5  # a tabletop object; beyond is a unit mistake
_MIN_MASS_KG, _MAX_MASS_KG = 0.001, 25.0


@dataclass(frozen=True)
class Geometry:
    """What the simulator needs to build the object (sizes in metres, mass in kg).

    size: box: x, y, z; cylinder and sphere: diameter, diameter, height; container (a hollow
    vessel): outer diameter at the rim, at the bottom, and height. opening: a container's
    inner diameter at the rim (the walls are half the difference to the rim's)."""

    shape: Shape
    size: tuple[float, float, float]
    mass: float
    opening: float | None = None
    material: str = "plastic"
    color: tuple[float, float, float] = (0.6, 0.6, 0.6)

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise RegistryError(f"shape {self.shape!r} is not one of {', '.join(SHAPES)}")
        if len(self.size) != 3:
            raise RegistryError(f"size needs three numbers (metres), got {list(self.size)}")
        for value in self.size:
            if not (math.isfinite(value) and _MIN_SIZE_M <= value <= _MAX_SIZE_M):
                raise RegistryError(
                    f"size {value} m is implausible for a tabletop object (must be in "
                    f"[{_MIN_SIZE_M}, {_MAX_SIZE_M}] m; sizes are in metres)"
                )
        if not (math.isfinite(self.mass) and _MIN_MASS_KG <= self.mass <= _MAX_MASS_KG):
            raise RegistryError(
                f"mass {self.mass} kg is implausible (must be in [{_MIN_MASS_KG}, "
                f"{_MAX_MASS_KG}] kg)"
            )
        if self.material not in MATERIALS:
            raise RegistryError(f"material {self.material!r} is not one of {', '.join(MATERIALS)}")
        if len(self.color) != 3 or not all(0 <= c <= 1 for c in self.color):
            raise RegistryError(f"colour must be three numbers in [0, 1], got {list(self.color)}")
        if self.shape == "container":
            if self.opening is None:
                raise RegistryError("a container needs --opening (inner diameter at the rim, m)")
            top, bottom, height = self.size
            if not _MIN_SIZE_M <= self.opening < top:
                raise RegistryError(
                    f"opening {self.opening} m must be smaller than the rim's outer diameter "
                    f"{top} m"
                )
            wall = (top - self.opening) / 2
            if 2 * wall >= min(top, bottom) / 2 or height <= 0.004:
                raise RegistryError(
                    f"a container of rim {top} m, bottom {bottom} m and opening "
                    f"{self.opening} m has walls too thick to hold anything"
                )
        elif self.opening is not None:
            raise RegistryError(f"only a container has an opening (shape is {self.shape})")

    def catalog_entry(self, name: str) -> dict[str, Any]:
        """This object as an `inon.objects.catalog` entry."""
        x, y, z = self.size
        shape: dict[str, Any]
        if self.shape == "box":
            shape = {"type": "box", "size": [x, y, z]}
        elif self.shape == "cylinder":
            shape = {"type": "cylinder", "radius": max(x, y) / 2, "height": z}
        elif self.shape == "sphere":
            shape = {"type": "sphere", "radius": max(x, y, z) / 2}
        else:
            assert self.opening is not None
            wall = (x - self.opening) / 2
            shape = {
                "type": "container",
                "top_radius": x / 2,
                "bottom_radius": y / 2,
                "height": z,
                "wall": wall,
                "bottom": min(max(wall, 0.003), z / 4),
            }
        return {
            "name": name,
            "shape": shape,
            "mass": self.mass,
            "colors": [list(self.color)],
            "material": self.material,
            "source": "registered with `inon objects add` (the user's measurements)",
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "shape": self.shape,
            "size": list(self.size),
            "mass": self.mass,
            "opening": self.opening,
            "material": self.material,
            "color": list(self.color),
        }

    @classmethod
    def from_json(cls, raw: Any) -> Geometry:
        if not isinstance(raw, dict):
            raise RegistryError(f"geometry must be an object, got {raw!r}")
        try:
            return cls(
                shape=raw["shape"],
                size=tuple(float(v) for v in raw["size"]),  # type: ignore[arg-type]
                mass=float(raw["mass"]),
                opening=None if raw.get("opening") is None else float(raw["opening"]),
                material=str(raw.get("material", "plastic")),
                color=tuple(float(v) for v in raw.get("color", (0.6, 0.6, 0.6))),  # type: ignore[arg-type]
            )
        except (KeyError, TypeError, ValueError) as error:
            raise RegistryError(f"malformed geometry: {error!r}") from error
