"""Synthetic trials for the tests of inon.trials."""

from __future__ import annotations

import numpy as np

from inon.trials import Trial


def make_trial(
    grasped: str = "065-a_cups",
    target: str = "063-f_marbles",
    trial: int = 0,
    height: int = 480,
    width: int = 640,
    seed: int = 0,
    label_in: int | None = 1,
    label_on: int | None = 0,
    intrinsics: tuple[float, float, float, float] | None = (615.0, 615.5, 320.5, 240.5),
    source: str = "sim:seed=0",
) -> Trial:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.3, 1.2, size=(2, height, width)).astype(np.float32)
    depth[:, : height // 8, : width // 8] = 0.0  # a corner without sensor returns
    return Trial(
        grasped=grasped,
        target=target,
        trial=trial,
        pre_rgb=rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8),
        post_rgb=rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8),
        pre_depth=depth[0],
        post_depth=depth[1],
        intrinsics=intrinsics,
        label_in=label_in,
        label_on=label_on,
        source=source,
    )
