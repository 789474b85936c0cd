"""The camera: shapes, depth ranges, intrinsics and the sensor model's hard cases."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from inon.objects.catalog import Catalog
from inon.sim.camera import (
    SEGMENT_GRASPED,
    SEGMENT_TABLE,
    SEGMENT_TARGET,
    Camera,
    CameraPose,
    SensorNoise,
)
from inon.sim.errors import SimError
from inon.sim.runner import SimConfig, TrialSimulator
from inon.sim.scene import DropScene
from inon.trials import pool


def _scene_with(catalog: Catalog, grasped: str, target: str, seed: int = 0) -> DropScene:
    scene = DropScene(render=True)
    scene.run(catalog.resolve(grasped), catalog.resolve(target), np.random.default_rng(seed))
    return scene


@pytest.fixture(scope="module")
def marble_scene(catalog: Catalog) -> Iterator[DropScene]:
    scene = _scene_with(catalog, "063-f_marbles", "029_plate")  # in view: a shallow dish
    yield scene
    scene.close()


def test_ideal_depth_is_metric_z_depth(marble_scene: DropScene) -> None:
    camera = Camera(160, 120, SensorNoise.none())
    pose = camera.survey_pose(np.random.default_rng(0))
    rgb, depth, segmentation = camera.render(
        marble_scene, pose, camera.lighting(np.random.default_rng(0))
    )
    assert rgb.shape == (120, 160, 3) and depth.shape == (120, 160)
    table = segmentation == SEGMENT_TABLE
    assert table.mean() > 0.5
    # The linearised depth buffer agrees with the analytic depth of the table plane.
    assert np.abs(depth[table] - camera.plane_depth(pose)[table]).max() < 0.003
    assert 0.3 < float(np.median(depth[segmentation == SEGMENT_TARGET])) < 0.6
    target = segmentation == SEGMENT_TARGET
    # The plate stands on the table: it is in front of the table plane it hides.
    assert (depth[target] < camera.plane_depth(pose)[target] + 1e-4).all()


def test_full_size_frame_and_pooled_trial(catalog: Catalog, physics: TrialSimulator) -> None:
    with TrialSimulator(SimConfig(full_res=True), catalog) as simulator:
        trial, outcome = simulator.simulate("063-f_marbles", "065-j_cups", 0)
    # Rendering never changes the physics: the physics-only run ends the same way.
    assert physics.outcome("063-f_marbles", "065-j_cups", 0) == outcome
    assert trial.pre_rgb.shape == (480, 640, 3) and trial.pre_rgb.dtype == np.uint8
    assert trial.post_depth.shape == (480, 640) and trial.post_depth.dtype == np.float32
    assert trial.intrinsics == (615.0, 615.0, 319.5, 239.5)
    valid = trial.post_depth[np.isfinite(trial.post_depth)]
    assert valid.min() > 0.25 and valid.max() <= 3.0  # a D415 range, in metres
    assert 0 < np.isnan(trial.post_depth).mean() < 0.2  # some holes, mostly valid
    assert (trial.label_in, trial.label_on) == (outcome.label_in, outcome.label_on)
    pooled = pool(trial)
    assert pooled.intrinsics is not None
    assert pooled.pre_rgb.shape == (48, 64, 3) and pooled.intrinsics[0] == 61.5


def test_a_marble_is_a_few_pixels_at_64x48(marble_scene: DropScene) -> None:
    camera = Camera(noise=SensorNoise.none())
    pose = camera.survey_pose(np.random.default_rng(0))
    _, _, segmentation = camera.render(
        marble_scene, pose, camera.lighting(np.random.default_rng(0))
    )
    marble = segmentation == SEGMENT_GRASPED
    # A 16 mm marble at ~0.5 m: a few hundred pixels at 640x480, a handful of 10x10 blocks.
    assert 20 < marble.sum() < 600
    blocks = marble.reshape(48, 10, 64, 10).any(axis=(1, 3))
    assert blocks.sum() <= 9


def _grasped_nan_fraction(catalog: Catalog, grasped: str) -> float:
    scene = _scene_with(catalog, grasped, "029_plate", seed=1)
    try:
        camera = Camera(320, 240)
        pose = CameraPose((0.0, -0.25, 0.35), (0.0, 0.0, 0.0))
        rng = np.random.default_rng(0)
        frame = camera.capture(scene, pose, camera.lighting(rng), rng)
    finally:
        scene.close()
    mask = frame.segmentation == SEGMENT_GRASPED
    assert mask.sum() > 50, grasped
    return float(np.isnan(frame.depth[mask]).mean())


def test_metal_and_glass_lose_depth_matte_does_not(catalog: Catalog) -> None:
    matte = _grasped_nan_fraction(catalog, "036_wood_block")
    metal = _grasped_nan_fraction(catalog, "042_adjustable_wrench")
    glass = _grasped_nan_fraction(catalog, "023_wine_glass")
    assert matte < 0.1
    assert metal > matte + 0.1
    assert glass > matte + 0.2


def test_noise_changes_pixels_but_is_seeded(marble_scene: DropScene) -> None:
    camera = Camera(80, 60)
    pose = CameraPose((0.0, -0.34, 0.40), (0.0, 0.0, 0.04))
    lighting = camera.lighting(np.random.default_rng(5))
    a = camera.capture(marble_scene, pose, lighting, np.random.default_rng(7))
    b = camera.capture(marble_scene, pose, lighting, np.random.default_rng(7))
    c = camera.capture(marble_scene, pose, lighting, np.random.default_rng(8))
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth, equal_nan=True)
    assert not np.array_equal(a.rgb, c.rgb)


def test_camera_refuses_a_non_4_3_size() -> None:
    with pytest.raises(ValueError, match="4:3"):
        Camera(100, 100)


def test_pooled_sets_render_at_half_size_and_match_a_full_size_render(catalog: Catalog) -> None:
    """The default pooled set renders 320x240 and pools 5x5; with an ideal sensor its 64x48
    cells match those of the same trial rendered at the D415's 640x480 and pooled 10x10, and
    the physics is the same. (With noise, each render draws its own pose jitter and noise.)"""
    assert SimConfig().render_size == (320, 240) and SimConfig().pool_factor == 5
    assert SimConfig(full_res=True).render_size == (640, 480)
    pair = ("062_dice", "065-h_cups")
    ideal = SensorNoise.none()
    with TrialSimulator(SimConfig(noise=ideal), catalog) as half:
        small, outcome = half.simulate(*pair, 0)
    with TrialSimulator(SimConfig(width=640, height=480, noise=ideal), catalog) as full:
        large, same_outcome = full.simulate(*pair, 0)
    assert outcome == same_outcome
    assert small.post_rgb.shape == large.post_rgb.shape == (48, 64, 3)
    assert small.intrinsics == pytest.approx(large.intrinsics)
    both = np.isfinite(small.post_depth) & np.isfinite(large.post_depth)
    assert both.mean() > 0.95
    difference = np.abs(small.post_depth[both] - large.post_depth[both])
    assert np.median(difference) < 0.0005 and np.mean(difference < 0.005) > 0.95
    color = np.abs(small.post_rgb.astype(float) - large.post_rgb.astype(float))
    assert np.median(color) <= 2 and np.mean(color < 10) > 0.95  # 0..255; edges differ


def test_a_render_size_that_does_not_pool_to_64x48_is_refused() -> None:
    with pytest.raises(SimError, match="whole multiple of 64x48"):
        SimConfig(width=100, height=75)
    assert SimConfig(width=100, height=75, full_res=True).render_size == (100, 75)
