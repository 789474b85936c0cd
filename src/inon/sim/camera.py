"""The wrist camera: a RealSense D415 at the survey pose, rendered on the CPU (TinyRenderer).

Colour, metric depth (the depth buffer linearised to z-depth along the optical axis, as the
D415 reports it) and a segmentation mask, then a sensor model: depth noise growing with the
square of distance, holes at depth discontinuities, dropouts and false returns on metal and
transparent surfaces, blown-out specular highlights, colour noise, exposure and white-balance
jitter, light jitter, and a camera pose that differs a little between trials.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from inon.objects.shapes import MATERIALS, Vec3
from inon.sim._pybullet import pybullet
from inon.sim.scene import TABLE_COLOR, DropScene

WIDTH = 640
HEIGHT = 480
# A D415's colour stream at 640x480 (typical factory calibration: ~69 x 42 degree field).
D415_INTRINSICS = (615.0, 615.0, 319.5, 239.5)
NEAR_M = 0.05
FAR_M = 4.0
D415_MIN_Z_M = 0.16  # closer than this the stereo matcher returns nothing
D415_MAX_Z_M = 3.0

# Survey pose: the fixed pose the arm moves the wrist camera to before and after the drop.
# Above and a little in front of the target, looking down at it at ~70 degrees from about
# 0.45 m: steep enough to see into a container's mouth (from the earlier ~47 degree pose,
# (0, -0.34, 0.40), a cup's walls hid a third of what lay inside and all of a handful of
# marbles; `inon sim visibility` measures it), not straight down, where a glossy table or
# ceramic reflects the D415's projector back and its stereo matcher returns holes.
SURVEY_EYE: Vec3 = (0.0, -0.16, 0.44)
SURVEY_LOOK_AT: Vec3 = (0.0, 0.0, 0.03)
SIDE_SURVEY_EYE: Vec3 = (0.0, -0.34, 0.40)  # the earlier, oblique survey pose
SIDE_SURVEY_LOOK_AT: Vec3 = (0.0, 0.0, 0.04)

SEGMENT_BACKGROUND = 0
SEGMENT_TABLE = 1
SEGMENT_TARGET = 2
SEGMENT_GRASPED = 3
SEGMENT_CLUTTER = 4  # the first other object on the table; the next ones 5, 6, 7
_ROLE_SEGMENT = {
    "table": SEGMENT_TABLE,
    "target": SEGMENT_TARGET,
    "grasped": SEGMENT_GRASPED,
    **{f"clutter{n}": SEGMENT_CLUTTER + n - 1 for n in range(1, 5)},
}


@dataclass(frozen=True)
class SensorNoise:
    """RealSense-like imperfections; `SensorNoise.none()` gives the ideal sensor."""

    depth_sigma_per_m2: float = 0.002  # sigma = k z^2: ~0.5 mm at 0.5 m, 8 mm at 2 m
    depth_offset_sigma_per_m2: float = 0.001  # low-frequency (wobbly plane) part
    edge_threshold_m: float = 0.012
    edge_hole_probability: float = 0.7
    material_artifacts: bool = True
    color_sigma: float = 2.5  # in 0..255 units
    exposure_jitter: float = 0.12  # gain in [1 - j, 1 + j]
    white_balance_sigma: float = 0.03
    light_jitter: bool = True
    pose_jitter_m: float = 0.005  # between trials (the arm returns to the survey pose)
    pose_jitter_deg: float = 0.8
    rescan_jitter_m: float = 0.0015  # between the pre and the post scan of one trial

    @classmethod
    def none(cls) -> SensorNoise:
        return cls(0.0, 0.0, math.inf, 0.0, False, 0.0, 0.0, 0.0, False, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class CameraPose:
    eye: Vec3
    look_at: Vec3


SURVEY_POSES = {
    "overhead": CameraPose(SURVEY_EYE, SURVEY_LOOK_AT),
    "side": CameraPose(SIDE_SURVEY_EYE, SIDE_SURVEY_LOOK_AT),
}
DEFAULT_SURVEY = "overhead"


@dataclass(frozen=True)
class Lighting:
    direction: Vec3
    ambient: float
    diffuse: float
    specular: float
    exposure: float
    white_balance: Vec3


@dataclass(frozen=True)
class Frame:
    rgb: np.ndarray  # HxWx3 uint8
    depth: np.ndarray  # HxW float32 metres, NaN invalid
    segmentation: np.ndarray  # HxW uint8: SEGMENT_* codes


@dataclass(frozen=True)
class Shot:
    """A rendered frame before the sensor models, and the scene and camera pose it shows."""

    rgb: np.ndarray  # HxWx3 float32: the ideal colour
    depth: np.ndarray  # HxW metres: the ideal z-depth
    segmentation: np.ndarray  # HxW uint8: SEGMENT_* codes
    scene: DropScene
    pose: CameraPose


class DepthModel(Protocol):
    """A depth camera's sensor model: ideal z-depth in, the sensor's depth (NaN holes) out."""

    def depth(self, camera: Camera, shot: Shot, rng: np.random.Generator) -> np.ndarray: ...


# Changes a rendered frame's ideal colour: (rgb, depth, segmentation, camera, pose) -> rgb.
Paint = Callable[[np.ndarray, np.ndarray, np.ndarray, "Camera", CameraPose], np.ndarray]


def _normalize(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def smooth_field(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """A slowly varying field of unit size: a 4x5 grid of normal draws, bilinearly upsampled."""
    coarse = rng.normal(0.0, 1.0, (4, 5))
    rows = np.linspace(0, 3, height)
    cols = np.linspace(0, 4, width)
    r0 = np.minimum(rows.astype(int), 2)
    c0 = np.minimum(cols.astype(int), 3)
    fr = (rows - r0)[:, None]
    fc = (cols - c0)[None, :]
    top, bottom = coarse[r0], coarse[r0 + 1]
    return (
        (1 - fr) * (1 - fc) * top[:, c0]
        + fr * (1 - fc) * bottom[:, c0]
        + (1 - fr) * fc * top[:, c0 + 1]
        + fr * fc * bottom[:, c0 + 1]
    )


class Camera:
    """Renders frames of a DropScene at `width` x `height` (intrinsics scaled from 640x480).

    The sensor model is written for the D415's 640x480 pixels; at another size, what has a
    size in pixels keeps its physical size: the dropout blobs scale with the image, and the
    edge-hole probability with the pixel width (the hole band is whole pixels wide).
    """

    def __init__(
        self,
        width: int = WIDTH,
        height: int = HEIGHT,
        noise: SensorNoise | None = None,
        survey: CameraPose | None = None,
        sensor: DepthModel | None = None,
    ) -> None:
        """`sensor`: another depth camera's model (`inon.sim.sensors`); None: the D415's."""
        if width < 8 or height < 8 or width * HEIGHT != height * WIDTH:
            raise ValueError(f"camera size {width}x{height} must be 4:3 and at least 8x8")
        self.width = width
        self.height = height
        scale = width / WIDTH
        self.pixel_scale = scale  # this camera's pixels per D415 pixel (0.5 at 320x240)
        fx, fy, cx, cy = D415_INTRINSICS
        self.intrinsics = (
            fx * scale,
            fy * scale,
            (cx + 0.5) * scale - 0.5,
            (cy + 0.5) * scale - 0.5,
        )
        self.noise = noise if noise is not None else SensorNoise()
        self.survey = survey if survey is not None else SURVEY_POSES[DEFAULT_SURVEY]
        self.sensor = sensor
        self._projection = self._projection_matrix()

    def _projection_matrix(self) -> list[float]:
        fx, fy, cx, cy = self.intrinsics
        w, h, n, f = self.width, self.height, NEAR_M, FAR_M
        # OpenGL projection from pinhole intrinsics. TinyRenderer samples pixel u at window
        # x = u and flips rows (row v is window y = h - 1 - v): hence cx and cy + 1 here, so
        # that pixel (u, v) sees exactly the ray of (u, v) under (fx, fy, cx, cy).
        matrix = np.array(
            [
                [2 * fx / w, 0, 1 - 2 * cx / w, 0],
                [0, 2 * fy / h, 2 * (cy + 1) / h - 1, 0],
                [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)],
                [0, 0, -1, 0],
            ]
        )
        return [float(v) for v in matrix.T.flatten()]  # pybullet wants column-major

    def survey_pose(
        self,
        rng: np.random.Generator,
        jitter_m: float | None = None,
        base: CameraPose | None = None,
    ) -> CameraPose:
        """The survey pose (`self.survey` unless `base`), perturbed: position by jitter_m,
        aim by pose_jitter_deg."""
        base = base or self.survey
        jitter = self.noise.pose_jitter_m if jitter_m is None else jitter_m
        eye = np.array(base.eye) + rng.normal(0.0, jitter, 3)
        distance = float(np.linalg.norm(np.array(base.look_at) - np.array(base.eye)))
        aim_shift = distance * math.tan(math.radians(self.noise.pose_jitter_deg))
        if self.noise.pose_jitter_m > 0:
            aim_shift *= jitter / self.noise.pose_jitter_m  # a re-scan wobbles less
        look = np.array(base.look_at) + rng.normal(0.0, aim_shift, 3)
        return CameraPose(tuple(eye.tolist()), tuple(look.tolist()))  # type: ignore[arg-type]

    def lighting(self, rng: np.random.Generator) -> Lighting:
        if not self.noise.light_jitter:
            return Lighting((0.3, -0.5, 1.0), 0.6, 0.45, 0.1, 1.0, (1.0, 1.0, 1.0))
        azimuth = rng.uniform(0, 2 * math.pi)
        elevation = rng.uniform(math.radians(45), math.radians(80))
        direction = (
            math.cos(azimuth) * math.cos(elevation),
            math.sin(azimuth) * math.cos(elevation),
            math.sin(elevation),
        )
        j = self.noise.exposure_jitter
        balance = 1.0 + rng.normal(0.0, self.noise.white_balance_sigma, 3)
        return Lighting(
            direction,
            float(rng.uniform(0.5, 0.7)),
            float(rng.uniform(0.35, 0.55)),
            float(rng.uniform(0.05, 0.2)),
            float(rng.uniform(1 - j, 1 + j)),
            tuple(balance.tolist()),
        )  # type: ignore[arg-type]

    def axes(self, pose: CameraPose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Right, down and forward unit vectors (OpenCV camera axes) in the world."""
        forward = _normalize(np.array(pose.look_at) - np.array(pose.eye))
        right = _normalize(np.cross(forward, [0.0, 0.0, 1.0]))
        down = np.cross(forward, right)
        return right, down, forward

    def plane_depth(self, pose: CameraPose, plane_z: float = 0.0) -> np.ndarray:
        """z-depth of the horizontal plane z = plane_z for every pixel (inf where not seen)."""
        fx, fy, cx, cy = self.intrinsics
        right, down, forward = self.axes(pose)
        u = (np.arange(self.width) - cx) / fx
        v = (np.arange(self.height) - cy) / fy
        ray_z = forward[2] + right[2] * u[None, :] + down[2] * v[:, None]
        with np.errstate(divide="ignore"):
            depth = (plane_z - pose.eye[2]) / ray_z
        return np.where(depth > 0, depth, np.inf)

    def render(
        self, scene: DropScene, pose: CameraPose, lighting: Lighting
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ideal colour (float 0..255), z-depth (metres) and segmentation of the scene."""
        view = pybullet.computeViewMatrix(
            list(pose.eye), list(pose.look_at), [0, 0, 1], physicsClientId=scene.client
        )
        _, _, rgba, depth_buffer, body_ids = pybullet.getCameraImage(
            self.width,
            self.height,
            view,
            self._projection,
            renderer=pybullet.ER_TINY_RENDERER,
            shadow=1,
            lightDirection=list(lighting.direction),
            lightColor=[1, 1, 1],
            lightAmbientCoeff=lighting.ambient,
            lightDiffuseCoeff=lighting.diffuse,
            lightSpecularCoeff=lighting.specular,
            physicsClientId=scene.client,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[..., :3]
        buffer = np.asarray(depth_buffer, dtype=np.float64).reshape(self.height, self.width)
        # Undo the perspective division: buffer value -> distance along the optical axis.
        depth = FAR_M * NEAR_M / (FAR_M - (FAR_M - NEAR_M) * buffer)
        ids = np.asarray(body_ids, dtype=np.int64).reshape(self.height, self.width)
        segmentation = np.zeros(ids.shape, dtype=np.uint8)
        for body, role in scene.segment_roles.items():
            segmentation[ids == body] = _ROLE_SEGMENT[role]
        return rgb.astype(np.float32), depth, segmentation

    def capture(
        self,
        scene: DropScene,
        pose: CameraPose,
        lighting: Lighting,
        rng: np.random.Generator,
        paint: Paint | None = None,
    ) -> Frame:
        """Render and pass the frame through the sensor model; `paint` changes the ideal
        colour first (a table's texture)."""
        rgb, depth, segmentation = self.render(scene, pose, lighting)
        if paint is not None:
            rgb = paint(rgb, depth, segmentation, self, pose)
        shot = Shot(rgb, depth, segmentation, scene, pose)
        if self.sensor is None:
            depth_out = self._depth_sensor(shot, rng)
        else:
            depth_out = self.sensor.depth(self, shot, rng)
        rgb_out = self._color_sensor(rgb, segmentation, scene, lighting, rng)
        return Frame(rgb_out, depth_out, segmentation)

    # --- the sensor model
    def _materials(self, scene: DropScene) -> dict[int, str]:
        codes = {}
        for role, handle in scene.bodies.items():
            codes[_ROLE_SEGMENT[role]] = handle.model.material
        return codes

    def _blotches(self, rng: np.random.Generator, probability: float) -> np.ndarray:
        """A mask covering about `probability` of the image in blobs ~8 D415 pixels wide (not
        salt)."""
        block = max(1, round(8 * self.pixel_scale))
        coarse = rng.random((self.height // block + 2, self.width // block + 2), dtype=np.float32)
        fine = np.repeat(np.repeat(coarse, block, axis=0), block, axis=1)
        fine = fine[: self.height, : self.width]
        fine = 0.6 * fine + 0.4 * rng.random((self.height, self.width), dtype=np.float32)
        return fine < probability

    def material_depth(
        self, z: np.ndarray, invalid: np.ndarray, shot: Shot, rng: np.random.Generator
    ) -> np.ndarray:
        """What metal and clear surfaces do to depth: holes (dropouts, saturated highlights)
        and wrong returns (the table seen through a clear object, or a specular bounce); `z`
        is changed in place, the invalid mask returned."""
        brightness = shot.rgb.mean(axis=2)
        behind = self.plane_depth(shot.pose)
        for code, material_name in self._materials(shot.scene).items():
            material = MATERIALS[material_name]
            mask = shot.segmentation == code
            if not mask.any():
                continue
            if material.depth_dropout > 0:
                invalid |= mask & self._blotches(rng, material.depth_dropout)
            if material.specular >= 0.8:
                invalid |= mask & (brightness > 235)  # saturated highlight: no pattern
            if material.false_depth > 0:
                wrong = mask & self._blotches(rng, material.false_depth) & ~invalid
                if material.see_through:
                    z[wrong] = behind[wrong]  # the table seen through the object
                else:
                    z[wrong] += rng.uniform(-0.05, 0.05, int(wrong.sum()))
        return invalid

    def _depth_sensor(self, shot: Shot, rng: np.random.Generator) -> np.ndarray:
        noise = self.noise
        # float32 throughout: this runs on every frame
        depth: np.ndarray = shot.depth.astype(np.float32)
        z = depth.copy()
        if noise.depth_sigma_per_m2 > 0:
            z += (
                rng.standard_normal(z.shape, dtype=np.float32)
                * np.float32(noise.depth_sigma_per_m2)
                * depth
                * depth
            )
        if noise.depth_offset_sigma_per_m2 > 0:
            # the slowly varying calibration error
            smooth = smooth_field(rng, self.height, self.width)
            z += smooth * noise.depth_offset_sigma_per_m2 * depth * depth
        invalid = np.zeros(z.shape, dtype=bool)
        if noise.edge_hole_probability > 0:
            jump = np.zeros(z.shape, dtype=np.float32)
            jump[:, 1:] = np.maximum(jump[:, 1:], np.abs(np.diff(depth, axis=1)))
            jump[:, :-1] = np.maximum(jump[:, :-1], np.abs(np.diff(depth, axis=1)))
            jump[1:, :] = np.maximum(jump[1:, :], np.abs(np.diff(depth, axis=0)))
            jump[:-1, :] = np.maximum(jump[:-1, :], np.abs(np.diff(depth, axis=0)))
            edges = jump > noise.edge_threshold_m * (1 + depth)
            # The stereo matcher loses a band a pixel or two wide along each discontinuity.
            band = edges.copy()
            band[:, 1:] |= edges[:, :-1]
            band[:, :-1] |= edges[:, 1:]
            # (a coarser pixel makes the band physically wider: fewer of its pixels are lost)
            lost = noise.edge_hole_probability * min(1.0, self.pixel_scale)
            invalid |= band & (rng.random(z.shape, dtype=np.float32) < lost)
        if noise.material_artifacts:
            invalid = self.material_depth(z, invalid, shot, rng)
        invalid |= (z < D415_MIN_Z_M) | (z > D415_MAX_Z_M) | ~np.isfinite(z)
        z = np.round(z * 1000) / 1000  # 16UC1 millimetres
        z[invalid] = np.nan
        return z.astype(np.float32)

    def _color_sensor(
        self,
        rgb: np.ndarray,
        segmentation: np.ndarray,
        scene: DropScene,
        lighting: Lighting,
        rng: np.random.Generator,
    ) -> np.ndarray:
        noise = self.noise
        out = rgb
        if noise.material_artifacts:
            table = segmentation == SEGMENT_TABLE
            behind = (
                rgb[table].mean(axis=0)
                if table.any()
                else np.array(TABLE_COLOR, dtype=np.float32) * 255 * 0.8
            )
            for code, material_name in self._materials(scene).items():
                if MATERIALS[material_name].see_through:
                    mask = segmentation == code
                    out[mask] = 0.45 * out[mask] + 0.55 * behind  # mostly see the table
        out = out * (
            np.float32(lighting.exposure) * np.array(lighting.white_balance, dtype=np.float32)
        )
        if noise.color_sigma > 0:
            out = out + rng.standard_normal(out.shape, dtype=np.float32) * np.float32(
                noise.color_sigma
            )
        return np.clip(np.round(out), 0, 255).astype(np.uint8)
