"""The target-relative RGB-D input of the attention model (`inon.models.ego_attention`).

The paper's input (`inon.features.rgbd`) gives the post scan's colour and the change between
the scans. What decides IN / ON is *where* O_G came to rest relative to O_T: inside its
outline, below its rim, above its top, or beside it on the table. This input makes that
explicit, from the same two scans (pooled to 64x48 first, as the paper's):

- the table's depth in each image row of each scan, estimated as the median of the row's
  valid depths (the objects fill a minority of any row; the camera's pitch changes the
  table's depth along the rows, hardly along a row);
- relief: how far in front of its scan's table each cell is (table depth minus depth), in
  the pre scan (O_T alone) and the post scan; O_T's rim is the highest relief of its outline
  in the pre scan. Both enter relative to the rim (metres x 10): the pre scan's inside the
  outline (0 on a flat top, negative inside an open container's mouth: whether O_T can hold
  anything at all), and the post scan's everywhere, floored RIM_FLOOR_M below the rim (is O_G
  below O_T's rim or above it; how tall O_T stands, by which the six training containers are
  told apart, is not given);
- the depth change (post minus pre relief's negative: post minus pre depth with the re-scan's
  tilt taken out, metres x 10) and the colour change (the distance between the pre and post
  chromaticities, as in the paper's colour input);
- O_T's footprint found in the pre scan: cells standing more than 1 cm in front of the table,
  with the holes such a ring leaves filled (a plate's or a skillet's dish lies less than 1 cm
  above the table, so only its rim stands out; what lies within the rim is the target's too);
- O_T's mouth, from the pre scan alone: the cells of the footprint lying at least
  MOUTH_MIN_DEPTH_M below the highest relief of the footprint in each of the four directions
  along their row and column (left, right, above, below). A cup's or a glass's inside, or a
  dish, is walled in on all four sides; the top of a closed can or box is not (from the survey
  pose its near side face stands lower than its top, with nothing higher beyond it). Whether
  O_T can hold anything, and where, is then in the input, not in what O_T looks like.

Then the attention: the window of WINDOW x WINDOW cells (about 23 cm square from the survey
pose) centred on the footprint's centre in the pre scan (the middle of the scan when no outline
is found), kept inside the scan. Six channels (6, 32, 32), float32; a cell without valid depth
reads 0 (no relief, no change).
No colour of either object enters: the test fold's objects are new, and a colour is what a
network memorises a training object by.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

from inon.features.rgbd import RgbdFeatureError, chromaticity, pooled_scans
from inon.trials import Trial

RELIEF_CHANNELS = 6
RELIEF_SCALE = 10.0  # metres -> decimetres: values of order 1 for the convolutions
OUTLINE_MIN_HEIGHT_M = 0.01
RIM_FLOOR_M = 0.03  # the post scan's relief is read down to this far below O_T's rim
MOUTH_MIN_DEPTH_M = 0.01  # a mouth cell lies this far below O_T's relief on all four sides
CHANNEL_NAMES = (
    "pre_below_rim",
    "post_above_rim",
    "depth_change",
    "color_change",
    "target_outline",
    "target_mouth",
)
WINDOW = 32  # cells of the window around O_T


def table_depth(depth: np.ndarray) -> np.ndarray:
    """(N, H, W) depths (NaN invalid) -> (N, H, 1): each row's median valid depth (NaN when
    a row has none)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN row is NaN, silently
        return np.nanmedian(depth, axis=2, keepdims=True)


def _relief_from_pooled(
    pre_rgb: np.ndarray, post_rgb: np.ndarray, pre_depth: np.ndarray, post_depth: np.ndarray
) -> np.ndarray:
    """Pooled (N, 48, 64, 3) colours and (N, 48, 64) depths -> (N, 6, 32, 32)."""
    pre_depth = np.asarray(pre_depth, np.float32)
    post_depth = np.asarray(post_depth, np.float32)
    # Each scan against its own table: the arm's re-scan wobble tilts the whole post scan by a
    # few millimetres (a ramp along the columns), which the row medians take out.
    pre_relief = table_depth(pre_depth) - pre_depth
    post_relief = table_depth(post_depth) - post_depth
    change = pre_relief - post_relief  # post minus pre depth, with the wobble taken out
    color = np.sqrt(np.square(chromaticity(post_rgb) - chromaticity(pre_rgb)).sum(axis=-1))
    footprint = target_footprint(pre_relief > OUTLINE_MIN_HEIGHT_M)
    outline = footprint.astype(np.float32)
    mouth = target_mouth(pre_relief, footprint).astype(np.float32)
    rim = rim_height(pre_relief, footprint)
    pre_below = np.where(footprint, pre_relief - rim, 0.0)
    post_above = np.maximum(post_relief - rim, -RIM_FLOOR_M)  # NaN stays NaN
    scale = np.float32(RELIEF_SCALE)
    stacked = np.stack(
        [pre_below * scale, post_above * scale, change * scale, color, outline, mouth], axis=1
    )
    stacked = np.nan_to_num(stacked, nan=0.0)
    windows = [
        stacked[i, :, rows, cols] for i, (rows, cols) in enumerate(map(target_window, outline))
    ]
    return np.ascontiguousarray(np.stack(windows), dtype=np.float32)


def target_footprint(outline: np.ndarray) -> np.ndarray:
    """(N, H, W) cells standing out of the table -> the same with each scan's enclosed holes
    filled (a ring's inside is the ring's object's): every cell is in the footprint but those
    the scan's border reaches through cells outside the outline (4-connected)."""
    outline = np.asarray(outline, bool)
    free = ~outline
    reached = np.zeros_like(free)
    reached[:, [0, -1], :] = free[:, [0, -1], :]
    reached[:, :, [0, -1]] |= free[:, :, [0, -1]]
    while True:  # grow the border's reach one cell a step, through free cells only
        grown = reached.copy()
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown[:, :, 1:] |= reached[:, :, :-1]
        grown[:, :, :-1] |= reached[:, :, 1:]
        grown &= free
        if np.array_equal(grown, reached):
            return ~reached
        reached = grown


def target_mouth(
    relief: np.ndarray, footprint: np.ndarray, depth: float = MOUTH_MIN_DEPTH_M
) -> np.ndarray:
    """(N, H, W) relief (NaN invalid) and footprint -> (N, H, W) bool: footprint cells lying at
    least `depth` below the footprint's highest relief to their left, right, above and below
    (a cell without valid depth is not one)."""
    walled = np.where(footprint & np.isfinite(relief), relief, -np.inf)
    left = np.maximum.accumulate(walled, axis=2)
    right = np.maximum.accumulate(walled[:, :, ::-1], axis=2)[:, :, ::-1]
    above = np.maximum.accumulate(walled, axis=1)
    below = np.maximum.accumulate(walled[:, ::-1], axis=1)[:, ::-1]
    wall = np.minimum(np.minimum(left, right), np.minimum(above, below))
    with np.errstate(invalid="ignore"):
        return footprint & np.isfinite(relief) & (relief <= wall - depth)


def rim_height(relief: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """(N, H, W) relief and outline -> (N, 1, 1): the highest relief within each outline (0
    without one)."""
    masked = np.where(outline, np.nan_to_num(relief, nan=0.0), -np.inf).reshape(len(relief), -1)
    rim = masked.max(axis=1) if masked.shape[1] else np.zeros(len(relief))
    return np.where(np.isfinite(rim), rim, 0.0).astype(np.float32)[:, None, None]


def target_window(outline: np.ndarray, size: int = WINDOW) -> tuple[slice, slice]:
    """Rows and columns of the size x size window centred on the outline's centre (the scan's
    middle without one), moved inside the (H, W) scan."""
    height, width = outline.shape
    if size > min(height, width):
        raise ValueError(f"a {size}-cell window does not fit a {width}x{height} scan")
    ys, xs = np.nonzero(outline)
    centre_y = float(ys.mean()) if len(ys) else (height - 1) / 2
    centre_x = float(xs.mean()) if len(xs) else (width - 1) / 2
    top = int(np.clip(round(centre_y - (size - 1) / 2), 0, height - size))
    left = int(np.clip(round(centre_x - (size - 1) / 2), 0, width - size))
    return slice(top, top + size), slice(left, left + size)


def relief_features(
    pre_rgb: np.ndarray, post_rgb: np.ndarray, pre_depth: np.ndarray, post_depth: np.ndarray
) -> np.ndarray:
    """The target-relative input of one trial: scans as `inon.features.rgbd.rgbd_features`
    takes them (480x640 or 48x64) -> (6, 32, 32) float32."""
    pooled = pooled_scans(pre_rgb, post_rgb, pre_depth, post_depth)
    return _relief_from_pooled(*(array[None] for array in pooled))[0]


def trial_relief(trial: Trial) -> np.ndarray:
    """`relief_features` of a Trial (full size or pooled)."""
    return relief_features(trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth)


def relief_features_batch(
    pre_rgb: Sequence[np.ndarray],
    post_rgb: Sequence[np.ndarray],
    pre_depth: Sequence[np.ndarray],
    post_depth: Sequence[np.ndarray],
) -> np.ndarray:
    """`relief_features` of N trials (per-trial arrays, 640x480 or 64x48) -> (N, 6, 32, 32)."""
    if not len(pre_rgb) == len(post_rgb) == len(pre_depth) == len(post_depth):
        raise RgbdFeatureError("batch inputs differ in length")
    if not len(pre_rgb):
        return np.zeros((0, RELIEF_CHANNELS, WINDOW, WINDOW), np.float32)
    return np.stack(
        [
            relief_features(*scans)
            for scans in zip(pre_rgb, post_rgb, pre_depth, post_depth, strict=True)
        ]
    )


def trials_relief(trials: Sequence[Trial]) -> np.ndarray:
    """`relief_features` of N Trials -> (N, 6, 32, 32) float32."""
    return relief_features_batch(
        [t.pre_rgb for t in trials],
        [t.post_rgb for t in trials],
        [t.pre_depth for t in trials],
        [t.post_depth for t in trials],
    )
