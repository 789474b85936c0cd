"""Camera set-ups of a simulated set: survey poses (named or an eye X,Y,Z) crossed with
factors on the sensor noise, as the CLI's --survey and --noise-scale give them."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from inon.objects.shapes import Vec3
from inon.sim.camera import DEFAULT_SURVEY, SURVEY_POSES, CameraPose, SensorNoise
from inon.sim.errors import SimError

# The magnitudes of SensorNoise that a domain's noise_scale multiplies (the switches and the
# edge threshold, a geometric fact about where holes appear, stay as they are).
_SCALED_NOISE = (
    "depth_sigma_per_m2",
    "depth_offset_sigma_per_m2",
    "color_sigma",
    "exposure_jitter",
    "white_balance_sigma",
    "pose_jitter_m",
    "pose_jitter_deg",
    "rescan_jitter_m",
)


def scaled_noise(noise: SensorNoise, factor: float) -> SensorNoise:
    """The sensor with every noise magnitude times `factor` (hole probability capped at 1)."""
    if not math.isfinite(factor) or factor < 0:
        raise SimError(f"a noise scale must be a finite number >= 0, got {factor}")
    if factor == 1.0:
        return noise
    changes = {name: getattr(noise, name) * factor for name in _SCALED_NOISE}
    changes["edge_hole_probability"] = min(1.0, noise.edge_hole_probability * factor)
    return replace(noise, **changes)


MIN_EYE_DISTANCE_M = 0.1  # an eye closer to the point it looks at sees no scene
MIN_EYE_OFFSET_M = 0.01  # straight above the point, the camera's up vector is undefined


def check_eye(eye: Sequence[float], look_at: Vec3) -> Vec3:
    """`eye` as a survey camera position looking at `look_at`, or SimError saying why not:
    three finite numbers (m), above the point, 0.1 m from it at least, not straight above."""
    values = tuple(float(v) for v in eye)
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise SimError(f"a camera eye is three finite numbers x,y,z (m), got {tuple(eye)}")
    offset = np.array(values) - np.array(look_at)
    if offset[2] <= 0:
        raise SimError(
            f"camera eye {values} is not above the point it looks at {look_at}: it must look down"
        )
    if float(np.linalg.norm(offset)) < MIN_EYE_DISTANCE_M:
        raise SimError(
            f"camera eye {values} is within {MIN_EYE_DISTANCE_M} m of the point it looks at"
        )
    if float(np.linalg.norm(offset[:2])) < MIN_EYE_OFFSET_M:
        raise SimError(
            f"camera eye {values} is straight above the point it looks at; move it "
            f"{MIN_EYE_OFFSET_M} m or more sideways"
        )
    return values  # type: ignore[return-value]


def parse_survey(text: str) -> str | Vec3:
    """A survey pose as the CLI's --survey gives it: a name of SURVEY_POSES ('overhead',
    'side') or an eye X,Y,Z in metres (looking at the overhead pose's point), checked."""
    name = text.strip()
    if name in SURVEY_POSES:
        return name
    parts = name.split(",")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        values = []
    if len(parts) != 3 or len(values) != 3:
        raise SimError(
            f"--survey must be one of {', '.join(SURVEY_POSES)} or an eye X,Y,Z in metres, "
            f"got {text!r}"
        )
    return check_eye(values, SURVEY_POSES[DEFAULT_SURVEY].look_at)


def survey_domains(
    surveys: Sequence[str | Vec3], noise_scales: Sequence[float] = ()
) -> tuple[str, tuple[SimDomain, ...]]:
    """The `SimConfig.survey` and `SimConfig.domains` of the CLI's --survey (each a pose:
    `parse_survey`) and --noise-scale options: one named pose and no scale is that pose, as
    the default set is made; otherwise each pose crossed with each scale is a domain."""
    if not noise_scales and len(surveys) <= 1 and all(isinstance(s, str) for s in surveys):
        return (str(surveys[0]) if surveys else DEFAULT_SURVEY), ()
    domains: list[SimDomain] = []
    for survey in surveys or [DEFAULT_SURVEY]:
        for scale in noise_scales or [1.0]:
            if survey == DEFAULT_SURVEY:
                domains.append(SimDomain(None, scale))
            elif isinstance(survey, str):
                pose = SURVEY_POSES[survey]
                domains.append(SimDomain(pose.eye, scale, look_at=pose.look_at))
            else:
                domains.append(SimDomain(survey, scale))
    return DEFAULT_SURVEY, tuple(domains)


@dataclass(frozen=True)
class SimDomain:
    """One camera set-up: where the survey camera's eye is (None: the run's survey pose,
    `SimConfig.survey`), the point it looks at (None: the run's survey pose's) and a factor
    on every sensor-noise magnitude (1: the default sensor). Made from the CLI's --survey
    and --noise-scale by `survey_domains`."""

    eye: Vec3 | None = None
    noise_scale: float = 1.0
    look_at: Vec3 | None = None

    def __post_init__(self) -> None:
        if self.look_at is not None and (
            len(self.look_at) != 3 or not all(math.isfinite(v) for v in self.look_at)
        ):
            raise SimError(f"a look-at point is three finite numbers (m), got {self.look_at}")
        if self.look_at is not None and self.eye is None:
            raise SimError("a camera domain with a look-at point needs an eye")
        if self.eye is not None:
            check_eye(self.eye, self.look_at or SURVEY_POSES[DEFAULT_SURVEY].look_at)
        scaled_noise(SensorNoise(), self.noise_scale)  # refuses a bad scale

    @property
    def name(self) -> str:
        eye = "survey" if self.eye is None else ",".join(f"{v:g}" for v in self.eye)
        look = "" if self.look_at is None else ";look=" + ",".join(f"{v:g}" for v in self.look_at)
        return f"eye={eye}{look};noise={self.noise_scale:g}"

    def pose(self, survey: CameraPose) -> CameraPose:
        """The survey pose of this domain in a run whose survey pose is `survey`."""
        if self.eye is None:
            return survey
        return CameraPose(self.eye, self.look_at or survey.look_at)
