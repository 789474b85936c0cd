"""Millimetres to metres: the one unit conversion of every path into inon (scan files, uploads,
bags, ROS frames), float32(mm) / float32(1000), one correctly rounded IEEE division (see
`inon.ingest.scans`)."""

from __future__ import annotations

import numpy as np

from inon.trials.trial import normalize_depth

MILLIMETRES_PER_METRE = np.float32(1000.0)


def metres_from_millimetres(millimetres: np.ndarray) -> np.ndarray:
    """HxW float32 metres (NaN where 0: no return) from integer millimetres: the one unit
    conversion of every path (see the module doc)."""
    return normalize_depth(np.asarray(millimetres).astype(np.float32) / MILLIMETRES_PER_METRE)
