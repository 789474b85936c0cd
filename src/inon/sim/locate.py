"""The true target location of a simulated trial: O_T's centre (the middle of its bounding
box) in the pre scan's camera frame and as a pixel, and the box of its visible pixels, in the
full-size colour image (the 640x480 stream a pooled set is rendered at half of)."""

from __future__ import annotations

import numpy as np

from inon.sim._pybullet import pybullet
from inon.sim.camera import SEGMENT_TARGET, Camera, CameraPose
from inon.sim.scene import DropScene
from inon.trials.trial import TargetLocation


def target_location(
    scene: DropScene,
    camera: Camera,
    pose: CameraPose,
    segmentation: np.ndarray,
    full_size: tuple[int, int],
) -> TargetLocation | None:
    """Where O_T is in a frame `camera` took from `pose` (its `segmentation`), in the pixels of
    an image of `full_size` (width, height) with the same field of view; None when O_T's
    centre is behind the camera."""
    low, high = pybullet.getAABB(scene.bodies["target"].body_id, physicsClientId=scene.client)
    centre = (np.array(low) + np.array(high)) / 2
    right, down, forward = camera.axes(pose)
    offset = centre - np.array(pose.eye)
    point = (float(offset @ right), float(offset @ down), float(offset @ forward))
    if point[2] <= 0:
        return None
    scale = full_size[0] / camera.width
    fx, fy, cx, cy = camera.intrinsics
    # Pixel centres: full-size (u + 0.5) = scale * (rendered u + 0.5).
    u = (fx * point[0] / point[2] + cx + 0.5) * scale - 0.5
    v = (fy * point[1] / point[2] + cy + 0.5) * scale - 0.5
    rows, cols = np.nonzero(segmentation == SEGMENT_TARGET)
    box = None
    if len(rows):
        box = (
            float(cols.min()) * scale,
            float(rows.min()) * scale,
            float(cols.max() + 1) * scale,
            float(rows.max() + 1) * scale,
        )
    return TargetLocation(pixel=(u, v), box=box, point_m=point, image_size=full_size)
