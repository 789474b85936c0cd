"""Depth-sensor profiles, materials, appearance and outcomes: each changes what it should."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from inon.objects.catalog import Catalog
from inon.sim.camera import SEGMENT_TABLE, SEGMENT_TARGET, CameraPose, SensorNoise
from inon.sim.domains import parse_domains
from inon.sim.outcomes import CONTAINER_WEIGHTS, FLAT_WEIGHTS, KINDS, draw_release
from inon.sim.runner import SimConfig, TrialSimulator
from inon.sim.scene import DropScene
from inon.sim.sensors import PROFILES, sensor_camera, sensor_profile, stereo_shadow

BOX = ("062_dice", "003_cracker_box")


@pytest.fixture(scope="module")
def table_scene() -> Iterator[DropScene]:
    scene = DropScene(render=True)
    scene._reset()  # the table alone
    yield scene
    scene.close()


def _table_noise(scene: DropScene, name: str, height: float) -> float:
    """The sensor's per-pixel depth noise (m) on the bare table seen from `height` above it:
    the spread of neighbouring pixels' errors (which cancels the smooth offset), without the
    few pixels at the table's far edge that mix in the floor's depth (errors of decimetres)."""
    pose = CameraPose((0.0, -0.05, height), (0.0, 0.0, 0.0))
    camera = sensor_camera(name, 160, 120, SensorNoise(), pose)
    lighting = camera.lighting(np.random.default_rng(0))
    _, ideal, segmentation = camera.render(scene, pose, lighting)
    frame = camera.capture(scene, pose, lighting, np.random.default_rng(1))
    error = (frame.depth - ideal).astype(np.float64)
    keep = (segmentation == SEGMENT_TABLE)[:, 1:] & (segmentation == SEGMENT_TABLE)[:, :-1]
    step = np.diff(error, axis=1)[keep]
    step = step[np.isfinite(step) & (np.abs(step) < 0.05)]
    return float(np.std(step) / np.sqrt(2))


def test_the_profiles_follow_their_data_sheets() -> None:
    d435, l515, kinect = PROFILES["d435"], PROFILES["l515"], PROFILES["azure_kinect"]
    z = np.array([0.5, 1.0, 2.0])
    assert d435.sigma(z) == pytest.approx(0.08 / (447 * 0.05) * z**2)  # ~ z^2, 3.6 mm at 1 m
    assert l515.sigma(np.array(1.0)) == pytest.approx(0.0025)  # <= 2.5 mm at 1 m
    assert l515.sigma(np.array(9.0)) <= 0.0155  # <= 15.5 mm at 9 m
    assert kinect.sigma(np.linspace(0.25, 2.21, 9)).max() <= 0.017  # random std <= 17 mm
    assert kinect.bias_max_m <= 0.011 and kinect.bias_max_per_m <= 0.001
    assert sensor_profile("d415") is None  # today's camera model, unchanged
    assert d435.kind == "stereo" and l515.kind == kinect.kind == "tof"


@pytest.mark.parametrize(
    ("name", "low", "high"), [("d415", 3.0, 5.0), ("d435", 3.0, 5.0), ("l515", 1.2, 1.9)]
)
def test_depth_noise_grows_with_distance_as_specified(
    table_scene: DropScene, name: str, low: float, high: float
) -> None:
    near, far = _table_noise(table_scene, name, 0.6), _table_noise(table_scene, name, 1.2)
    # Stereo: sigma ~ z^2 (x4 at twice the distance); the L515: 0.9 mm + 1.6 mm per m (x1.5).
    assert low < far / near < high, (near, far)
    if name == "d435":
        assert near == pytest.approx(PROFILES["d435"].sigma(np.array(0.6)), rel=0.3)


def test_depth_is_quantised_to_each_sensors_unit(table_scene: DropScene) -> None:
    pose = CameraPose((0.0, -0.16, 0.44), (0.0, 0.0, 0.03))
    for name, unit in (("d435", 0.001), ("l515", 0.00025), ("azure_kinect", 0.001)):
        camera = sensor_camera(name, 80, 60, SensorNoise(), pose)
        rng = np.random.default_rng(2)
        depth = camera.capture(table_scene, pose, camera.lighting(rng), rng).depth
        steps = depth[np.isfinite(depth)].astype(np.float64) / unit
        assert np.abs(steps - np.round(steps)).max() < 0.02, name


def test_a_stereo_camera_loses_the_left_side_of_a_nearer_object() -> None:
    depth = np.full((4, 100), 0.5)
    depth[:, 40:60] = 0.4  # a box 10 cm nearer than the table behind it
    shadow = stereo_shadow(depth, 307.5 * 0.05)  # f 307.5 px, baseline 5 cm: 7.7 px of shadow
    columns = np.nonzero(shadow[0])[0]
    assert columns.min() >= 31 and columns.max() == 39  # left of the box only
    assert not shadow[:, 40:].any()


def test_a_stereo_profile_has_shadows_beside_the_target_that_the_d415_model_has_not() -> None:
    found = {}
    for sensor in ("d415", "d435"):
        config = SimConfig(trials=1, seed=3, full_res=True, width=160, height=120)
        if sensor != "d415":
            config = SimConfig(
                trials=1, seed=3, full_res=True, width=160, height=120,
                world=parse_domains([f"sensor={sensor}"]),
            )  # fmt: skip
        with TrialSimulator(config) as simulator:
            _, _, frames = simulator.simulate_frames(*BOX, 0)
        rows, cols = np.nonzero(frames.pre.segmentation == SEGMENT_TARGET)
        band = slice(rows.min(), rows.max())
        left = np.isnan(frames.pre.depth[band, cols.min() - 6 : cols.min()]).mean()
        right = np.isnan(frames.pre.depth[band, cols.max() + 1 : cols.max() + 7]).mean()
        found[sensor] = (left, right)
    assert found["d435"][0] > found["d435"][1] + 0.2  # the IR shadow, on the left
    assert found["d435"][0] > found["d415"][0] + 0.2


def _trial_where_target_is(material: str, level: str = "material=3") -> int:
    config = SimConfig(trials=1, seed=3, world=parse_domains([level]))
    with TrialSimulator(config) as simulator:
        for trial in range(40):
            found = simulator.trial_domains(*BOX, trial)
            if found is not None and found.target.material == material:
                return trial
    raise AssertionError(f"no trial made O_T {material}")


@pytest.mark.parametrize("material", ["transparent", "metal"])
def test_clear_and_shiny_objects_lose_depth_and_keep_their_physics(material: str) -> None:
    trial = _trial_where_target_is(material)
    size = {"full_res": True, "width": 160, "height": 120, "trials": 1, "seed": 3}
    with TrialSimulator(SimConfig(**size)) as plain:  # type: ignore[arg-type]
        _, base_outcome, base = plain.simulate_frames(*BOX, trial)
        behind = plain.camera.plane_depth(base.pre_pose)
    with TrialSimulator(SimConfig(**size, world=parse_domains(["material=3"]))) as simulator:  # type: ignore[arg-type]
        _, outcome, frames = simulator.simulate_frames(*BOX, trial)
    assert outcome == base_outcome  # the same physics
    mask = frames.pre.segmentation == SEGMENT_TARGET
    depth, before = frames.pre.depth[mask], base.pre.depth[mask]
    table = np.abs(depth - behind[mask]) < 0.004  # reads the table behind O_T
    assert np.isnan(depth).mean() > np.isnan(before).mean() + 0.15  # holes
    if material == "transparent":
        assert table.mean() > 0.15 and (np.abs(before - behind[mask]) < 0.004).mean() < 0.02
    else:
        assert table.mean() < 0.02


def test_appearance_changes_the_look_and_not_the_geometry(catalog: Catalog) -> None:
    size = {"full_res": True, "width": 160, "height": 120, "trials": 1, "seed": 3}
    with TrialSimulator(SimConfig(**size)) as plain:  # type: ignore[arg-type]
        base, base_outcome, base_frames = plain.simulate_frames(*BOX, 0)
    with TrialSimulator(SimConfig(**size, world=parse_domains(["appearance=2"]))) as simulator:  # type: ignore[arg-type]
        trial, outcome, frames = simulator.simulate_frames(*BOX, 0)
        recoloured = simulator.scene.bodies["target"].model.colors
    assert outcome == base_outcome and base.target_location == trial.target_location
    table = base_frames.pre.segmentation == SEGMENT_TABLE
    shift = np.abs(trial.pre_rgb[table].astype(float).mean(0) - base.pre_rgb[table].mean(0))
    assert shift.max() > 5  # another table colour, light or texture
    assert recoloured != catalog.resolve(BOX[1]).colors  # object colours jittered
    same = np.isclose(trial.pre_depth, base.pre_depth, equal_nan=True).mean()
    assert same > 0.97  # the depth is the same scene (a highlight's hole may differ)


def test_hard_outcomes_release_beside_over_the_rim_and_higher(catalog: Catalog) -> None:
    box, cup = catalog.resolve("003_cracker_box"), catalog.resolve("065-h_cups")
    rng = np.random.default_rng(0)
    assert draw_release(rng, 0, box) is None
    for target, weights in ((box, FLAT_WEIGHTS), (cup, CONTAINER_WEIGHTS)):
        drawn = [draw_release(rng, 1, target) for _ in range(1000)]
        releases = [r for r in drawn if r is not None]
        kinds = {
            "middle": [r.target_fraction == 0 and r.extra_height_m <= 0.02 for r in releases],
            "beside": [r.target_fraction == 1 and r.grasped_fraction >= 1.05 for r in releases],
            "high": [r.extra_height_m >= 0.08 for r in releases],
        }
        for name, found in kinds.items():
            expected = weights[[k.name for k in KINDS].index(name)] / sum(weights)
            assert abs(np.mean(found) - expected) < 0.04, (target.name, name)
    labels = {}
    for level in ("outcome=0", "outcome=1"):
        config = SimConfig(trials=1, seed=3, render=False, world=parse_domains([level]))
        with TrialSimulator(config) as simulator:
            labels[level] = [simulator.outcome(*BOX, trial).label_on for trial in range(8)]
    assert sum(labels["outcome=0"]) == 8  # the dice stays on the box when dropped over it
    assert 0 < sum(labels["outcome=1"]) < 8  # beside it or bounced off, some of the time


def test_fitting_pairs_are_containers_their_o_g_fits(catalog: Catalog) -> None:
    from inon.sim.outcomes import fitting_pairs

    names = ["062_dice", "065-h_cups", "003_cracker_box", "065-a_cups"]
    found = fitting_pairs(names, catalog)
    assert ("062_dice", "065-h_cups") in found and ("062_dice", "065-a_cups") in found
    assert ("003_cracker_box", "065-h_cups") not in found  # too large for the cup
    assert ("065-h_cups", "065-a_cups") not in found  # a cup in a smaller cup
    assert all(target != "003_cracker_box" and grasped != target for grasped, target in found)
