"""Ingest ROS bags into a trial dataset: plan (name -> pair, trial), read in parallel, index.

Each bag becomes one trial. Bags whose trial is already in the dataset are not opened, so a
rerun resumes. Workers (local processes or Ray tasks, `inon.parallel`) read the bag and encode
the trial's file; the parent process alone writes the files and the index, each trial as it
comes in and at the end (also when interrupted), so the dataset on disk is always valid and
holds every trial finished so far.
"""

from __future__ import annotations

import csv
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from inon.errors import short_reason
from inon.ingest.bags import DEFAULT_COLOR_TOPIC, DEFAULT_DEPTH_TOPIC, find_bags, read_scan_pair
from inon.ingest.errors import IngestError
from inon.ingest.report import IngestReport, Skipped
from inon.objects.errors import NameResolutionError
from inon.objects.names import resolve_typed_name
from inon.parallel import ExecutorConfig, run_tasks
from inon.trials import (
    Resolution,
    Trial,
    TrialDataset,
    TrialsError,
    make_key,
    pool,
)
from inon.trials.index import EncodedTrial, IndexRow, encoded_trial

# OBJA#OBJB#TRIAL, optionally followed by a ROS 2 storage file's split number ("_0").
_BAG_NAME = re.compile(r"^(?P<grasped>[^#]+)#(?P<target>[^#]+)#(?P<trial>\d+)(?:_\d+)?$")
# Finished trials are indexed at once (a line appended to the index's journal, see
# `TrialDataset.register`): a kill loses at most the bags in flight.
_INDEX_WRITE_INTERVAL_S = 0.0
_LABEL_WORDS = {"1": 1, "0": 0, "y": 1, "n": 0, "yes": 1, "no": 0, "true": 1, "false": 0}


@dataclass(frozen=True)
class BagOptions:
    color_topic: str = DEFAULT_COLOR_TOPIC
    depth_topic: str = DEFAULT_DEPTH_TOPIC
    info_topic: str | None = None
    pre_time: float | None = None
    post_time: float | None = None
    resolution: Resolution = "full"


@dataclass(frozen=True)
class BagJob:
    path: Path
    grasped: str
    target: str
    trial: int
    label_in: int | None = None
    label_on: int | None = None
    typed: tuple[str, str] | None = None  # the names as given, when either was not exact

    @property
    def key(self) -> str:
        return make_key(self.grasped, self.target, self.trial)

    @property
    def source(self) -> str:
        source = f"rosbag:{self.path.resolve()}"
        if self.typed is not None:
            source += f" (named {self.typed[0]}#{self.typed[1]})"
        return source


@dataclass(frozen=True)
class PairsEntry:
    grasped: str
    target: str
    trial: int
    label_in: int | None
    label_on: int | None


def _parse_label(value: str | None, column: str, path: Path, line: int) -> int | None:
    text = (value or "").strip().lower()
    if not text:
        return None
    if text not in _LABEL_WORDS:
        raise IngestError(f"line {line}: {column} must be 1/0/y/n or empty, got {value!r}", path)
    return _LABEL_WORDS[text]


def read_pairs_csv(path: Path) -> dict[str, PairsEntry]:
    """file,grasped,target,trial[,label_in,label_on] rows (header optional), keyed by `file`."""
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise IngestError(f"cannot read pairs CSV: {error}", path) from error
    columns = ["file", "grasped", "target", "trial", "label_in", "label_on"]
    first_line = 1
    if rows and rows[0] and rows[0][0].strip().lower() == "file":
        columns = [cell.strip().lower() for cell in rows[0]]
        rows, first_line = rows[1:], 2
        missing = {"file", "grasped", "target", "trial"} - set(columns)
        if missing:
            raise IngestError(f"pairs CSV header lacks {sorted(missing)}", path)
    entries: dict[str, PairsEntry] = {}
    for line, row in enumerate(rows, start=first_line):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) < 4 or len(row) > len(columns):
            raise IngestError(
                f"line {line}: expected 4 to {len(columns)} columns "
                f"(file,grasped,target,trial[,label_in,label_on]), got {len(row)}",
                path,
            )
        cells = dict(zip(columns, (cell.strip() for cell in row), strict=False))
        try:
            trial = int(cells["trial"])
        except ValueError:
            raise IngestError(
                f"line {line}: trial must be an integer, got {cells['trial']!r}", path
            ) from None
        if cells["file"] in entries:
            raise IngestError(f"line {line}: file {cells['file']!r} is listed twice", path)
        entries[cells["file"]] = PairsEntry(
            cells["grasped"],
            cells["target"],
            trial,
            _parse_label(cells.get("label_in"), "label_in", path, line),
            _parse_label(cells.get("label_on"), "label_on", path, line),
        )
    return entries


def _bag_stem(path: Path) -> str:
    return path.name if path.is_dir() else path.stem


def plan_bag_jobs(
    bags: Sequence[Path],
    names: Sequence[str],
    pairs: dict[str, PairsEntry] | None = None,
) -> tuple[list[BagJob], list[Skipped]]:
    """One job per bag with its resolved pair and trial; bags that cannot be named are skipped."""
    jobs: list[BagJob] = []
    skipped: list[Skipped] = []
    claimed: dict[str, Path] = {}
    for bag in bags:
        entry = None
        if pairs is not None:
            entry = pairs.get(str(bag)) or pairs.get(bag.name) or pairs.get(_bag_stem(bag))
        try:
            if entry is None:
                match = _BAG_NAME.match(_bag_stem(bag))
                if match is None:
                    where = "not in the --pairs CSV and its" if pairs is not None else "its"
                    raise IngestError(
                        f"{where} name is not OBJA#OBJB#TRIAL (e.g. 065-a_cups#063-f_marbles#3.bag)"
                    )
                entry = PairsEntry(
                    match["grasped"], match["target"], int(match["trial"]), None, None
                )
            grasped = resolve_typed_name(entry.grasped, names)
            target = resolve_typed_name(entry.target, names)
            exact = (grasped, target) == (entry.grasped, entry.target)
            job = BagJob(
                bag,
                grasped,
                target,
                entry.trial,
                entry.label_in,
                entry.label_on,
                None if exact else (entry.grasped, entry.target),
            )
        except (IngestError, NameResolutionError) as error:
            skipped.append(Skipped(str(bag), error.reason))
            continue
        if job.key in claimed:
            skipped.append(
                Skipped(str(bag), f"trial {job.key} is also given by {claimed[job.key]}")
            )
            continue
        claimed[job.key] = bag
        jobs.append(job)
    return jobs, skipped


def read_bag_trial(job: BagJob, options: BagOptions) -> Trial:
    """Read one bag into its trial (pooled if the options say so)."""
    pre_rgb, post_rgb, pre_depth, post_depth, intrinsics = read_scan_pair(
        job.path,
        color_topic=options.color_topic,
        depth_topic=options.depth_topic,
        info_topic=options.info_topic,
        pre_time=options.pre_time,
        post_time=options.post_time,
    )
    try:
        trial = Trial(
            job.grasped,
            job.target,
            job.trial,
            pre_rgb,
            post_rgb,
            pre_depth,
            post_depth,
            intrinsics,
            job.label_in,
            job.label_on,
            job.source,
        )
        if options.resolution == "pooled":
            trial = pool(trial)
    except TrialsError as error:
        raise IngestError(error.reason, job.path) from error
    return trial


def _encoded_bag_task(options: BagOptions, job: BagJob) -> tuple[EncodedTrial | None, str | None]:
    """Executor task: (row and encoded trial file, None), or (None, reason) for a bad bag.

    The worker reads the bag (at its path: on a cluster, a folder every node sees) and
    encodes the trial; the driver writes it, so a retried task cannot write twice."""
    try:
        trial = read_bag_trial(job, options)
        return encoded_trial(trial), None
    except (IngestError, TrialsError) as error:
        return None, error.reason


def _no_bag_reason(paths: Sequence[Path], missing: Sequence[Path]) -> str:
    """Why a run that found no bag to read is an error, naming the first path given."""

    first = paths[0] if paths else Path(".")
    shown = short_reason(first, 200) + (f" and {len(paths) - 1} more" if len(paths) > 1 else "")
    if missing and len(missing) == len(paths):
        return f"no bag found: no such file or folder {shown}"
    hint = ""
    if first.is_dir() and first.suffix == ".bag":
        hint = " (a folder named .bag that is not a ROS 2 bag: it holds no metadata.yaml)"
    return (
        f"no bag found in {shown}{hint}; a bag is a ROS 1 .bag file, a ROS 2 .db3 or .mcap "
        "file, or a ROS 2 bag folder holding metadata.yaml"
    )


def _options_state(options: BagOptions) -> BagOptions:
    return options


def ingest_bags(
    paths: Sequence[Path],
    out: Path,
    names: Sequence[str],
    options: BagOptions = BagOptions(),
    pairs_csv: Path | None = None,
    workers: int = 1,
    on_planned: Callable[[int], None] | None = None,
    on_done: Callable[[str], None] | None = None,
    executor: ExecutorConfig | None = None,
) -> IngestReport:
    """Ingest bags (files or folders of them) into the dataset `out`, created if missing.

    `on_planned(n)` is told how many bags will be read; `on_done(bag)` after each one.
    Raises IngestError/TrialsError only for problems with the whole run (the dataset or the
    pairs CSV); a bad bag is recorded in the report's `skipped` and the rest go on. The bags
    are read where `executor` says (default: `workers` local processes); this process alone
    writes the dataset.
    """
    if executor is None:
        if workers < 1:
            raise IngestError(f"--workers must be at least 1, got {workers}")
        executor = ExecutorConfig("local", workers)
    pairs = read_pairs_csv(pairs_csv) if pairs_csv is not None else None
    missing = [path for path in paths if not path.exists()]
    bags = find_bags([path for path in paths if path.exists()])
    if not bags:
        raise IngestError(_no_bag_reason(paths, missing))
    dataset = TrialDataset.create(out, resolution=options.resolution, exist_ok=True)
    report = IngestReport(dataset=out)
    report.skipped += [Skipped(str(path), "no such file or folder") for path in missing]
    jobs, skipped = plan_bag_jobs(bags, names, pairs)
    report.skipped += skipped
    todo: list[BagJob] = []
    for job in jobs:
        if job.typed is not None:
            for typed, name in zip(job.typed, (job.grasped, job.target), strict=True):
                if typed != name:
                    report.renamed[typed] = name
        if not dataset.needs_write(job.key):
            report.already_present.append(job.key)
        else:
            if job.key in dataset:
                report.rewritten.append(job.key)
            todo.append(job)
    if on_planned is not None:
        on_planned(len(todo))
    pending_rows: list[IndexRow] = []
    last_index_write = time.monotonic()
    rewrite = set(report.rewritten)

    def flush() -> None:
        # Count what this process indexed: another one may have indexed some keys first.
        new = set(dataset.register(pending_rows)) | rewrite
        for row in pending_rows:
            (report.added if row["key"] in new else report.added_elsewhere).append(row["key"])
        pending_rows.clear()

    def finish(job: BagJob, row: IndexRow | None, reason: str | None) -> None:
        nonlocal last_index_write
        if row is not None:
            pending_rows.append(row)
        else:
            report.skipped.append(Skipped(str(job.path), reason or "failed"))
            if job.key in rewrite:
                report.rewritten.remove(job.key)
        if pending_rows and time.monotonic() - last_index_write >= _INDEX_WRITE_INTERVAL_S:
            flush()
            last_index_write = time.monotonic()
        if on_done is not None:
            on_done(str(job.path))

    run = run_tasks(
        _encoded_bag_task,
        todo,
        executor,
        setup=_options_state,
        setup_args=(options,),
        label=lambda job: str(job.path),
    )
    try:
        with run:
            for result in run:
                job = todo[result.index]
                if result.value is None:
                    finish(job, None, f"the worker reading it died on every try ({result.lost})")
                    continue
                encoded, reason = result.value
                row = None if encoded is None else dataset.store_encoded(*encoded)
                finish(job, row, reason)
    finally:
        if pending_rows:
            flush()
        dataset.compact()  # the index whole in index.json again (appends went to its journal)
    report.retried += [f"{task.label}: {task.reason}" for task in run.retried]
    return report
