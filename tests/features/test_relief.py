"""The target-relative input: O_T's outline, relief and change, from real simulated scans."""

from __future__ import annotations

import warnings
from collections.abc import Iterator

import numpy as np
import pytest

from inon.features.relief import (
    CHANNEL_NAMES,
    RELIEF_CHANNELS,
    RELIEF_SCALE,
    RIM_FLOOR_M,
    WINDOW,
    relief_features,
    table_depth,
    target_footprint,
    target_mouth,
    target_window,
    trial_relief,
)
from inon.features.rgbd import RgbdFeatureError
from inon.sim.camera import SEGMENT_GRASPED, SEGMENT_TARGET
from inon.sim.runner import SimConfig, SimulatedFrames, TrialSimulator
from inon.sim.scene import Outcome
from inon.trials import Trial, pool

Dropped = tuple[Trial, Outcome, SimulatedFrames]  # a cube dropped into a bowl, as rendered


@pytest.fixture(scope="module")
def cube_in_bowl() -> Iterator[Dropped]:
    with TrialSimulator(SimConfig(width=64, height=48)) as simulator:
        yield simulator.simulate_frames("077_rubiks_cube", "024_bowl", 0)


def test_outline_is_the_target_in_the_pre_scan(cube_in_bowl: Dropped) -> None:
    trial, _, frames = cube_in_bowl
    relief = trial_relief(trial)
    assert relief.shape == (RELIEF_CHANNELS, WINDOW, WINDOW) == (len(CHANNEL_NAMES), 32, 32)
    assert relief.dtype == np.float32 and np.isfinite(relief).all()
    outline = relief[CHANNEL_NAMES.index("target_outline")] > 0.5
    rows, cols = target_window(outline)  # the window is centred on the outline already
    assert (rows, cols) == (slice(0, 32), slice(0, 32))
    target = frames.pre.segmentation == SEGMENT_TARGET
    window = target_window(target)
    target = target[window]
    assert target.sum() == (frames.pre.segmentation == SEGMENT_TARGET).sum()  # all of O_T
    overlap = (outline & target).sum() / (outline | target).sum()
    assert overlap > 0.6  # the bowl's flat rim band is the part a height threshold misses
    table = ~target & (frames.pre.segmentation[window] != SEGMENT_GRASPED)
    assert np.abs(relief[0][table]).mean() < 0.03  # the table: no relief (within 3 mm)


def test_relief_is_read_against_the_targets_rim(cube_in_bowl: Dropped) -> None:
    """Inside the outline the pre scan reads 0 at O_T's rim and below it in the bowl's mouth;
    the post scan is floored RIM_FLOOR_M below the rim, so the table gives no O_T height."""
    trial, _, _ = cube_in_bowl
    relief = trial_relief(trial)
    outline = relief[CHANNEL_NAMES.index("target_outline")] > 0.5
    below = relief[CHANNEL_NAMES.index("pre_below_rim")]
    assert below[outline].max() == pytest.approx(0.0, abs=1e-6)
    assert below[outline].min() < -0.1  # the bowl is open: its inside lies > 1 cm below the rim
    assert np.all(below[~outline] == 0.0)
    above = relief[CHANNEL_NAMES.index("post_above_rim")]
    floor = -RIM_FLOOR_M * RELIEF_SCALE
    assert above.min() >= floor - 1e-6
    assert np.mean(np.isclose(above[~outline], floor)) > 0.5  # the table, beside the bowl


def test_mouth_is_the_open_targets_inside_only() -> None:
    """The bowl's inside is walled in on all four sides (its mouth, within O_T); a closed box
    seen from the same pose has no mouth, though its near side face stands below its top."""
    mouth = CHANNEL_NAMES.index("target_mouth")
    with TrialSimulator(SimConfig(width=64, height=48)) as simulator:
        bowl_trial, _, bowl = simulator.simulate_frames("077_rubiks_cube", "024_bowl", 0)
        box_trial, _, box = simulator.simulate_frames("077_rubiks_cube", "009_gelatin_box", 0)
    bowl_relief, box_relief = trial_relief(bowl_trial), trial_relief(box_trial)
    inside = bowl_relief[mouth] > 0.5
    target = (bowl.pre.segmentation == SEGMENT_TARGET)[
        target_window(bowl.pre.segmentation == SEGMENT_TARGET)
    ]
    assert inside.sum() >= 20 and (inside & target).sum() >= 0.9 * inside.sum()
    assert np.all(bowl_relief[0][inside] < -0.1)  # over 1 cm below the rim
    assert (box.pre.segmentation == SEGMENT_TARGET).sum() > 50  # the box is in view ...
    assert box_relief[mouth].sum() == 0  # ... and has no mouth


def test_footprint_fills_a_ring_and_the_mouth_is_walled_in() -> None:
    ring = np.zeros((1, 12, 12), bool)
    ring[0, 2:10, 2:10] = True
    ring[0, 4:8, 4:8] = False  # a dish's inside, under 1 cm above the table
    footprint = target_footprint(ring)
    assert footprint[0, 2:10, 2:10].all() and footprint.sum() == 64
    relief = np.where(footprint, 0.05, 0.0)
    relief[0, 4:8, 4:8] = 0.005  # 4.5 cm below the rim on every side
    relief[0, 5, 5] = np.nan  # no valid depth: not a mouth cell
    mouth = target_mouth(relief.astype(np.float32), footprint)
    assert mouth.sum() == 15 and mouth[0, 4:8, 4:8].sum() == 15
    step = np.where(footprint, 0.05, 0.0)
    step[0, 6:10, 2:10] = 0.02  # a box's lower near face: no wall beyond it
    assert not target_mouth(step.astype(np.float32), footprint).any()


def test_change_is_where_the_object_landed(cube_in_bowl: Dropped) -> None:
    trial, outcome, frames = cube_in_bowl
    relief = trial_relief(trial)
    change = np.abs(relief[CHANNEL_NAMES.index("depth_change")])
    window = target_window(frames.pre.segmentation == SEGMENT_TARGET)
    cube = (frames.post.segmentation == SEGMENT_GRASPED)[window]
    assert outcome.label_in == 1 and cube.any()
    assert change[cube].mean() > 10 * change[~cube].mean()


def test_full_size_and_pooled_scans_agree() -> None:
    with TrialSimulator(SimConfig(full_res=True, width=640, height=480)) as simulator:
        trial, _ = simulator.simulate("077_rubiks_cube", "024_bowl", 0)
    assert np.array_equal(trial_relief(trial), trial_relief(pool(trial)))


def test_window_stays_inside_the_scan() -> None:
    outline = np.zeros((48, 64), bool)
    outline[0:3, 60:64] = True  # a target in the top right corner
    assert target_window(outline) == (slice(0, 32), slice(32, 64))
    assert target_window(np.zeros((48, 64), bool)) == (slice(8, 40), slice(16, 48))
    with pytest.raises(ValueError, match="does not fit"):
        target_window(np.zeros((20, 20), bool))


def test_bad_scans_are_refused() -> None:
    rgb = np.zeros((10, 10, 3), np.uint8)
    depth = np.ones((10, 10), np.float32)
    with pytest.raises(RgbdFeatureError, match="640x480 or 64x48"):
        relief_features(rgb, rgb, depth, depth)


def test_the_table_depth_is_each_rows_nanmedian_to_the_bit() -> None:
    """Rows with ties, missing cells and none valid, in float32 and float64."""
    rng = np.random.default_rng(3)
    dtypes: tuple[type[np.floating], ...] = (np.float32, np.float64)
    for dtype in dtypes:
        depth: np.ndarray = np.round(rng.uniform(0.4, 1.1, (3, 48, 64)), 3).astype(dtype)
        depth[rng.uniform(size=depth.shape) < 0.3] = np.nan
        depth[1, 5] = np.nan
        depth[2, :, 1:] = np.nan  # one valid cell a row
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the row with none valid
            expected = np.nanmedian(depth, axis=2, keepdims=True)
        found = table_depth(depth)
        assert found.dtype == expected.dtype and found.shape == (3, 48, 1)
        assert found.tobytes() == expected.tobytes()


def _filled_one_step_at_a_time(outline: np.ndarray) -> np.ndarray:
    free = ~outline
    reached = np.zeros_like(free)
    reached[:, [0, -1], :] = free[:, [0, -1], :]
    reached[:, :, [0, -1]] |= free[:, :, [0, -1]]
    while True:
        grown = reached.copy()
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown[:, :, 1:] |= reached[:, :, :-1]
        grown[:, :, :-1] |= reached[:, :, 1:]
        grown &= free
        if np.array_equal(grown, reached):
            return ~reached
        reached = grown


def test_the_footprint_fills_what_a_cell_by_cell_flood_from_the_border_leaves() -> None:
    """Random outlines and spirals (long winding paths to the border), several scans a batch."""
    rng = np.random.default_rng(4)
    outlines = [rng.uniform(size=(2, 48, 64)) < share for share in (0.1, 0.4, 0.6, 0.8)]
    spiral = np.zeros((1, 48, 64), bool)
    for ring in range(0, 24, 4):  # nested squares, each open at one side, alternating
        spiral[0, ring, ring : 64 - ring] = spiral[0, 47 - ring, ring : 64 - ring] = True
        spiral[0, ring : 48 - ring, ring] = spiral[0, ring : 48 - ring, 63 - ring] = True
        spiral[0, ring + 1, ring + 2 if ring % 8 else 61 - ring] = False
        spiral[0, ring, ring + 2 if ring % 8 else 61 - ring] = False
    for outline in [*outlines, spiral]:
        assert np.array_equal(target_footprint(outline), _filled_one_step_at_a_time(outline))
