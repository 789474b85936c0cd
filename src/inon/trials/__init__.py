"""The trial dataset format: the one form every source of RGB-D drop scans writes.

A dataset is a directory: `index.json` ({"format": "inon-trials", "version": 1, "resolution":
"full"|"pooled", "trials": [rows]}) and one compressed `trials/<grasped>#<target>#<trial>.npz`
per trial, read lazily.

The names below are imported on first use (PEP 562): `inon.trials.cli`, which every
`inon trials ... --help` imports, then loads no numpy through this package.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from inon.trials.errors import TrialsError

if TYPE_CHECKING:
    from inon.trials.dataset import (
        FORMAT_VERSION,
        RESOLUTIONS,
        Resolution,
        TrialDataset,
        encode_trial,
        trial_row,
    )
    from inon.trials.trial import (
        POOL_FACTOR,
        POOLED_HEIGHT,
        POOLED_WIDTH,
        Intrinsics,
        TargetLocation,
        Trial,
        make_key,
        normalize_depth,
        pool,
    )

_LAZY = {
    "FORMAT_VERSION": "inon.trials.dataset",
    "RESOLUTIONS": "inon.trials.dataset",
    "Resolution": "inon.trials.dataset",
    "TrialDataset": "inon.trials.dataset",
    "encode_trial": "inon.trials.dataset",
    "trial_row": "inon.trials.dataset",
    "POOL_FACTOR": "inon.trials.trial",
    "POOLED_HEIGHT": "inon.trials.trial",
    "POOLED_WIDTH": "inon.trials.trial",
    "Intrinsics": "inon.trials.trial",
    "TargetLocation": "inon.trials.trial",
    "Trial": "inon.trials.trial",
    "make_key": "inon.trials.trial",
    "normalize_depth": "inon.trials.trial",
    "pool": "inon.trials.trial",
}

__all__ = [
    "FORMAT_VERSION",
    "POOLED_HEIGHT",
    "POOLED_WIDTH",
    "POOL_FACTOR",
    "RESOLUTIONS",
    "Intrinsics",
    "Resolution",
    "TargetLocation",
    "Trial",
    "TrialDataset",
    "TrialsError",
    "encode_trial",
    "make_key",
    "normalize_depth",
    "pool",
    "trial_row",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
