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
    from inon.choices import RESOLUTIONS, Resolution
    from inon.trials.dataset import TrialDataset
    from inon.trials.index import trial_row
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
        pool_frame,
    )
    from inon.trials.trialfile import FORMAT_VERSION, encode_trial

_LAZY = {
    "FORMAT_VERSION": "inon.trials.trialfile",
    "RESOLUTIONS": "inon.choices",
    "Resolution": "inon.choices",
    "TrialDataset": "inon.trials.dataset",
    "encode_trial": "inon.trials.trialfile",
    "trial_row": "inon.trials.index",
    "POOL_FACTOR": "inon.trials.trial",
    "POOLED_HEIGHT": "inon.trials.trial",
    "POOLED_WIDTH": "inon.trials.trial",
    "Intrinsics": "inon.trials.trial",
    "TargetLocation": "inon.trials.trial",
    "Trial": "inon.trials.trial",
    "make_key": "inon.trials.trial",
    "normalize_depth": "inon.trials.trial",
    "pool": "inon.trials.trial",
    "pool_frame": "inon.trials.trial",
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
    "pool_frame",
    "trial_row",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
