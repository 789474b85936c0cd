"""Small real bags for the ingest tests, written with rosbags through inon.ingest.bagwriter."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inon.ingest.bagwriter import BagFrame, BagLayout, Storage, synthetic_frames, write_bag

HEIGHT, WIDTH = 24, 32


def frames(
    count: int = 4, seed: int = 0, height: int = HEIGHT, width: int = WIDTH
) -> list[BagFrame]:
    return list(
        synthetic_frames(count, height=height, width=width, seed=seed, period_ns=100_000_000)
    )


def bag_path(folder: Path, name: str, storage: Storage) -> Path:
    return folder / (f"{name}.bag" if storage == "ros1" else name)


def make_bag(
    folder: Path,
    name: str = "065-a_cups#063-f_marbles#3",
    storage: Storage = "ros1",
    frame_list: list[BagFrame] | None = None,
    layout: BagLayout = BagLayout(),
    intrinsics: tuple[float, float, float, float] | None = (30.0, 31.0, 15.5, 11.5),
) -> Path:
    return write_bag(
        bag_path(folder, name, storage),
        frames() if frame_list is None else frame_list,
        storage,
        layout,
        intrinsics,
    )


def expected_depth(frame: BagFrame) -> np.ndarray:
    metres = frame.depth_mm.astype(np.float32) / np.float32(1000.0)
    metres[frame.depth_mm == 0] = np.nan
    return metres
