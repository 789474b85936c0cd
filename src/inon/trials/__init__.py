"""The trial dataset format: the one form every source of RGB-D drop scans writes.

A dataset is a directory: `index.json` ({"format": "inon-trials", "version": 1, "resolution":
"full"|"pooled", "trials": [rows]}) and one compressed `trials/<grasped>#<target>#<trial>.npz`
per trial, read lazily.
"""

from inon.trials.dataset import (
    FORMAT_VERSION,
    RESOLUTIONS,
    Resolution,
    TrialDataset,
    encode_trial,
    trial_row,
)
from inon.trials.errors import TrialsError
from inon.trials.trial import (
    POOL_FACTOR,
    POOLED_HEIGHT,
    POOLED_WIDTH,
    Intrinsics,
    Trial,
    make_key,
    normalize_depth,
    pool,
)

__all__ = [
    "FORMAT_VERSION",
    "POOLED_HEIGHT",
    "POOLED_WIDTH",
    "POOL_FACTOR",
    "RESOLUTIONS",
    "Intrinsics",
    "Resolution",
    "Trial",
    "TrialDataset",
    "TrialsError",
    "encode_trial",
    "make_key",
    "normalize_depth",
    "pool",
    "trial_row",
]
