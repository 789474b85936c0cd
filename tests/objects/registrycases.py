"""A registry of one bin and one block with geometry and one object without (shared by the
registry's catalog test and the simulator's)."""

from __future__ import annotations

from pathlib import Path

from inon.data import ObjectTable
from inon.objects import Geometry, ObjectRegistry

BIN = Geometry("container", (0.2, 0.16, 0.15), 0.4, opening=0.19)
BLOCK = Geometry("box", (0.04, 0.03, 0.02), 0.05, material="matte")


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
