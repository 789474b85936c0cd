"""The paper's RGB-D transformation: one function, used by training and by inference alike.

From a drop trial's pre- and post-manipulation scans it computes, on the 64x48 grid that the
paper pools 640x480 frames to (10x10 blocks, invalid depth ignored: `inon.trials.pool`):

- colour input, 4 channels (4, 48, 64): the post scan's chromaticity r, g, b (each pixel's RGB
  divided by its sum, so lighting intensity drops out and hue stays), then the L2 distance
  between the pre and post chromaticity vectors (one channel that moves when a pixel's colour
  changes in any direction; subtracting channels separately would treat them as independent);
- depth input, 1 channel (1, 48, 64): post minus pre depth, in metres.

Pooling happens first and chromaticity is taken of the pooled colour, so a trial stored full
size and the same trial stored pooled give the same features.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from inon.errors import InonError
from inon.features.errors import FeatureError
from inon.trials import POOL_FACTOR, POOLED_HEIGHT, POOLED_WIDTH, Trial, pool_frame

COLOR_CHANNELS = 4
DEPTH_CHANNELS = 1
FULL_HEIGHT = POOLED_HEIGHT * POOL_FACTOR
FULL_WIDTH = POOLED_WIDTH * POOL_FACTOR
_SUPPORTED_SIZES = ((POOLED_HEIGHT, POOLED_WIDTH), (FULL_HEIGHT, FULL_WIDTH))


class RgbdFeatureError(FeatureError):
    """Scans that the RGB-D transformation cannot take (wrong size, type or layout)."""


def chromaticity(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) colours -> (..., 3) float32 r, g, b with r + g + b = 1.

    A black pixel (sum 0) has no hue; it gets the neutral (1/3, 1/3, 1/3), which keeps the
    values finite and makes a pixel that goes black read as a change only if it had a colour.
    """
    values = np.asarray(rgb, dtype=np.float32)
    total = values.sum(axis=-1, keepdims=True)
    neutral = np.float32(1.0 / 3.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, values / total, neutral).astype(np.float32)


def pooled_scans(
    pre_rgb: np.ndarray, post_rgb: np.ndarray, pre_depth: np.ndarray, post_depth: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Validate one trial's four frames and pool them to 64x48 when they are 640x480."""
    size = tuple(np.shape(pre_rgb)[:2])
    if size not in _SUPPORTED_SIZES:
        raise RgbdFeatureError(
            f"scans must be {FULL_WIDTH}x{FULL_HEIGHT} or {POOLED_WIDTH}x{POOLED_HEIGHT} "
            f"(WxH), got pre_rgb of shape {np.shape(pre_rgb)}"
        )
    try:
        # Trial validates dtypes, layouts and equal sizes, and turns 0/inf depth into NaN.
        trial = Trial(
            grasped="pre",
            target="post",
            trial=0,
            pre_rgb=np.asarray(pre_rgb),
            post_rgb=np.asarray(post_rgb),
            pre_depth=np.asarray(pre_depth),
            post_depth=np.asarray(post_depth),
            intrinsics=None,
            label_in=None,
            label_on=None,
            source="rgbd_features",
        )
    except InonError as error:
        raise RgbdFeatureError(f"bad scans for the RGB-D features: {error.reason}") from error
    if size == (FULL_HEIGHT, FULL_WIDTH):
        pre_rgb, pre_depth = pool_frame(trial.pre_rgb, trial.pre_depth, POOL_FACTOR)
        post_rgb, post_depth = pool_frame(trial.post_rgb, trial.post_depth, POOL_FACTOR)
        return pre_rgb, post_rgb, pre_depth, post_depth
    return trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth


def _features_from_pooled(
    pre_rgb: np.ndarray, post_rgb: np.ndarray, pre_depth: np.ndarray, post_depth: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pooled (N, 48, 64, 3) colours and (N, 48, 64) depths -> (N,4,48,64), (N,1,48,64)."""
    pre_chroma = chromaticity(pre_rgb)
    post_chroma = chromaticity(post_rgb)
    distance = np.sqrt(np.square(post_chroma - pre_chroma).sum(axis=-1, keepdims=True))
    color = np.concatenate([post_chroma, distance], axis=-1).transpose(0, 3, 1, 2)
    # A cell with no valid depth in either scan carries no evidence of change: 0, "no change",
    # rather than NaN (which would poison the convolutions) or a made-up depth.
    difference = np.asarray(post_depth, np.float32) - np.asarray(pre_depth, np.float32)
    depth = np.where(np.isnan(difference), np.float32(0.0), difference)[:, None]
    return np.ascontiguousarray(color, dtype=np.float32), np.ascontiguousarray(depth, np.float32)


def rgbd_features(
    pre_rgb: np.ndarray, post_rgb: np.ndarray, pre_depth: np.ndarray, post_depth: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's RGB-D input for one trial.

    pre_rgb, post_rgb: HxWx3 uint8; pre_depth, post_depth: HxW float metres (NaN, 0 or inf =
    invalid), with HxW either 480x640 (pooled here by 10x10) or the already pooled 48x64.
    Returns (color (4, 48, 64) float32, depth (1, 48, 64) float32); see the module docstring.
    """
    pooled = pooled_scans(pre_rgb, post_rgb, pre_depth, post_depth)
    color, depth = _features_from_pooled(*(array[None] for array in pooled))
    return color[0], depth[0]


def trial_features(trial: Trial) -> tuple[np.ndarray, np.ndarray]:
    """`rgbd_features` of a Trial (full size or pooled)."""
    return rgbd_features(trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth)


def rgbd_features_batch(
    pre_rgb: np.ndarray | Sequence[np.ndarray],
    post_rgb: np.ndarray | Sequence[np.ndarray],
    pre_depth: np.ndarray | Sequence[np.ndarray],
    post_depth: np.ndarray | Sequence[np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """`rgbd_features` of N trials: (N, H, W, 3) colours and (N, H, W) depths (or sequences of
    per-trial arrays, which may mix 640x480 and 64x48) -> (N, 4, 48, 64), (N, 1, 48, 64)."""
    counts = {len(pre_rgb), len(post_rgb), len(pre_depth), len(post_depth)}
    if len(counts) != 1:
        raise RgbdFeatureError(
            f"batch inputs differ in length: pre_rgb {len(pre_rgb)}, post_rgb {len(post_rgb)}, "
            f"pre_depth {len(pre_depth)}, post_depth {len(post_depth)}"
        )
    pooled = [
        pooled_scans(*scans) for scans in zip(pre_rgb, post_rgb, pre_depth, post_depth, strict=True)
    ]
    return rgbd_features_of_pooled(pooled)


PooledScans = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # as `pooled_scans` gives


def rgbd_features_of_pooled(pooled: Sequence[PooledScans]) -> tuple[np.ndarray, np.ndarray]:
    """`rgbd_features_batch` of N trials already through `pooled_scans` (a predictor pools a
    trial once for both of M_att's inputs) -> (N, 4, 48, 64), (N, 1, 48, 64)."""
    if not pooled:
        return (
            np.zeros((0, COLOR_CHANNELS, POOLED_HEIGHT, POOLED_WIDTH), np.float32),
            np.zeros((0, DEPTH_CHANNELS, POOLED_HEIGHT, POOLED_WIDTH), np.float32),
        )
    stacked = [np.stack([scans[part] for scans in pooled]) for part in range(4)]
    return _features_from_pooled(*stacked)


def trials_features(trials: Sequence[Trial]) -> tuple[np.ndarray, np.ndarray]:
    """`rgbd_features` of N Trials -> (N, 4, 48, 64), (N, 1, 48, 64) float32."""
    return rgbd_features_batch(
        [t.pre_rgb for t in trials],
        [t.post_rgb for t in trials],
        [t.pre_depth for t in trials],
        [t.post_depth for t in trials],
    )
