"""Ingest the paper's downsampled trial files (JSON) into a pooled trial dataset.

A file maps "(OBJA, OBJB)" to trials: {"TRIAL": {"t0_depthmap": 48x64, "t1_depthmap": 48x64,
"t0_rgbmap": 3x48x64, "t1_rgbmap": 3x48x64, "center_point": [x, y]}}; t0 is the pre scan and
t1 the post scan, each the 640x480 frame average-pooled by 10x10.

Depth units: the maps are taken to hold the average of the raw 16UC1 depth, in millimetres
(values in the hundreds for a table top 0.5-1 m away), so depth = value * depth_scale with
depth_scale = 0.001 by default; 0 and NaN become NaN (no return). A trial whose valid depth
would lie outside 5 cm - 20 m is refused with a hint to set the scale. RGB maps hold 0-255
averages and are rounded to uint8. Object names, typed by hand, go through
`resolve_typed_name`. Intrinsics are unknown (None), labels are not in these files, and
`center_point` (a pixel position in the full frame; its use upstream is undocumented) is
not kept.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from inon.ingest.errors import IngestError
from inon.ingest.report import IngestReport, Skipped
from inon.ingest.topics import DEFAULT_DEPTH_SCALE
from inon.objects.errors import NameResolutionError
from inon.objects.names import resolve_typed_name
from inon.trials import POOLED_HEIGHT, POOLED_WIDTH, Trial, TrialDataset, TrialsError, make_key

PLAUSIBLE_DEPTH_M = (0.05, 20.0)
_PAIR_KEY = re.compile(r"^\s*\(\s*(?P<grasped>[^,]+?)\s*,\s*(?P<target>[^,]+?)\s*\)\s*$")


def parse_pair_key(key: str) -> tuple[str, str]:
    """'(065-a_cups, 063-f_marbles)' or "('a', 'b')" -> ('065-a_cups', '063-f_marbles')."""
    match = _PAIR_KEY.match(key)
    if match is None:
        raise IngestError(f"pair key {key!r} is not of the form '(OBJA, OBJB)'")
    return match["grasped"].strip("'\" "), match["target"].strip("'\" ")


def _array(entry: dict[str, object], name: str, shape: tuple[int, ...]) -> np.ndarray:
    if name not in entry:
        raise IngestError(f"lacks {name!r} (has {', '.join(sorted(entry)) or 'nothing'})")
    try:
        array = np.asarray(entry[name], dtype=np.float64)
    except (ValueError, TypeError) as error:
        raise IngestError(f"{name} is not a numeric array of shape {shape} ({error})") from None
    if array.shape != shape:
        raise IngestError(f"{name} has shape {array.shape}, expected {shape}")
    return array


def _rgb(entry: dict[str, object], name: str) -> np.ndarray:
    channels_first = _array(entry, name, (3, POOLED_HEIGHT, POOLED_WIDTH))
    if not np.isfinite(channels_first).all():
        raise IngestError(f"{name} holds NaN or infinite values")
    low, high = float(channels_first.min()), float(channels_first.max())
    if low < 0 or high > 255:
        raise IngestError(f"{name} values span {low:g}..{high:g}, outside 0..255")
    if 0 < high <= 1.0:
        raise IngestError(
            f"{name} values are all within 0..1: they look normalised, expected 0..255 averages"
        )
    return np.rint(channels_first.transpose(1, 2, 0)).astype(np.uint8)


def _depth(entry: dict[str, object], name: str, depth_scale: float) -> np.ndarray:
    raw = _array(entry, name, (POOLED_HEIGHT, POOLED_WIDTH))
    metres = raw * depth_scale
    valid = np.isfinite(metres) & (metres > 0)
    if not valid.any():
        raise IngestError(f"{name} has no valid depth (all zero or NaN)")
    median = float(np.median(metres[valid]))
    low, high = PLAUSIBLE_DEPTH_M
    if not low <= median <= high:
        raise IngestError(
            f"{name} median depth {median:g} m (raw {median / depth_scale:g}) is implausible "
            f"with --depth-scale {depth_scale:g}; set the scale that turns the maps into metres"
        )
    return np.where(valid, metres, np.nan).astype(np.float32)


def legacy_trial(
    entry: object,
    grasped: str,
    target: str,
    trial: int,
    source: str,
    depth_scale: float = DEFAULT_DEPTH_SCALE,
) -> Trial:
    """One trial from its JSON entry (IngestError naming the problem if it is malformed)."""
    if not isinstance(entry, dict):
        raise IngestError(f"trial entry is a {type(entry).__name__}, expected an object")
    try:
        return Trial(
            grasped,
            target,
            trial,
            pre_rgb=_rgb(entry, "t0_rgbmap"),
            post_rgb=_rgb(entry, "t1_rgbmap"),
            pre_depth=_depth(entry, "t0_depthmap", depth_scale),
            post_depth=_depth(entry, "t1_depthmap", depth_scale),
            intrinsics=None,
            label_in=None,
            label_on=None,
            source=source,
        )
    except TrialsError as error:
        raise IngestError(error.reason) from error


def _load_json(path: Path) -> dict[str, object]:
    try:
        with path.open("rb") as handle:
            document = json.load(handle)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise IngestError(f"unreadable JSON: {error}", path) from error
    if not isinstance(document, dict):
        raise IngestError(
            f"top level is a {type(document).__name__}, expected an object "
            'mapping "(OBJA, OBJB)" to trials',
            path,
        )
    return document


def ingest_legacy_json(
    files: Sequence[Path],
    out: Path,
    names: Sequence[str],
    depth_scale: float = DEFAULT_DEPTH_SCALE,
    on_file: Callable[[str, int], None] | None = None,
) -> IngestReport:
    """Merge trial JSON files into the pooled dataset `out` (created if missing).

    A trial key given by two files is kept from the first and reported for the second.
    `on_file(path, trials_in_file)` is called after each file is written.
    """
    if not (depth_scale > 0 and np.isfinite(depth_scale)):
        raise IngestError(f"--depth-scale must be a positive number, got {depth_scale}")
    dataset = TrialDataset.create(out, resolution="pooled", exist_ok=True)
    report = IngestReport(dataset=out)
    first_file_of: dict[str, Path] = {}
    for path in files:
        try:
            document = _load_json(path)
        except IngestError as error:
            report.skipped.append(Skipped(str(path), error.reason))
            if on_file is not None:
                on_file(str(path), 0)
            continue
        trials = _file_trials(document, path, names, depth_scale, first_file_of, report)
        new = [trial for trial in trials if trial.key not in dataset]
        report.already_present += [trial.key for trial in trials if trial.key in dataset]
        dataset.add_many(new)  # one index write per file
        report.added += [trial.key for trial in new]
        if on_file is not None:
            on_file(str(path), len(trials))
    return report


def _file_trials(
    document: dict[str, object],
    path: Path,
    names: Sequence[str],
    depth_scale: float,
    first_file_of: dict[str, Path],
    report: IngestReport,
) -> list[Trial]:
    source = f"legacy-json:{path.resolve()}"
    trials: list[Trial] = []
    for pair_key, entries in document.items():
        where = f"{path} {pair_key!r}"
        try:
            typed_grasped, typed_target = parse_pair_key(pair_key)
            grasped = resolve_typed_name(typed_grasped, names)
            target = resolve_typed_name(typed_target, names)
            for typed, name in ((typed_grasped, grasped), (typed_target, target)):
                if typed != name:
                    report.renamed[typed] = name
            if not isinstance(entries, dict):
                raise IngestError(f"maps to a {type(entries).__name__}, expected trials")
        except (IngestError, NameResolutionError) as error:
            report.skipped.append(Skipped(where, error.reason))
            continue
        for trial_text, entry in entries.items():
            try:
                try:
                    number = int(trial_text)
                except ValueError:
                    raise IngestError(f"trial number {trial_text!r} is not an integer") from None
                key = make_key(grasped, target, number)
                if key in first_file_of:
                    raise IngestError(
                        f"trial {key} is also in {first_file_of[key]} (kept from there)"
                    )
                named = (typed_grasped, typed_target)
                trial_source = (
                    source
                    if named == (grasped, target)
                    else (f"{source} (named {typed_grasped}#{typed_target})")
                )
                trial = legacy_trial(entry, grasped, target, number, trial_source, depth_scale)
            except IngestError as error:
                report.skipped.append(Skipped(f"{where} trial {trial_text}", error.reason))
                continue
            first_file_of[key] = path
            trials.append(trial)
    return trials
