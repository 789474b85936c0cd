"""The pictures the page shows beside a verdict: the pre and post colour scans on the model's
64x48 grid, and the two change channels the model reads (chromaticity change, depth change),
each as a PNG data URI. They are computed by the same RGB-D transformation as the model's
input (`inon.features.rgbd.rgbd_features`), so they show exactly what the model saw."""

from __future__ import annotations

import base64
import io

import numpy as np
from PIL import Image

from inon.features.rgbd import rgbd_features
from inon.predict import Scan
from inon.trials import POOLED_HEIGHT, POOLED_WIDTH, Trial, pool

SCALE = 5  # 64x48 cells drawn 5x5 pixels each: 320x240


def _png_uri(rgb: np.ndarray) -> str:
    image = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8), mode="RGB")
    image = image.resize((image.width * SCALE, image.height * SCALE), Image.Resampling.NEAREST)
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def _colormap(values: np.ndarray, name: str, low: float, high: float) -> np.ndarray:
    from matplotlib import colormaps  # only when a picture is asked for

    scaled = np.clip((values - low) / (high - low), 0.0, 1.0)
    return (colormaps[name](scaled)[..., :3] * 255).round().astype(np.uint8)


def _pooled_rgb(scan: Scan) -> np.ndarray:
    if scan.rgb.shape[:2] == (POOLED_HEIGHT, POOLED_WIDTH):
        return scan.rgb
    trial = Trial(
        "pre", "post", 0, scan.rgb, scan.rgb, scan.depth, scan.depth, None, None, None, "page"
    )
    return pool(trial).pre_rgb


def change_images(pre: Scan, post: Scan) -> dict[str, object]:
    """{"pre", "post", "color_change", "depth_change": PNG data URIs; "depth_range_m": the
    +/- metres the depth colours span (blue: nearer the camera after the drop)}."""
    color, depth = rgbd_features(pre.rgb, post.rgb, pre.depth, post.depth)
    chroma_change = color[3]
    depth_change = depth[0]
    changes = np.abs(depth_change[depth_change != 0])
    # A robust range: a few edge cells can change by metres and wash out the centimetres.
    limit = max(float(np.percentile(changes, 98)) if changes.size else 0.0, 1e-3)
    chroma_limit = max(float(chroma_change.max()), 1e-3)
    return {
        "pre": _png_uri(_pooled_rgb(pre)),
        "post": _png_uri(_pooled_rgb(post)),
        "color_change": _png_uri(_colormap(chroma_change, "magma", 0.0, chroma_limit)),
        "depth_change": _png_uri(_colormap(-depth_change, "RdBu", -limit, limit)),
        "depth_range_m": limit,
        "color_change_max": chroma_limit,
    }
