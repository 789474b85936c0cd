"""What the camera can see of O_G: per simulated trial, from the segmentation masks.

A trial is simulated again (bit for bit the trial `inon sim run` stores: same seed, same
config) and its two scans' masks are read:

- O_T's outline: the pixels that show O_T in the pre scan (the region a detector can find
  before the drop; a container's mouth and inside are part of it);
- O_G's visible pixels in the post scan, split into those inside and outside that outline;
- O_G's unoccluded pixels: the post scan rendered again from the same pose with O_T taken
  away, so `visible_fraction` says how much of O_G the target (its walls, its rim) hides;
- the same counts on the stored 64x48 grid: a cell shows O_G when O_G covers at least half of
  its pixels, and is inside the outline when the outline covers at least half of it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from inon.parallel import ExecutorConfig
from inon.sim._pybullet import pybullet
from inon.sim.camera import SEGMENT_GRASPED, SEGMENT_TARGET
from inon.sim.errors import SimError
from inon.sim.runner import Pair, SimConfig, TrialSimulator, run_trial_jobs
from inon.sim.scene import DropScene
from inon.trials import POOLED_HEIGHT, POOLED_WIDTH

HIDDEN_POSITION = (0.0, 0.0, -50.0)  # far below the floor: out of every view


@dataclass(frozen=True)
class TrialVisibility:
    """How much of O_G one trial's post scan shows (pixels at the render size, and cells)."""

    grasped: str
    target: str
    trial: int
    label_in: int
    label_on: int
    width: int  # render size of the counts in pixels
    height: int
    grasped_pixels: int  # O_G's pixels in the post scan
    unoccluded_pixels: int  # O_G's pixels with O_T taken away (same pose)
    inside_pixels: int  # of grasped_pixels, those within O_T's pre-scan outline
    outline_pixels: int  # O_T's outline in the pre scan
    grasped_cells: int  # 64x48 cells at least half O_G
    inside_cells: int  # of them, those at least half within the outline

    @property
    def outside_pixels(self) -> int:
        return self.grasped_pixels - self.inside_pixels

    @property
    def outside_cells(self) -> int:
        return self.grasped_cells - self.inside_cells

    @property
    def visible_fraction(self) -> float:
        """Share of O_G's unoccluded silhouette that the post scan shows (1 when not seen
        even unoccluded, i.e. out of the view: nothing is hidden by O_T)."""
        if self.unoccluded_pixels == 0:
            return 1.0
        return min(1.0, self.grasped_pixels / self.unoccluded_pixels)

    def to_json(self) -> dict[str, object]:
        return asdict(self) | {
            "outside_pixels": self.outside_pixels,
            "outside_cells": self.outside_cells,
            "visible_fraction": self.visible_fraction,
        }


def cell_shares(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool at a whole multiple of 64x48 -> (48, 64) share of each cell's pixels."""
    height, width = mask.shape
    factor = height // POOLED_HEIGHT
    if factor < 1 or height != factor * POOLED_HEIGHT or width != factor * POOLED_WIDTH:
        raise ValueError(f"a mask of {width}x{height} is no whole multiple of 64x48")
    blocks = mask.reshape(POOLED_HEIGHT, factor, POOLED_WIDTH, factor)
    return blocks.mean(axis=(1, 3))


def _hide_target(scene: DropScene) -> None:
    for body, role in scene.segment_roles.items():
        if role == "target":
            pybullet.resetBasePositionAndOrientation(
                body, HIDDEN_POSITION, (0, 0, 0, 1), physicsClientId=scene.client
            )


def measure_trial(
    simulator: TrialSimulator, grasped: str, target: str, trial: int
) -> TrialVisibility:
    """Simulate one trial (as `simulate` does) and measure O_G's visibility in its post scan."""
    _, outcome, frames = simulator.simulate_frames(grasped, target, trial)
    outline = frames.pre.segmentation == SEGMENT_TARGET
    seen = frames.post.segmentation == SEGMENT_GRASPED
    _hide_target(simulator.scene)
    camera = simulator.camera_of(trial)
    _, _, alone = camera.render(simulator.scene, frames.post_pose, frames.lighting)
    seen_cells = cell_shares(seen) >= 0.5
    inside_cells = seen_cells & (cell_shares(outline) >= 0.5)
    return TrialVisibility(
        grasped=grasped,
        target=target,
        trial=trial,
        label_in=outcome.label_in,
        label_on=outcome.label_on,
        width=camera.width,
        height=camera.height,
        grasped_pixels=int(seen.sum()),
        unoccluded_pixels=int((alone == SEGMENT_GRASPED).sum()),
        inside_pixels=int((seen & outline).sum()),
        outline_pixels=int(outline.sum()),
        grasped_cells=int(seen_cells.sum()),
        inside_cells=int(inside_cells.sum()),
    )


def _visibility_task(simulator: TrialSimulator, job: tuple[str, str, int]) -> TrialVisibility:
    return measure_trial(simulator, *job)


def measure_visibility(
    pairs: Sequence[Pair],
    config: SimConfig,
    workers: int = 1,
    progress: Callable[[int], None] | None = None,
    executor: ExecutorConfig | None = None,
) -> list[TrialVisibility]:
    """`measure_trial` for `config.trials` trials of every pair, in (pair, trial) order, run
    where `executor` says (default: `workers` local processes; `inon.parallel`)."""
    if executor is None:
        if workers < 1:
            raise SimError(f"--workers must be at least 1, got {workers}")
        executor = ExecutorConfig("local", workers)
    jobs = [(g, t, i) for g, t in dict.fromkeys(pairs) for i in range(config.trials_per_pair)]
    return run_trial_jobs(_visibility_task, jobs, config, executor, progress)
