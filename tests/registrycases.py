"""A registry of one bin and one block with geometry and one object without (shared by the
registry's catalog test and the simulator's)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from inon.objects import Geometry, ObjectRegistry, ObjectTable

BIN = Geometry("container", (0.2, 0.16, 0.15), 0.4, opening=0.19)
BLOCK = Geometry("box", (0.04, 0.03, 0.02), 0.05, material="matte")
# A bin wide enough, and a block small enough, that a drop above its middle lands in it.
WIDE_BIN = Geometry("container", (0.24, 0.2, 0.12), 0.5, opening=0.22)
SMALL_BLOCK = Geometry("box", (0.03, 0.03, 0.03), 0.02, material="matte")


def register_bin_block_and_shapeless(
    registry: ObjectRegistry,
    objects: ObjectTable,
    photo: Path,
    *,
    shapeless: str,
    bin_geometry: Geometry = BIN,
    block_geometry: Geometry = BLOCK,
) -> None:
    """Register "lab_bin" (a container), "widget" and `shapeless` (no geometry) from `photo`."""
    entries = (
        ("lab_bin", "wide grey bin", bin_geometry),
        ("widget", "small wooden block", block_geometry),
        (shapeless, "a thing", None),
    )
    for name, description, geometry in entries:
        registry.add(
            name,
            photos=[photo],
            descriptions=[description],
            paper=objects,
            container=name == "lab_bin",
            geometry=geometry,
        )


def simulable_registry(
    tmp_path: Path, objects: ObjectTable, *, shapeless: str = "flat_thing"
) -> tuple[ObjectRegistry, Path]:
    """A new registry under `tmp_path` holding WIDE_BIN as "lab_bin", SMALL_BLOCK as "widget"
    and `shapeless` (no geometry), all from one grey photo; returns it and the photo."""
    registry = ObjectRegistry.open(tmp_path / "registry", create=True)
    photo = tmp_path / "p.png"
    Image.fromarray(np.full((32, 32, 3), 120, np.uint8)).save(photo)
    register_bin_block_and_shapeless(
        registry,
        objects,
        photo,
        bin_geometry=WIDE_BIN,
        block_geometry=SMALL_BLOCK,
        shapeless=shapeless,
    )
    return registry, photo
