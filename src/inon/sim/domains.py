"""Domains: named, combinable settings of the simulated world beyond today's one (one object on
a plain table, one survey pose, one sensor, flat colours, the arm over the target's middle).

Each axis has levels; level 0 (and the D415) is today's world exactly. A set is made with a
`Domains` (each axis a set of allowed values); each trial draws its values from it, and then
whatever the values need, from its own seed alone (`domain_seed`), one stream per axis: the
same seed and domains give the same trial bit for bit, and an axis's draws never depend on
another axis's level. Axes:

- clutter: 0 to 4 other catalog objects on the table around O_T (never O_G or O_T): the first
  touching it, the second and third within 5 cm of it, the fourth 5 to 12 cm away.
- camera: the survey pose moved and turned (eye up to 2 / 4 / 6 cm, aim up to 4 / 8 / 12
  degrees, the camera 10 / 20 / 30% nearer or farther) at levels 1 / 2 / 3.
- sensor: the depth camera (`inon.sim.sensors`): d415 (today's), d435, l515, azure_kinect.
- appearance: the table's colour and texture, the light's direction and strength, object
  colour jitter, wider at each level 1 / 2 / 3.
- material: each object (O_G, O_T, clutter) made shiny metal or clear with probability
  0.2 / 0.4 / 0.8 at levels 1 / 2 / 3 (what the sensor returns changes; the physics does not).
- outcome: level 1 lets go beside, over the rim or edge, or higher (`inon.sim.outcomes`), so
  that "beside the target", "bounced off" and "perched on the rim" are common.

Presets: "default" (today's), "randomised" (what a training set draws from: clutter 0-3,
camera 0-2, sensors d415, d435, l515, appearance 0-2, material 0-2, outcome 0-1), "hard" (the
evaluation set: "randomised" with outcome 1). Each axis's top level (clutter 4, camera 3,
azure_kinect, appearance 3, material 3) lies beyond "randomised": a held-out shift.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np

from inon.objects.catalog import Catalog
from inon.objects.shapes import ObjectModel
from inon.sim.appearance import Appearance, draw_appearance
from inon.sim.camera import CameraPose, Lighting, Paint
from inon.sim.errors import SimError
from inon.sim.outcomes import draw_release
from inon.sim.sensors import DEFAULT_SENSOR, SENSORS
from inon.sim.world import MAX_CLUTTER, ClutterPlacement, World
from inon.trials.trial import DomainValues

AXES = ("clutter", "camera", "sensor", "appearance", "material", "outcome")
LEVELS: dict[str, tuple[int | str, ...]] = {
    "clutter": tuple(range(MAX_CLUTTER + 1)),
    "camera": (0, 1, 2, 3),
    "sensor": SENSORS,
    "appearance": (0, 1, 2, 3),
    "material": (0, 1, 2, 3),
    "outcome": (0, 1),
}


@dataclass(frozen=True)
class Domains:
    """The values each axis may take in a set (each trial draws one, uniformly); a single
    value is that value for every trial. The default is today's world."""

    clutter: tuple[int, ...] = (0,)
    camera: tuple[int, ...] = (0,)
    sensor: tuple[str, ...] = (DEFAULT_SENSOR,)
    appearance: tuple[int, ...] = (0,)
    material: tuple[int, ...] = (0,)
    outcome: tuple[int, ...] = (0,)

    def __post_init__(self) -> None:
        for axis in AXES:
            values = getattr(self, axis)
            allowed = LEVELS[axis]
            if not isinstance(values, tuple) or not values:
                raise SimError(f"domain {axis} needs at least one value, got {values!r}")
            bad = [v for v in values if v not in allowed or isinstance(v, bool)]
            if bad:
                raise SimError(
                    f"domain {axis} has no value {bad[0]!r}; its values are "
                    + ", ".join(str(v) for v in allowed)
                )
            # One order whatever the order given: a set's record does not depend on it.
            object.__setattr__(self, axis, tuple(v for v in allowed if v in values))

    @property
    def is_default(self) -> bool:
        return self == Domains()

    def text(self) -> str:
        """As the CLI writes it: axis=values;... (each a list or a range)."""
        return ";".join(f"{axis}={_values_text(getattr(self, axis))}" for axis in AXES)

    def record(self) -> dict[str, list[int | str]]:
        """What a set made with these domains records (`SimConfig.record`)."""
        return {axis: list(getattr(self, axis)) for axis in AXES}

    def draw(self, rng: np.random.Generator) -> DomainValues:
        """One trial's values (one draw per axis, whether it has one value or several)."""
        values: DomainValues = {}
        for axis in AXES:
            choices = getattr(self, axis)
            values[axis] = choices[int(rng.integers(len(choices)))]
        return values


def _values_text(values: Sequence[int | str]) -> str:
    if all(isinstance(v, int) for v in values) and len(values) > 2:
        numbers = [int(v) for v in values]
        if numbers == list(range(numbers[0], numbers[-1] + 1)):
            return f"{numbers[0]}-{numbers[-1]}"
    return ",".join(str(v) for v in values)


_RANDOMISED = Domains(
    clutter=(0, 1, 2, 3),
    camera=(0, 1, 2),
    sensor=("d415", "d435", "l515"),
    appearance=(0, 1, 2),
    material=(0, 1, 2),
    outcome=(0, 1),
)
PRESETS: dict[str, Domains] = {
    "default": Domains(),
    "randomised": _RANDOMISED,
    "hard": replace(_RANDOMISED, outcome=(1,)),
}


def parse_domains(items: Sequence[str]) -> Domains:
    """The CLI's --domain options, in order: a preset name (default, randomised, hard) or
    AXIS=VALUES (a level, a range such as 0-3, a list such as d415,d435, or 'all'); a later
    item changes what an earlier one set. SimError names what is wrong."""
    chosen: dict[str, tuple[int | str, ...]] = asdict(Domains())
    for item in items:
        text = item.strip()
        if text in PRESETS:
            chosen = asdict(PRESETS[text])
            continue
        axis, sep, values = text.partition("=")
        axis = axis.strip()
        if not sep:
            raise SimError(
                f"--domain {item!r} is neither a preset ({', '.join(PRESETS)}) nor AXIS=VALUES"
            )
        if axis not in AXES:
            raise SimError(f"--domain {item!r}: unknown axis {axis!r}; axes are {', '.join(AXES)}")
        chosen[axis] = _parse_values(axis, values.strip(), item)
    return Domains(**{axis: tuple(chosen[axis]) for axis in AXES})  # type: ignore[arg-type]


def _parse_values(axis: str, text: str, item: str) -> tuple[int | str, ...]:
    allowed = LEVELS[axis]
    if text == "all":
        return allowed
    found: list[int | str] = []
    for part in (p.strip() for p in text.split(",")):
        if axis == "sensor":
            if part not in allowed:
                raise SimError(
                    f"--domain {item!r}: no sensor {part!r}; sensors are "
                    + ", ".join(str(v) for v in allowed)
                )
            found.append(part)
            continue
        low, dash, high = part.partition("-")
        try:
            numbers = range(int(low), int(high) + 1) if dash else range(int(low), int(low) + 1)
        except ValueError:
            raise SimError(
                f"--domain {item!r}: {axis} takes levels such as 2, 0-3 or 0,2, got {part!r}"
            ) from None
        if not numbers or any(n not in allowed for n in numbers):
            raise SimError(
                f"--domain {item!r}: {axis}'s levels are {allowed[0]} to {allowed[-1]}, "
                f"got {part!r}"
            )
        found.extend(numbers)
    return tuple(found)


def domain_seed(seed: int, grasped: str, target: str, trial: int) -> int:
    """The seed of a trial's domain draws: apart from the physics' and camera's streams
    (`inon.sim.runner.trial_seed`), so today's draws are untouched."""
    text = f"inon-sim-domains|{seed}|{grasped}|{target}|{trial}"
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


@dataclass(frozen=True)
class TrialDomains:
    """What one trial's domain values put into its simulation."""

    values: DomainValues
    grasped: ObjectModel  # with its material and colours as the domains made them
    target: ObjectModel
    world: World | None
    sensor: str
    camera_level: int
    camera_draw: tuple[float, ...]  # the camera axis's draws (see `camera_pose`)
    appearance: Appearance | None

    def camera_pose(self, base: CameraPose) -> CameraPose:
        return perturbed_pose(base, self.camera_level, self.camera_draw)

    def lighting(self, lighting: Lighting) -> Lighting:
        return lighting if self.appearance is None else self.appearance.light(lighting)

    @property
    def paint(self) -> Paint | None:
        return None if self.appearance is None else self.appearance.paint


# --- camera
# (eye shift m, aim turn deg, nearer/farther fraction) by level.
CAMERA_LEVELS = {0: (0.0, 0.0, 0.0), 1: (0.02, 4.0, 0.1), 2: (0.04, 8.0, 0.2), 3: (0.06, 12.0, 0.3)}


def _camera_draw(rng: np.random.Generator) -> tuple[float, ...]:
    """Unit draws: a shift direction (3), its length, a turn axis angle, its size, a scale."""
    direction = rng.normal(0.0, 1.0, 3)
    return (*direction.tolist(), *rng.random(4).tolist())


def perturbed_pose(base: CameraPose, level: int, draw: tuple[float, ...]) -> CameraPose:
    """`base` moved by `level`'s shift (up to its length, any direction), its aim turned (up to
    its angle, about an axis across the view) and its distance scaled."""
    if level == 0:
        return base
    shift_m, turn_deg, scale = CAMERA_LEVELS[level]
    eye, look = np.array(base.eye), np.array(base.look_at)
    direction = np.array(draw[:3])
    direction /= max(float(np.linalg.norm(direction)), 1e-9)
    factor = 1.0 + scale * (2 * draw[6] - 1)
    view = (look - eye) * factor
    new_eye = look - view + direction * shift_m * draw[3]
    forward = view / np.linalg.norm(view)
    across = np.cross(forward, [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    up = np.cross(across, forward)
    axis_angle = 2 * math.pi * draw[4]
    axis = math.cos(axis_angle) * across + math.sin(axis_angle) * up
    angle = math.radians(turn_deg) * draw[5]
    turned = (  # Rodrigues: `view` turned about `axis` (across it) by `angle`
        view * math.cos(angle) + np.cross(axis, view) * math.sin(angle)
    )
    return CameraPose(tuple(new_eye.tolist()), tuple((new_eye + turned).tolist()))  # type: ignore[arg-type]


# --- clutter
CLUTTER_MAX_SIDE_M = 0.22  # larger objects would fill the view
CLUTTER_MAX_HEIGHT_M = 0.18  # taller ones would hide O_T from the survey camera
# Each slot's gap from O_T's outline (m): touching, within 5 cm (twice), 5 to 12 cm.
CLUTTER_GAPS = ((0.0005, 0.0015), (0.005, 0.05), (0.0, 0.05), (0.05, 0.12))


def clutter_pool(catalog: Catalog, exclude: Sequence[str]) -> list[str]:
    """Catalog objects that may stand beside O_T: not O_G or O_T, not larger than a hand span,
    not tall, not a ball (it would roll away)."""
    pool = []
    for name in sorted(catalog.names):
        if name in exclude:
            continue
        model = catalog.resolve(name)
        low, high = model.bounds()
        side = max(high[0] - low[0], high[1] - low[1])
        if side > CLUTTER_MAX_SIDE_M or high[2] - low[2] > CLUTTER_MAX_HEIGHT_M:
            continue
        if all(part.kind == "sphere" for part in model.parts):
            continue
        pool.append(name)
    return pool


def _clutter(
    rng: np.random.Generator, count: int, catalog: Catalog, grasped: str, target: str
) -> list[ClutterPlacement]:
    pool = clutter_pool(catalog, (grasped, target))
    picks = rng.permutation(len(pool))[:MAX_CLUTTER]
    start = float(rng.uniform(0, 2 * math.pi))
    placements: list[ClutterPlacement] = []
    for slot in range(MAX_CLUTTER):  # every slot drawn, whatever the count
        low, high = CLUTTER_GAPS[slot]
        gap = float(rng.uniform(low, high))
        jitter = float(rng.uniform(-0.4, 0.4))
        yaw = float(rng.uniform(0, 360))
        if slot < count:
            angle = start + slot * 2 * math.pi / max(count, 1) + jitter
            placements.append(
                ClutterPlacement(catalog.resolve(pool[int(picks[slot])]), angle, gap, yaw)
            )
    return placements


# --- material
MATERIAL_PROBABILITY = {0: 0.0, 1: 0.2, 2: 0.4, 3: 0.8}
SHINY_OR_CLEAR = ("metal", "transparent")


def _materials(
    rng: np.random.Generator, level: int, models: list[ObjectModel]
) -> list[ObjectModel]:
    """Each of up to 2 + MAX_CLUTTER objects made shiny or clear with the level's probability."""
    draws = rng.random((2 + MAX_CLUTTER, 2))
    out = []
    for model, (chance, kind) in zip(models, draws, strict=False):
        if chance < MATERIAL_PROBABILITY[level]:
            model = replace(model, material=SHINY_OR_CLEAR[int(kind * 2)])
        out.append(model)
    return out


def trial_domains(
    domains: Domains, seed: int, catalog: Catalog, grasped: str, target: str
) -> TrialDomains:
    """One trial's domain values, drawn from `domains`, and what they put into its simulation;
    every draw from the trial's domain seed `seed` (`domain_seed`): one stream for the values,
    one for each axis's draws."""
    first, *streams = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(1 + len(AXES))
    )
    values = domains.draw(first)
    rng = dict(zip(AXES, streams, strict=True))
    models = [catalog.resolve(grasped), catalog.resolve(target)]
    placements = _clutter(rng["clutter"], int(values["clutter"]), catalog, grasped, target)
    clutter_models = [p.model for p in placements]
    changed = _materials(rng["material"], int(values["material"]), models + clutter_models)
    appearance: Appearance | None = draw_appearance(rng["appearance"], int(values["appearance"]))
    if appearance is not None:
        changed = [appearance.recolor(model, index) for index, model in enumerate(changed)]
    clutter = tuple(replace(p, model=m) for p, m in zip(placements, changed[2:], strict=True))
    release = draw_release(rng["outcome"], int(values["outcome"]), changed[1])
    table = None if appearance is None else appearance.table_color
    world = World(clutter, table, release)
    return TrialDomains(
        values=values,
        grasped=changed[0],
        target=changed[1],
        world=None if world == World() else world,
        sensor=str(values["sensor"]),
        camera_level=int(values["camera"]),
        camera_draw=_camera_draw(rng["camera"]),
        appearance=appearance,
    )


def describe_levels() -> list[str]:
    """One line per axis: its values (for the CLI's help and errors)."""
    return [f"{axis}: " + ", ".join(str(v) for v in LEVELS[axis]) for axis in AXES]
