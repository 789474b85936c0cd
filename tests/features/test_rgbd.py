"""The paper's RGB-D transformation: values, pooling, invalid depth, batches, bad input."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from inon.features.rgbd import (
    RgbdFeatureError,
    chromaticity,
    rgbd_features,
    rgbd_features_batch,
    trial_features,
    trials_features,
)
from inon.trials import Trial, pool
from trialcases import Scans, make_trial, random_scans


def _trial(scans: Scans, trial: int = 0) -> Trial:
    return make_trial(
        "065-a_cups",
        "024_bowl",
        trial,
        scans=scans,
        label_in=None,
        label_on=None,
        intrinsics=None,
        source="test",
    )


def test_uniform_scans_give_known_chromaticity_distance_and_depth_change() -> None:
    pre_rgb = np.full((48, 64, 3), (30, 30, 40), np.uint8)
    post_rgb = np.full((48, 64, 3), (10, 20, 70), np.uint8)
    pre_depth = np.full((48, 64), 0.80, np.float32)
    post_depth = np.full((48, 64), 0.75, np.float32)

    color, depth = rgbd_features(pre_rgb, post_rgb, pre_depth, post_depth)

    assert color.shape == (4, 48, 64) and color.dtype == np.float32
    assert depth.shape == (1, 48, 64) and depth.dtype == np.float32
    np.testing.assert_allclose(color[:3, 5, 7], [0.1, 0.2, 0.7], rtol=1e-6)
    expected_distance = np.linalg.norm(np.array([0.1, 0.2, 0.7]) - np.array([0.3, 0.3, 0.4]))
    np.testing.assert_allclose(color[3], expected_distance, rtol=1e-5)
    np.testing.assert_allclose(depth[0], -0.05, atol=1e-6)


def test_unchanged_scene_has_zero_distance_and_zero_depth_change() -> None:
    pre_rgb, _, pre_depth, _ = random_scans(48, 64, seed=1)
    color, depth = rgbd_features(pre_rgb, pre_rgb, pre_depth, pre_depth)
    assert np.all(color[3] == 0)
    assert np.all(depth == 0)


def test_black_pixel_is_neutral_not_nan() -> None:
    black = np.zeros((48, 64, 3), np.uint8)
    grey = np.full((48, 64, 3), 90, np.uint8)
    depth = np.ones((48, 64), np.float32)
    color, _ = rgbd_features(grey, black, depth, depth)
    np.testing.assert_allclose(color[:3], 1 / 3, rtol=1e-6)
    np.testing.assert_allclose(color[3], 0, atol=1e-7)


def test_full_resolution_input_equals_pooled_input() -> None:
    scans = random_scans(480, 640, seed=2)
    scans[2][:30, :30] = 0.0  # sensor holes, some whole 10x10 blocks
    scans[3][100:105, 200:260] = np.nan
    full = rgbd_features(*scans)
    pooled_trial = pool(_trial(scans))
    pooled = trial_features(pooled_trial)
    np.testing.assert_array_equal(full[0], pooled[0])
    np.testing.assert_array_equal(full[1], pooled[1])
    # The pooled depth of a half-invalid block is the mean of its valid pixels only.
    valid = scans[3][100:110, 200:210][5:]
    expected = valid.mean() - scans[2][100:110, 200:210].mean()
    assert full[1][0, 10, 20] == pytest.approx(expected, abs=1e-5)


def test_depth_invalid_in_either_scan_gives_zero_difference() -> None:
    pre_rgb, post_rgb, pre_depth, post_depth = random_scans(48, 64, seed=3)
    pre_depth[0, 0] = np.nan
    post_depth[1, 1] = 0.0  # a missing sensor return
    pre_depth[2, 2] = np.inf
    _, depth = rgbd_features(pre_rgb, post_rgb, pre_depth, post_depth)
    assert depth[0, 0, 0] == 0 and depth[0, 1, 1] == 0 and depth[0, 2, 2] == 0
    assert np.isfinite(depth).all()
    assert depth[0, 3, 3] == pytest.approx(post_depth[3, 3] - pre_depth[3, 3])


def test_batch_equals_one_at_a_time_and_mixes_resolutions() -> None:
    trials = [
        _trial(random_scans(480, 640, seed=4), 0),
        pool(_trial(random_scans(480, 640, seed=5), 1)),
        _trial(random_scans(48, 64, seed=6), 2),
    ]
    color, depth = trials_features(trials)
    assert color.shape == (3, 4, 48, 64) and depth.shape == (3, 1, 48, 64)
    for index, trial in enumerate(trials):
        single_color, single_depth = trial_features(trial)
        np.testing.assert_array_equal(color[index], single_color)
        np.testing.assert_array_equal(depth[index], single_depth)

    stacked = [
        np.stack(part)
        for part in zip(*(random_scans(48, 64, seed) for seed in (7, 8)), strict=True)
    ]
    batch_color, _ = rgbd_features_batch(*stacked)
    np.testing.assert_array_equal(batch_color[1], rgbd_features(*random_scans(48, 64, 8))[0])
    empty_color, empty_depth = rgbd_features_batch([], [], [], [])
    assert empty_color.shape == (0, 4, 48, 64) and empty_depth.shape == (0, 1, 48, 64)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda s: (s[0][:40], *s[1:]), "got pre_rgb of shape"),
        (lambda s: (s[0], s[1], s[2][:, :32], s[3]), "pre_depth is 48x32"),
        (lambda s: (s[0], s[1], (s[2] * 1000).astype(np.uint16), s[3]), "millimetres"),
        (lambda s: (s[0].astype(np.float32), *s[1:]), "uint8"),
    ],
)
def test_bad_scans_raise_a_clear_error(change: Callable[[Scans], Scans], message: str) -> None:
    scans = change(random_scans(48, 64, seed=9))
    with pytest.raises(RgbdFeatureError, match=message):
        rgbd_features(*scans)


def test_batch_of_unequal_lengths_is_refused() -> None:
    scans = random_scans(48, 64, seed=10)
    with pytest.raises(RgbdFeatureError, match="differ in length"):
        rgbd_features_batch([scans[0]], [scans[1]], [scans[2], scans[2]], [scans[3]])


@settings(max_examples=50, deadline=None)
@given(arrays(np.uint8, (4, 5, 3)), arrays(np.uint8, (4, 5, 3)))
def test_chromaticity_sums_to_one_and_distance_is_bounded(
    pre: np.ndarray, post: np.ndarray
) -> None:
    chroma = chromaticity(post)
    np.testing.assert_allclose(chroma.sum(axis=-1), 1.0, rtol=1e-5)
    assert (chroma >= 0).all()
    pre_tiled = np.tile(pre, (12, 13, 1))[:48, :64]
    post_tiled = np.tile(post, (12, 13, 1))[:48, :64]
    depth = np.ones((48, 64), np.float32)
    color, _ = rgbd_features(pre_tiled, post_tiled, depth, depth)
    # Two points of the probability simplex are at most sqrt(2) apart.
    assert (color[3] >= 0).all() and (color[3] <= np.sqrt(2) + 1e-6).all()


@given(st.integers(1, 255), st.integers(0, 255), st.integers(0, 255), st.integers(1, 40))
def test_chromaticity_ignores_brightness(red: int, green: int, blue: int, scale: int) -> None:
    base = np.array([[red, green, blue]], np.float64)
    np.testing.assert_allclose(chromaticity(base), chromaticity(base * scale), rtol=1e-6)
