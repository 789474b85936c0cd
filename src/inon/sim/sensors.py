"""Depth-camera profiles: the D415 the survey camera is by default, and the D435, L515 and Azure
Kinect, each with its axial noise as its maker's data sheet gives it, its holes, its
quantisation and its colour stream.

The D415's model is `inon.sim.camera.Camera`'s own, unchanged (sigma = 0.002 z^2). The others
are `DepthProfile`s, applied to the ideal z-depth of the render:

  z_out = quantise(z + sigma(z) * N(0, 1) + bias(z) * smooth(u, v)),  sigma(z) = a + b z + c z^2

Stereo (D4xx): the RMS depth error of an active stereo camera is
  RMS(z) = z^2 * subpixel / (f_px * baseline)
(Intel, "Tuning depth cameras for best performance", with subpixel ~0.08 for a well-textured
scene; f_px = 0.5 * x_resolution / tan(HFOV / 2)). D435: baseline 50 mm, depth HFOV 87 deg;
at 848x480, f_px = 424 / tan(43.5 deg) = 447, so c = 0.08 / (447 * 0.050) = 0.0036 per m (3.6 mm
at 1 m; the data sheet's "< 2% at 2 m" bounds it). (D415 for comparison: baseline 55 mm, HFOV
65 deg, f_px = 1004 at 1280 wide: 0.0014 per m; the default camera's 0.002 is a little worse.)
Stereo cameras also lose depth where the right imager cannot see what the left (the depth
origin) sees: an IR shadow on the left side of every foreground edge, as wide as the disparity
step there, f_px * baseline * (1 / z_near - 1 / z_far) pixels.

Time of flight (L515, Azure Kinect): nearly constant noise, no stereo shadow; edge pixels mix
the foreground's and the background's return ("flying pixels") or are filtered out. L515
(Intel L515 data sheet): depth precision <= 2.5 mm (1 sigma) at 1 m to <= 15.5 mm at 9 m, taken
as linear, sigma = 0.9 mm + 1.6 mm per m; depth unit 0.25 mm; range from 0.25 m. Azure Kinect
(Azure Kinect DK hardware specification): systematic error < 11 mm + 0.1% of distance, random
error std <= 17 mm; both are bounds, not typical values, so the profile takes values well
within them (random 0.6 mm + 1.3 mm per m, a smooth systematic offset of 3 mm sigma, capped at
the bound); 1 mm depth unit; the WFOV unbinned mode's range (0.25 to 2.21 m; NFOV's starts at
0.5 m, beyond the survey camera's table).

The colour streams differ in noise, exposure and white balance; those figures are choices, not
data-sheet values.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from inon.sim.camera import Camera, CameraPose, SensorNoise, Shot, smooth_field
from inon.sim.errors import SimError

SensorKind = Literal["stereo", "tof"]
DEFAULT_SENSOR = "d415"


@dataclass(frozen=True)
class DepthProfile:
    """One depth camera's sensor model (see the module doc for the figures' sources)."""

    name: str
    kind: SensorKind
    sigma_m: float  # a of sigma(z) = a + b z + c z^2
    sigma_per_m: float  # b
    sigma_per_m2: float  # c
    bias_sigma_m: float  # the smooth (low-frequency) offset's size
    bias_max_m: float  # ... never beyond this (the data sheet's bound), plus bias_max_per_m * z
    bias_max_per_m: float
    baseline_m: float  # stereo: the IR shadow's baseline (0: no shadow)
    edge_threshold_m: float
    edge_hole_probability: float  # of a pixel at a depth discontinuity
    flying_pixel_probability: float  # tof: of an edge pixel kept, its depth a mix of both sides
    depth_unit_m: float
    min_z_m: float
    max_z_m: float
    color_sigma: float  # colour noise in 0..255 units
    exposure_jitter: float
    white_balance_sigma: float

    def sigma(self, z: np.ndarray) -> np.ndarray:
        """The axial noise's standard deviation (m) at z-depth `z` (m)."""
        return self.sigma_m + self.sigma_per_m * z + self.sigma_per_m2 * z * z

    def noise(self, base: SensorNoise) -> SensorNoise:
        """`base` with this camera's colour stream (pose and light jitter kept)."""
        return replace(
            base,
            color_sigma=self.color_sigma,
            exposure_jitter=self.exposure_jitter,
            white_balance_sigma=self.white_balance_sigma,
        )

    def depth(self, camera: Camera, shot: Shot, rng: np.random.Generator) -> np.ndarray:
        ideal = shot.depth.astype(np.float32)
        z = ideal + rng.standard_normal(ideal.shape, dtype=np.float32) * self.sigma(ideal)
        bias = smooth_field(rng, *ideal.shape) * self.bias_sigma_m
        cap = self.bias_max_m + self.bias_max_per_m * ideal
        z += np.clip(bias, -cap, cap).astype(np.float32)
        edges = depth_edges(ideal, self.edge_threshold_m)
        # (a coarser pixel makes the band physically wider: fewer of its pixels are lost)
        lost = self.edge_hole_probability * min(1.0, camera.pixel_scale)
        invalid = edges & (rng.random(z.shape, dtype=np.float32) < lost)
        if self.kind == "stereo" and self.baseline_m > 0:
            invalid |= stereo_shadow(ideal, camera.intrinsics[0] * self.baseline_m)
        if self.flying_pixel_probability > 0:
            low, high = _neighbourhood_range(ideal)
            flying = (
                edges
                & ~invalid
                & (rng.random(z.shape, dtype=np.float32) < self.flying_pixel_probability)
            )
            mix = rng.random(z.shape, dtype=np.float32)
            z[flying] = (low + mix * (high - low))[flying]
        if camera.noise.material_artifacts:
            invalid = camera.material_depth(z, invalid, shot, rng)
        invalid |= (z < self.min_z_m) | (z > self.max_z_m) | ~np.isfinite(z)
        z = np.round(z / self.depth_unit_m) * self.depth_unit_m
        z[invalid] = np.nan
        return z.astype(np.float32)


def depth_edges(depth: np.ndarray, threshold_m: float) -> np.ndarray:
    """Pixels beside a depth step larger than threshold_m * (1 + z), widened by one column."""
    jump = np.zeros(depth.shape, dtype=np.float32)
    across = np.abs(np.diff(depth, axis=1))
    down = np.abs(np.diff(depth, axis=0))
    jump[:, 1:] = np.maximum(jump[:, 1:], across)
    jump[:, :-1] = np.maximum(jump[:, :-1], across)
    jump[1:, :] = np.maximum(jump[1:, :], down)
    jump[:-1, :] = np.maximum(jump[:-1, :], down)
    edges = jump > threshold_m * (1 + depth)
    band = edges.copy()
    band[:, 1:] |= edges[:, :-1]
    band[:, :-1] |= edges[:, 1:]
    return band


def stereo_shadow(depth: np.ndarray, focal_baseline: float) -> np.ndarray:
    """Pixels of the left (reference) image that the right imager, `baseline` to the right,
    cannot see: some pixel to their right lands left of them in the right image (it is nearer
    and hides them). `focal_baseline`: f in pixels times the baseline in metres."""
    with np.errstate(divide="ignore", invalid="ignore"):
        disparity = np.where(np.isfinite(depth) & (depth > 0), focal_baseline / depth, 0.0)
    columns = np.arange(depth.shape[1], dtype=np.float64)[None, :]
    right = columns - disparity  # where each pixel lands in the right image
    # The smallest landing column of the pixels to the right of each pixel.
    after = np.minimum.accumulate(right[:, ::-1], axis=1)[:, ::-1]
    hidden = np.full(depth.shape, np.inf)
    hidden[:, :-1] = after[:, 1:]
    return hidden < right - 0.5


def _neighbourhood_range(depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest and largest depth of each pixel's 3x3 neighbourhood (edges repeated)."""
    padded = np.pad(depth, 1, mode="edge")
    height, width = depth.shape
    views = [padded[r : r + height, c : c + width] for r in range(3) for c in range(3)]
    return np.minimum.reduce(views), np.maximum.reduce(views)


# Edge threshold and hole probability as the D415's model (camera.SensorNoise) unless said.
PROFILES: dict[str, DepthProfile] = {
    "d435": DepthProfile(
        name="d435",
        kind="stereo",
        sigma_m=0.0,
        sigma_per_m=0.0,
        sigma_per_m2=0.08 / (447 * 0.050),  # subpixel / (f_px * baseline): 3.6 mm at 1 m
        bias_sigma_m=0.0012,  # the D415 model's wobbly plane at 0.45 m, larger with d435's c
        bias_max_m=0.02,
        bias_max_per_m=0.0,
        baseline_m=0.050,
        edge_threshold_m=0.012,
        edge_hole_probability=0.7,
        flying_pixel_probability=0.0,
        depth_unit_m=0.001,  # the D4xx default depth unit
        min_z_m=0.105,  # D435 min-Z at 848x480
        max_z_m=3.0,
        color_sigma=3.5,  # a rolling-shutter OV2740, noisier than the D415's
        exposure_jitter=0.15,
        white_balance_sigma=0.04,
    ),
    "l515": DepthProfile(
        name="l515",
        kind="tof",
        sigma_m=0.0009,  # <= 2.5 mm at 1 m, <= 15.5 mm at 9 m: 0.9 mm + 1.6 mm per m
        sigma_per_m=0.0016,
        sigma_per_m2=0.0,
        bias_sigma_m=0.0015,  # accuracy +/- 5 mm to 14 mm through 9 m
        bias_max_m=0.005,
        bias_max_per_m=0.001,
        baseline_m=0.0,
        edge_threshold_m=0.012,
        edge_hole_probability=0.35,  # the confidence filter drops some edge returns
        flying_pixel_probability=0.5,  # ... and keeps mixed ones
        depth_unit_m=0.00025,  # the L515 default depth unit
        min_z_m=0.25,
        max_z_m=9.0,
        color_sigma=2.0,
        exposure_jitter=0.1,
        white_balance_sigma=0.03,
    ),
    "azure_kinect": DepthProfile(
        name="azure_kinect",
        kind="tof",
        sigma_m=0.0006,  # within the sheet's random error std <= 17 mm
        sigma_per_m=0.0013,
        sigma_per_m2=0.0,
        bias_sigma_m=0.003,  # within systematic < 11 mm + 0.1% of distance
        bias_max_m=0.011,
        bias_max_per_m=0.001,
        baseline_m=0.0,
        edge_threshold_m=0.012,
        edge_hole_probability=0.45,  # invalidated edge pixels
        flying_pixel_probability=0.4,
        depth_unit_m=0.001,
        min_z_m=0.25,  # WFOV unbinned
        max_z_m=2.21,
        color_sigma=1.5,  # a 12 MP colour sensor, binned
        exposure_jitter=0.08,
        white_balance_sigma=0.02,
    ),
}
SENSORS = (DEFAULT_SENSOR, *PROFILES)


def sensor_profile(name: str) -> DepthProfile | None:
    """The profile called `name` (None for the D415: the camera's own model)."""
    if name == DEFAULT_SENSOR:
        return None
    if name not in PROFILES:
        raise SimError(f"unknown depth sensor {name!r}; expected one of {', '.join(SENSORS)}")
    return PROFILES[name]


def sensor_camera(
    name: str, width: int, height: int, noise: SensorNoise, survey: CameraPose
) -> Camera:
    """A survey camera with the depth sensor `name` (its colour stream too)."""
    profile = sensor_profile(name)
    if profile is None:
        return Camera(width, height, noise, survey)
    return Camera(width, height, profile.noise(noise), survey, sensor=profile)


def d415_sigma(z: np.ndarray, noise: SensorNoise | None = None) -> np.ndarray:
    """The default camera's axial noise sigma (m) at `z`: k z^2 (`SensorNoise`)."""
    k = (noise or SensorNoise()).depth_sigma_per_m2
    return k * np.asarray(z) ** 2
