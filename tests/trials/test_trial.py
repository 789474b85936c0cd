from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inon.trials import Trial, TrialsError, pool
from trialcases import make_trial


def test_zero_and_nonfinite_depth_become_nan_and_arrays_are_read_only() -> None:
    depth = np.array([[0.0, 0.5], [np.inf, -1.0]], dtype=np.float64)
    image = np.zeros((2, 2, 3), dtype=np.uint8)
    trial = Trial("a", "b", 3, image, image, depth, depth, None, None, None, "test:x")
    assert trial.pre_depth.dtype == np.float32
    assert np.isnan(trial.pre_depth[0, 0]) and np.isnan(trial.pre_depth[1, 0])
    assert np.isnan(trial.pre_depth[1, 1]) and trial.pre_depth[0, 1] == np.float32(0.5)
    assert trial.key == "a#b#3"
    with pytest.raises(ValueError):
        trial.pre_rgb[0, 0, 0] = 1
    image[0, 0, 0] = 7  # the caller's own array stays writable
    assert trial.pre_rgb[0, 0, 0] == 7


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"pre_rgb": np.zeros((4, 4, 3), dtype=np.float32)}, "uint8"),
        ({"post_rgb": np.zeros((4, 4), dtype=np.uint8)}, "HxWx3"),
        ({"post_rgb": np.zeros((4, 5, 3), dtype=np.uint8)}, "one size"),
        ({"pre_depth": np.zeros((4, 4), dtype=np.uint16)}, "millimetres"),
        ({"grasped": "a#b"}, "must not contain"),
        ({"target": ""}, "non-empty"),
        ({"trial": -1}, ">= 0"),
        ({"label_in": 2}, "label_in"),
        ({"intrinsics": (1.0, 2.0)}, "intrinsics"),
        ({"source": ""}, "source"),
    ],
)
def test_invalid_fields_are_refused(changes: dict[str, object], message: str) -> None:
    trial = make_trial(height=4, width=4)
    with pytest.raises(TrialsError, match=message):
        trial.replace(**changes)


def test_pool_averages_blocks_ignoring_nan_depth_and_scales_intrinsics() -> None:
    trial = make_trial()
    pooled = pool(trial)
    assert (pooled.height, pooled.width) == (48, 64)
    expected_rgb = trial.pre_rgb[:10, 10:20].reshape(-1, 3).astype(np.float64).mean(axis=0)
    np.testing.assert_array_equal(pooled.pre_rgb[0, 1], np.rint(expected_rgb).astype(np.uint8))
    # Blocks fully inside the zero corner (60x80 pixels) have no valid pixel: they stay NaN.
    assert np.isnan(pooled.pre_depth[:6, :8]).all()
    assert not np.isnan(pooled.pre_depth[6:, :]).any()
    block = trial.post_depth[200:210, 300:310]
    assert pooled.post_depth[20, 30] == pytest.approx(float(np.nanmean(block)), rel=1e-6)
    assert pooled.intrinsics is not None
    fx, fy, cx, cy = pooled.intrinsics
    assert (fx, fy) == pytest.approx((61.5, 61.55))
    # The centre of the full frame's pixel grid maps onto the pooled grid's centre.
    assert (cx, cy) == pytest.approx(((320.5 + 0.5) / 10 - 0.5, (240.5 + 0.5) / 10 - 0.5))
    assert pooled.key == trial.key and pooled.label_in == trial.label_in


def test_pool_refuses_sizes_not_divisible_by_the_factor() -> None:
    with pytest.raises(TrialsError, match="not divisible"):
        pool(make_trial(height=45, width=60))


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    invalid_fraction=st.floats(0.0, 1.0),
    factor=st.sampled_from([1, 2, 5]),
)
def test_pooled_depth_equals_nanmean_of_each_block(
    seed: int, invalid_fraction: float, factor: int
) -> None:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.2, 3.0, size=(10, 10)).astype(np.float32)
    depth[rng.random((10, 10)) < invalid_fraction] = np.nan
    depth[rng.integers(10), rng.integers(10)] = 1.0  # one valid pixel: none is not a scan
    image = rng.integers(0, 256, size=(10, 10, 3), dtype=np.uint8)
    trial = Trial("a", "b", 0, image, image, depth, depth, None, None, None, "test:x")
    pooled = pool(trial, factor)
    blocks = depth.reshape(10 // factor, factor, 10 // factor, factor).transpose(0, 2, 1, 3)
    for row in range(10 // factor):
        for col in range(10 // factor):
            block = blocks[row, col]
            if np.isnan(block).all():
                assert np.isnan(pooled.pre_depth[row, col])
            else:
                assert pooled.pre_depth[row, col] == pytest.approx(np.nanmean(block), rel=1e-5)


@pytest.mark.parametrize("factor", [2, 5, 10])
def test_pool_equals_the_plain_block_mean_bit_for_bit(factor: int) -> None:
    """The fast pooling (rows first, then columns) gives exactly what one float32 mean /
    float64 nan-aware mean over each reshaped block gives."""
    rng = np.random.default_rng(factor)
    height, width = 48 * factor, 64 * factor
    rgb = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    depth = rng.uniform(0.2, 6.0, size=(height, width)).astype(np.float32)
    depth[rng.random((height, width)) < 0.3] = np.nan
    depth[: 2 * factor, : 3 * factor] = np.nan  # whole blocks without a valid pixel
    trial = Trial("a", "b", 0, rgb, rgb, depth, depth, None, None, None, "test")
    pooled = pool(trial, factor)

    blocks = rgb.reshape(48, factor, 64, factor, 3).astype(np.float32)
    expected_rgb = np.rint(blocks.mean(axis=(1, 3))).astype(np.uint8)
    depth_blocks = depth.reshape(48, factor, 64, factor)
    valid = np.isfinite(depth_blocks)
    sums = np.where(valid, depth_blocks, 0).sum(axis=(1, 3), dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        expected_depth = (sums / valid.sum(axis=(1, 3))).astype(np.float32)
    np.testing.assert_array_equal(pooled.pre_rgb, expected_rgb)
    np.testing.assert_array_equal(pooled.pre_depth, expected_depth)  # NaN where no valid pixel
    assert np.isnan(pooled.pre_depth[:2, :3]).all()


@pytest.mark.parametrize(
    ("depth", "message"),
    [
        (
            np.full((48, 64), 450.0, np.float32),
            "has a median depth of 450 m.*millimetres read as metres",
        ),
        (np.full((48, 64), np.nan, np.float32), "has no valid depth pixel"),
        (np.full((48, 64), -0.5, np.float32), "has no valid depth pixel"),
        (np.zeros((48, 64), np.float32), "has no valid depth pixel"),
        # metres divided by 1000 twice (before: read as a 4.5 mm deep scan, and answered)
        (np.full((48, 64), 0.0045, np.float32), "has a median depth of 4.5 mm.*nearer than"),
    ],
)
def test_depth_that_cannot_be_a_tabletop_scan_is_refused(depth: np.ndarray, message: str) -> None:
    image = np.zeros((48, 64, 3), np.uint8)
    good = np.full((48, 64), 0.45, np.float32)
    with pytest.raises(TrialsError, match=f"post_depth {message}"):
        Trial("a", "b", 0, image, image, good, depth, None, None, None, "test:x")
    Trial("a", "b", 0, image, image, good, good, None, None, None, "test:x")  # metres: fine
