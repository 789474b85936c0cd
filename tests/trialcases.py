"""The tests' one trial factory: `make_trial` builds every synthetic `Trial` the tests use,
from scans they give or from random ones, and `outcome_trial` the pooled trials whose scans
show the outcome (a blob where the grasped object landed), in the scene a test module names.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inon.data import RobotPair, RobotPairs, load_robot_pairs
from inon.trials import Trial

Scans = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # pre/post RGB, pre/post depth
Patch = tuple[slice, slice]


def random_scans(height: int, width: int, seed: int) -> Scans:
    """Independent random pre and post scans (RGB, then depth in metres)."""
    rng = np.random.default_rng(seed)
    pre_rgb = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    post_rgb = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    pre_depth = rng.uniform(0.3, 1.2, size=(height, width)).astype(np.float32)
    post_depth = rng.uniform(0.3, 1.2, size=(height, width)).astype(np.float32)
    return pre_rgb, post_rgb, pre_depth, post_depth


def _scans_with_a_dark_corner(height: int, width: int, seed: int) -> Scans:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.3, 1.2, size=(2, height, width)).astype(np.float32)
    depth[:, : height // 8, : width // 8] = 0.0  # a corner without sensor returns
    pre_rgb = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    post_rgb = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    return pre_rgb, post_rgb, depth[0], depth[1]


def make_trial(
    grasped: str = "065-a_cups",
    target: str = "063-f_marbles",
    trial: int = 0,
    *,
    scans: Scans | None = None,
    height: int = 480,
    width: int = 640,
    seed: int = 0,
    label_in: int | None = 1,
    label_on: int | None = 0,
    intrinsics: tuple[float, float, float, float] | None = (615.0, 615.5, 320.5, 240.5),
    source: str = "sim:seed=0",
) -> Trial:
    """A trial of `scans` (default: random HEIGHT x WIDTH scans from `seed`, depth with a
    corner of no returns)."""
    pre_rgb, post_rgb, pre_depth, post_depth = (
        scans if scans is not None else _scans_with_a_dark_corner(height, width, seed)
    )
    return Trial(
        grasped=grasped,
        target=target,
        trial=trial,
        pre_rgb=pre_rgb,
        post_rgb=post_rgb,
        pre_depth=pre_depth,
        post_depth=post_depth,
        intrinsics=intrinsics,
        label_in=label_in,
        label_on=label_on,
        source=source,
    )


@dataclass(frozen=True)
class Blob:
    """Where the grasped object shows in the post scan: a patch, its depth change, its colour."""

    patch: Patch
    depth_change: float
    color: tuple[int, int, int]


@dataclass(frozen=True)
class Scene:
    """A 48x64 pooled scene: background colour range and depth (with a little noise), the
    target drawn in the pre scan (optional) and the blob of each outcome."""

    background: tuple[int, int]
    depth: float
    inside: Blob
    on_top: Blob
    beside: Blob
    target: Blob | None = None


def table_scene(
    background: tuple[int, int],
    depth: float,
    *,
    left: int = 0,
    on_top_change: float = -0.09,
    target: bool = True,
) -> Scene:
    """The experiments' tests' scene: a target in the middle of the table (drawn in the pre
    scan unless `target` is False), the grasped object lower inside it for IN, raising its
    top for ON, beside it otherwise; everything `left` cells to the left."""

    def cols(start: int, stop: int) -> slice:
        return slice(start - left, stop - left)

    return Scene(
        background=background,
        depth=depth,
        inside=Blob((slice(20, 28), cols(28, 36)), -0.02, (200, 40, 40)),
        on_top=Blob((slice(16, 30), cols(24, 40)), on_top_change, (40, 40, 200)),
        beside=Blob((slice(5, 12), cols(50, 60)), -0.04, (40, 200, 40)),
        target=Blob((slice(14, 34), cols(20, 44)), -0.05, (150, 150, 150)) if target else None,
    )


def outcome_pairs(
    robot: RobotPairs, in_each: Mapping[str, int], on_only: Mapping[str, int] | int
) -> list[RobotPair]:
    """Per fold (in `in_each`'s order): the first `in_each[fold]` IN pairs labelled yes, as
    many labelled no, then the first `on_only` pairs with an ON label alone."""
    chosen: list[RobotPair] = []
    for fold, count in in_each.items():
        inside = robot.get(fold, "in")
        chosen += [p for p in inside if p.label_in == 1][:count]
        chosen += [p for p in inside if p.label_in == 0][:count]
        on_count = on_only if isinstance(on_only, int) else on_only[fold]
        chosen += [p for p in robot.get(fold, "on") if p.label_in is None][:on_count]
    return chosen


# The studies' tests' Robot Pairs per fold (adaptation, robustness): half labelled IN yes,
# half no (`study_pairs`).
STUDY_PAIRS_PER_FOLD = {"train": 8, "dev": 4, "test": 4}


def study_pairs(ycb_root: Path) -> list[RobotPair]:
    """`outcome_pairs` of the paper's Robot Pairs: `STUDY_PAIRS_PER_FOLD` IN pairs per fold
    and two ON-only ones."""
    in_each = {fold: count // 2 for fold, count in STUDY_PAIRS_PER_FOLD.items()}
    return outcome_pairs(load_robot_pairs(ycb_root), in_each, on_only=2)


def outcome_trial(pair: RobotPair, trial: int, seed: int, scene: Scene) -> Trial:
    """A pooled trial of `pair` whose colour and depth change shows its outcome in `scene`
    (IN, else ON, else beside the target); a row of the post depth has no returns."""
    rng = np.random.default_rng(seed)
    pre_rgb = rng.integers(*scene.background, size=(48, 64, 3), dtype=np.uint8)
    noise = rng.normal(0, 0.002, (48, 64)).astype(np.float32)
    pre_depth = np.full((48, 64), scene.depth, np.float32) + noise
    if scene.target is not None:
        pre_rgb[scene.target.patch] = scene.target.color
        pre_depth[scene.target.patch] += scene.target.depth_change
    post_rgb, post_depth = pre_rgb.copy(), pre_depth.copy()
    blob = scene.inside if pair.label_in else scene.on_top if pair.label_on else scene.beside
    post_rgb[blob.patch] = blob.color
    post_depth[blob.patch] += blob.depth_change
    post_depth[0, :] = np.nan  # a row without sensor returns
    return pair_trial(pair, trial, (pre_rgb, post_rgb, pre_depth, post_depth), f"test:seed={seed}")


def pair_trial(pair: RobotPair, trial: int, scans: Scans, source: str) -> Trial:
    """A trial of `pair` with its labels (the robot's), from `scans` (no intrinsics)."""
    return make_trial(
        pair.grasped,
        pair.target,
        trial,
        scans=scans,
        label_in=pair.label_in,
        label_on=pair.label_on,
        intrinsics=None,
        source=source,
    )
