"""A two-object scene from the real simulator: a cube dropped into a bowl, with a second object
(a gelatin box, as the simulator rendered it in another trial from the same survey pose) standing
on the table beside the bowl in both scans. The box's pixels (its segmentation mask) are moved
along their rows, where the table lies at the same depth, so it stands on the table as rendered.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inon.models.ego import EgoConfig, build_ego_model
from inon.predict import Scan, save_predictor
from inon.sim.camera import SEGMENT_TARGET
from inon.sim.runner import SimConfig, TrialSimulator
from inon.trials import Trial

GRASPED, TARGET, OTHER = "077_rubiks_cube", "024_bowl", "009_gelatin_box"
SHIFT = -0.375  # the box moves by this share of the image's width (to its left side)


@dataclass(frozen=True)
class TwoObjects:
    """The cluttered trial, the same trial without the box, and where each object is."""

    cluttered: Trial
    alone: Trial
    target_pixel: tuple[float, float]  # (u, v): a pixel of the bowl
    other_pixel: tuple[float, float]  # a pixel of the box
    other_box: tuple[int, int, int, int]  # the box's bounding box (u0, v0, u1, v1)

    def scans(self) -> tuple[Scan, Scan]:
        t = self.cluttered
        return Scan(t.pre_rgb, t.pre_depth), Scan(t.post_rgb, t.post_depth)


def fresh_attention_model(folder: Path) -> Path:
    """A freshly initialised M_att model folder (IN and ON): where it looks does not depend on
    its weights."""
    config = EgoConfig(detector="attention")
    models = {"in": build_ego_model(config, 1), "on": build_ego_model(config, 2)}
    return save_predictor(folder, models)


def two_objects(*, full_res: bool) -> TwoObjects:
    """The scene at 64x48 (`full_res=False`) or 640x480."""
    width, height = (640, 480) if full_res else (64, 48)
    config = SimConfig(trials=1, full_res=full_res, width=width, height=height)
    with TrialSimulator(config) as simulator:
        trial, _, frames = simulator.simulate_frames(GRASPED, TARGET, 0)
        _, _, other = simulator.simulate_frames(GRASPED, OTHER, 0)
    shift = round(SHIFT * trial.width)
    ys, xs = np.nonzero(other.pre.segmentation == SEGMENT_TARGET)
    moved = xs + shift
    assert moved.min() >= 0, "the box must stay in the image"
    bowl = np.nonzero(frames.pre.segmentation == SEGMENT_TARGET)
    assert moved.max() < bowl[1].min(), "the box must stand apart from the bowl"
    arrays = {
        name: np.array(getattr(trial, name))
        for name in ("pre_rgb", "post_rgb", "pre_depth", "post_depth")
    }
    for which in ("pre", "post"):
        arrays[f"{which}_rgb"][ys, moved] = other.pre.rgb[ys, xs]
        arrays[f"{which}_depth"][ys, moved] = other.pre.depth[ys, xs]
    cluttered = trial.replace(**arrays)
    middle = len(ys) // 2
    row_of_bowl = len(bowl[0]) // 2
    return TwoObjects(
        cluttered=cluttered,
        alone=trial,
        target_pixel=(float(bowl[1][row_of_bowl]), float(bowl[0][row_of_bowl])),
        other_pixel=(float(moved[middle]), float(ys[middle])),
        other_box=(int(moved.min()), int(ys.min()), int(moved.max()) + 1, int(ys.max()) + 1),
    )
