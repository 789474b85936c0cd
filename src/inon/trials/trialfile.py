"""A trial's file: one compressed .npz holding the four arrays (pre_rgb, post_rgb, pre_depth,
post_depth) and a JSON `meta` (names, trial number, intrinsics, labels, source and, from
format version 2, the target location and domain values); written, looked at and read back."""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from inon.trials.errors import TrialsError
from inon.trials.trial import TargetLocation, Trial

FORMAT_NAME = "inon-trials"
FORMAT_VERSION = 1  # of the index, and of a trial's file without the version 2 fields
# Of a trial's file: 2 adds the optional target location and domain values to its meta; a
# trial without them is written as version 1, as before.
TRIAL_FORMAT_VERSION = 2
ARRAYS = ("pre_rgb", "post_rgb", "pre_depth", "post_depth")


def file_checksum(data: bytes) -> str:
    """The checksum an index row records for a trial file's bytes."""
    return hashlib.sha256(data).hexdigest()


def encode_trial(trial: Trial) -> bytes:
    """A trial's file as bytes (compressed .npz: the four arrays and a JSON `meta`)."""
    meta: dict[str, object] = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "grasped": trial.grasped,
        "target": trial.target,
        "trial": trial.trial,
        "intrinsics": None if trial.intrinsics is None else list(trial.intrinsics),
        "label_in": trial.label_in,
        "label_on": trial.label_on,
        "source": trial.source,
    }
    if trial.target_location is not None or trial.domains is not None:
        meta["version"] = TRIAL_FORMAT_VERSION
    if trial.target_location is not None:
        meta["target_location"] = trial.target_location.to_json()
    if trial.domains is not None:
        meta["domains"] = trial.domains
    meta_bytes = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, meta=meta_bytes, **{name: getattr(trial, name) for name in ARRAYS})
    return buffer.getvalue()


def check_version(version: object, path: Path, newest: int = FORMAT_VERSION) -> None:
    if isinstance(version, bool) or not isinstance(version, int):
        raise TrialsError(f"format version must be an integer, got {version!r}", path)
    if version > newest:
        raise TrialsError(
            f"written in trial format version {version}, newer than this inon reads "
            f"(up to {newest}); upgrade inon to read it",
            path,
        )
    if version < 1:
        raise TrialsError(f"unknown trial format version {version}", path)


def archive_problem(file: Path) -> str | None:
    """A quick look at a trial file (no decompression): None when it is in place and its
    archive is whole, else what is wrong. Catches deleted and truncated files."""
    try:
        with zipfile.ZipFile(file) as archive:
            names = set(archive.namelist())
    except FileNotFoundError:
        return "trial file is missing"
    except (OSError, zipfile.BadZipFile, ValueError) as error:
        return f"trial file is unreadable ({error})"
    missing = [name for name in (*ARRAYS, "meta") if f"{name}.npy" not in names]
    return f"trial file lacks arrays {missing}" if missing else None


def read_trial_file(file: Path) -> Trial:
    """The trial in one trial file (TrialsError naming the file when it cannot be read)."""
    try:
        with np.load(file, allow_pickle=False) as archive:
            missing = [name for name in (*ARRAYS, "meta") if name not in archive.files]
            if missing:
                raise TrialsError(f"trial file lacks arrays {missing}", file)
            arrays = {name: archive[name] for name in ARRAYS}
            meta = json.loads(archive["meta"].tobytes().decode("utf-8"))
    except FileNotFoundError:
        raise TrialsError("trial file named by the index is missing", file) from None
    except (OSError, ValueError, zipfile.BadZipFile, UnicodeDecodeError, EOFError) as error:
        raise TrialsError(f"unreadable trial file: {error}", file) from error
    if not isinstance(meta, dict):
        raise TrialsError("trial metadata is not a JSON object", file)
    check_version(meta.get("version"), file, TRIAL_FORMAT_VERSION)
    try:
        location = meta.get("target_location")
        trial = Trial(
            grasped=meta["grasped"],
            target=meta["target"],
            trial=meta["trial"],
            intrinsics=None if meta["intrinsics"] is None else tuple(meta["intrinsics"]),
            label_in=meta["label_in"],
            label_on=meta["label_on"],
            source=meta["source"],
            target_location=None if location is None else TargetLocation.from_json(location),
            domains=meta.get("domains"),
            **arrays,
        )
    except KeyError as error:
        raise TrialsError(f"trial metadata lacks {error}", file) from error
    except TrialsError as error:
        raise TrialsError(error.reason, file) from error
    return trial
