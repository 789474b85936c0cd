"""The appearance domain: the table's colour and texture, the light's direction and strength,
and a jitter on every object's colours; wider at each level (1, 2, 3; 0 is today's look).

The texture is painted on the rendered table in the table's own coordinates (each pixel's
point on the table from its depth), so it stays on the table as the camera moves: wood grain,
tiles or speckle, its contrast drawn per trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from inon.objects.shapes import ObjectModel, Rgb
from inon.sim.camera import SEGMENT_TABLE, Camera, CameraPose, Lighting
from inon.sim.scene import TABLE_COLOR

TEXTURES = ("plain", "wood", "tiles", "speckle")
# Tables as labs have them: grey laminate (today's), white, black, wood, blue-grey, green.
TABLE_PALETTE: tuple[Rgb, ...] = (
    TABLE_COLOR,
    (0.86, 0.86, 0.84),
    (0.18, 0.18, 0.2),
    (0.55, 0.38, 0.24),
    (0.36, 0.45, 0.58),
    (0.42, 0.52, 0.4),
)


@dataclass(frozen=True)
class AppearanceLevel:
    table_spread: float  # each channel of the table's colour times 1 +/- this
    palette: bool  # the table's colour from TABLE_PALETTE (else today's; level 3: any colour)
    textures: tuple[str, ...]
    contrast: tuple[float, float]
    elevation_deg: tuple[float, float]  # the light's (today: 45 to 80)
    diffuse_spread: float  # the light's diffuse and ambient strength times 1 +/- this
    ambient_spread: float
    color_jitter: float  # each channel of each object colour times 1 +/- this


LEVELS = {
    1: AppearanceLevel(0.2, False, TEXTURES[:3], (0.0, 0.12), (35, 85), 0.2, 0.15, 0.08),
    2: AppearanceLevel(0.15, True, TEXTURES, (0.0, 0.25), (25, 85), 0.4, 0.3, 0.15),
    3: AppearanceLevel(0.0, False, TEXTURES[1:], (0.15, 0.45), (15, 85), 0.6, 0.5, 0.25),
}
_OBJECTS = 6  # O_G, O_T and up to four clutter objects: colour jitters drawn for each
_COLORS = 4  # colours per object drawn for (a catalog object has at most a few)


@dataclass(frozen=True)
class Appearance:
    """One trial's look."""

    table_color: Rgb
    texture: str
    scale_m: float
    contrast: float
    angle_rad: float
    phase: float
    elevation_deg: float
    diffuse_scale: float
    ambient_scale: float
    jitter: np.ndarray  # (_OBJECTS, _COLORS, 3) factors on the objects' colours

    def light(self, lighting: Lighting) -> Lighting:
        """`lighting` (as the camera drew it) at this elevation and strength (azimuth kept)."""
        x, y, _ = lighting.direction
        azimuth = math.atan2(y, x)
        elevation = math.radians(self.elevation_deg)
        direction = (
            math.cos(azimuth) * math.cos(elevation),
            math.sin(azimuth) * math.cos(elevation),
            math.sin(elevation),
        )
        return replace(
            lighting,
            direction=direction,
            diffuse=lighting.diffuse * self.diffuse_scale,
            ambient=lighting.ambient * self.ambient_scale,
        )

    def recolor(self, model: ObjectModel, index: int) -> ObjectModel:
        """Object `index` (0: O_G, 1: O_T, then the clutter) with its colours jittered."""
        colors = tuple(
            tuple(
                min(1.0, max(0.0, c * f))
                for c, f in zip(color, self.jitter[index, k % _COLORS], strict=True)
            )
            for k, color in enumerate(model.colors)
        )
        return replace(model, colors=colors)  # type: ignore[arg-type]

    def paint(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        segmentation: np.ndarray,
        camera: Camera,
        pose: CameraPose,
    ) -> np.ndarray:
        """The rendered colour with this texture on the table's pixels."""
        if self.texture == "plain" or self.contrast == 0:
            return rgb
        table = segmentation == SEGMENT_TABLE
        if not table.any():
            return rgb
        fx, fy, cx, cy = camera.intrinsics
        right, down, forward = camera.axes(pose)
        rows, cols = np.nonzero(table)
        z = depth[rows, cols]
        u, v = (cols - cx) / fx, (rows - cy) / fy
        x = pose.eye[0] + z * (forward[0] + right[0] * u + down[0] * v)
        y = pose.eye[1] + z * (forward[1] + right[1] * u + down[1] * v)
        a, b = math.cos(self.angle_rad), math.sin(self.angle_rad)
        along, across = (x * a + y * b) / self.scale_m, (y * a - x * b) / self.scale_m
        if self.texture == "wood":
            pattern = np.sin(
                2 * math.pi * (across + 0.3 * np.sin(2 * math.pi * along / 3) + self.phase)
            )
        elif self.texture == "tiles":
            pattern = np.sign(np.sin(math.pi * (along + self.phase)) * np.sin(math.pi * across))
        else:  # speckle: a value per small cell, from the cell's coordinates and the phase
            cells = (
                np.floor(along * 8).astype(np.int64) * 73856093
                ^ np.floor(across * 8).astype(np.int64) * 19349663
                ^ int(self.phase * 1e6)
            )
            pattern = (cells % 1000) / 500.0 - 1.0
        out = rgb.copy()
        out[rows, cols] *= (1 + self.contrast * pattern).astype(np.float32)[:, None]
        return np.clip(out, 0, 255)


def draw_appearance(rng: np.random.Generator, level: int) -> Appearance | None:
    """One trial's look at `level` (None at 0: today's). Every draw is made whatever the level."""
    unit = rng.random(11)
    jitter_unit = rng.random((_OBJECTS, _COLORS, 3))
    if level == 0:
        return None
    spec = LEVELS[level]
    if level == 3:
        table: Rgb = tuple(0.05 + 0.9 * unit[0:3])  # type: ignore[assignment]
    else:
        base = TABLE_PALETTE[int(unit[3] * len(TABLE_PALETTE))] if spec.palette else TABLE_COLOR
        table = tuple(  # type: ignore[assignment]
            min(1.0, c * (1 + spec.table_spread * (2 * f - 1)))
            for c, f in zip(base, unit[0:3], strict=True)
        )
    low, high = spec.contrast
    return Appearance(
        table_color=table,
        texture=spec.textures[int(unit[4] * len(spec.textures))],
        scale_m=0.04 + 0.1 * float(unit[5]),
        contrast=low + (high - low) * float(unit[6]),
        angle_rad=math.pi * float(unit[7]),
        phase=float(unit[8]),
        elevation_deg=spec.elevation_deg[0]
        + (spec.elevation_deg[1] - spec.elevation_deg[0]) * float(unit[9]),
        diffuse_scale=1 + spec.diffuse_spread * (2 * float(unit[10]) - 1),
        ambient_scale=1 + spec.ambient_spread * (2 * float(unit[2]) - 1),
        jitter=1 + spec.color_jitter * (2 * jitter_unit - 1),
    )
