"""Sample trials for the page: the simulator runs the drop of a chosen pair on request and
gives back its pre and post scans as files the page then uploads (colour PNG, depth as a
16-bit PNG in millimetres), as a user's own scans would be.

The simulator (PyBullet) is built on first use and kept; one trial at a time (a lock), as a
PyBullet scene is not safe to share between threads. A trial is seeded by (seed, pair, trial
number) alone, so the same request always gives the same scans.
"""

from __future__ import annotations

import base64
import io
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from inon.data import load_robot_pairs
from inon.errors import InonError
from inon.serve.errors import ServeError
from inon.trials import Trial

MAX_TRIAL = 99


def png_bytes(array: np.ndarray) -> bytes:
    """A PNG of an HxWx3 uint8 image or an HxW uint16 depth map (millimetres)."""
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(array)).save(buffer, format="PNG")
    return buffer.getvalue()


def depth_millimetres(depth_m: np.ndarray) -> np.ndarray:
    """Float metres (NaN invalid) -> uint16 millimetres (0 invalid), as a depth camera sends."""
    millimetres = np.nan_to_num(np.asarray(depth_m, np.float64) * 1000.0, nan=0.0)
    return np.clip(np.rint(millimetres), 0, 65535).astype(np.uint16)


@dataclass
class SampleTrials:
    """Simulated sample trials, pooled to the robot's 64x48 cells (as `inon sim run` stores
    them) or full 640x480 frames (`full_res`)."""

    seed: int = 0
    full_res: bool = False
    root: Path | None = None

    def __post_init__(self) -> None:
        self._lock = threading.Lock()
        self._simulator: Any = None
        self._pairs: list[dict[str, object]] | None = None

    def pairs(self) -> list[dict[str, object]]:
        """The paper's Robot Pairs (the pairs the real robot dropped), with its labels."""
        if self._pairs is None:
            robot = load_robot_pairs(self.root)
            self._pairs = [
                {
                    "grasped": p.grasped,
                    "target": p.target,
                    "fold": p.fold,
                    "robot_in": p.label_in,
                    "robot_on": p.label_on,
                }
                for p in robot.pairs
            ]
        return self._pairs

    def simulate(self, grasped: str, target: str, trial: int = 0) -> Trial:
        if not 0 <= trial <= MAX_TRIAL:
            raise ServeError(f"trial must be between 0 and {MAX_TRIAL}, got {trial}")
        with self._lock:
            try:
                if self._simulator is None:
                    # pybullet loads with the first sample, not with the service.
                    from inon.sim.runner import SimConfig, TrialSimulator

                    config = SimConfig(trials=1, seed=self.seed, full_res=self.full_res)
                    self._simulator = TrialSimulator(config)
                result, _ = self._simulator.simulate(grasped, target, trial)
            except InonError as error:
                raise ServeError(f"cannot simulate {grasped} -> {target}: {error}") from error
        return result

    def sample(self, grasped: str, target: str, trial: int = 0) -> dict[str, object]:
        """A simulated trial as the page uploads it: PNG files as base64 data URIs."""
        result = self.simulate(grasped, target, trial)

        def uri(data: bytes) -> str:
            return "data:image/png;base64," + base64.b64encode(data).decode("ascii")

        return {
            "grasped": result.grasped,
            "target": result.target,
            "trial": result.trial,
            "source": result.source,
            "simulated_in": result.label_in,
            "simulated_on": result.label_on,
            "width": result.width,
            "height": result.height,
            "files": {
                "pre_color": uri(png_bytes(result.pre_rgb)),
                "pre_depth": uri(png_bytes(depth_millimetres(result.pre_depth))),
                "post_color": uri(png_bytes(result.post_rgb)),
                "post_depth": uri(png_bytes(depth_millimetres(result.post_depth))),
            },
        }

    def close(self) -> None:
        with self._lock:
            if self._simulator is not None:
                self._simulator.close()
                self._simulator = None
