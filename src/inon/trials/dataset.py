"""The trial dataset on disk: `index.json` plus one compressed `trials/<key>.npz` per trial.

Every file is written to a temporary name and renamed, and a trial's file is written before the
index names it, so a crash or a bad input leaves the dataset as it was before (at worst an
unindexed .npz that the next write of that key replaces). The index is written under a lock
file after catching up with what other writers added, so several processes may add trials to
one dataset.

Adding a batch costs the batch, not the dataset: `register` (the path of `sim run` and
`ingest bags`) appends its rows to `index.journal` (one JSON row a line) and rewrites
`index.json` only when the journal holds as many rows as the index (so the rewrites cost O(1)
amortized per trial), and at `compact` (the end of a run). A reader takes the index and then
the journal's rows (the last row of a key wins); a line a crashed writer left half-written
is ignored, and cut off by the next writer.

What a crash cannot do, a user can: delete or truncate a trial file, or the index. `verify`
reads every file and says which are bad; `repair` rebuilds the index from the files; writers
that resume (`needs_write`) re-create a trial whose file is missing or broken. Keys read from
an index are checked as keys written are, so an index cannot name a file outside `trials/`.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path

from inon._io import atomic_open, remove_stale_temporaries, write_json
from inon.choices import RESOLUTIONS, Resolution
from inon.trials.errors import TrialsError
from inon.trials.index import (
    BROKEN_DIR,
    CHECKSUM_FIELD,
    INDEX_NAME,
    JOURNAL_NAME,
    PRODUCER_NAME,
    ROW_FIELDS,
    TRIALS_DIR,
    IndexRow,
    Producer,
    check_key,
    encoded_trial,
    read_index,
    read_index_file,
    read_journal,
    read_producer_copy,
    row_copy,
    trial_row,
)
from inon.trials.reports import RepairReport, VerifyReport
from inon.trials.trial import (
    POOLED_HEIGHT,
    POOLED_WIDTH,
    Trial,
    pool,
)
from inon.trials.trialfile import (
    FORMAT_NAME,
    FORMAT_VERSION,
    archive_problem,
    file_checksum,
    read_trial_file,
)

JOURNAL_MIN_ROWS = 256  # a journal shorter than this is never folded into the index


class TrialDataset:
    """A directory of trials. Open one with `TrialDataset.create` or `TrialDataset.open`."""

    def __init__(self, path: Path, resolution: Resolution, rows: list[IndexRow]) -> None:
        self.path = path
        self.resolution: Resolution = resolution
        # What made the trials (e.g. {"kind": "inon.sim", "settings": {...}}), recorded in
        # index.json so a resumed writer can refuse to mix; None: not recorded.
        self.producer: Producer | None = None
        self._rows: dict[str, IndexRow] = {}
        self._set_rows(rows)
        # What this object has read of the files, so a writer catches up with what others
        # added by reading the journal's new lines only: index.json's identity when read,
        # the journal's length read, and the number of rows in index.json.
        self._index_stamp: tuple[int, int, int] | None = None
        self._journal_offset = 0
        self._indexed_rows = 0
        self._holding_lock = False

    # ----- opening -------------------------------------------------------------------------

    @classmethod
    def create(
        cls, path: str | Path, resolution: Resolution = "full", exist_ok: bool = False
    ) -> TrialDataset:
        """Create an empty dataset at `path`; with exist_ok, open it if it already exists.

        A "pooled" dataset holds only 64x48 (WxH) trials; a "full" one holds the camera's frames
        at any size (640x480 for the robot's RealSense) and can be pooled on read.
        """
        path = Path(path)
        if resolution not in RESOLUTIONS:
            raise TrialsError(f"resolution must be one of {RESOLUTIONS}, got {resolution!r}", path)
        if (path / INDEX_NAME).exists():
            if not exist_ok:
                raise TrialsError("a trial dataset already exists here", path)
            dataset = cls.open(path)
            if dataset.resolution != resolution:
                raise TrialsError(
                    f"existing dataset has resolution {dataset.resolution!r}, not {resolution!r}",
                    path,
                )
            return dataset
        if path.exists() and not path.is_dir():
            raise TrialsError("exists and is not a directory", path)
        if any((path / TRIALS_DIR).glob("*.npz")):
            raise TrialsError(
                "index.json is missing but trials/ holds trial files; "
                f"rebuild the index with `inon trials repair {path}`",
                path,
            )
        (path / TRIALS_DIR).mkdir(parents=True, exist_ok=True)
        dataset = cls(path, resolution, [])
        with dataset._locked():
            if not (path / INDEX_NAME).exists():  # another process may have won the race
                dataset._write_index()
        return cls.open(path)

    @classmethod
    def repair(
        cls,
        path: str | Path,
        resolution: Resolution | None = None,
        on_file: Callable[[str], None] | None = None,
    ) -> tuple[TrialDataset, RepairReport]:
        """Rebuild index.json from the trial files alone (after it was deleted or damaged, or
        files were deleted). Every file is read in full; one that cannot be read is moved to
        broken/ (kept, never deleted) and left out. The resolution is the old index's, else
        `resolution`, else "pooled" when every trial is 64x48 and "full" otherwise."""
        path = Path(path)
        folder = path / TRIALS_DIR
        if not folder.is_dir():
            raise TrialsError("not a trial dataset: no trials/ folder to rebuild from", path)
        report = RepairReport(path)
        old_resolution: Resolution | None = None
        old_producer: Producer | None = None
        with contextlib.suppress(TrialsError):
            old_resolution, old_rows, old_producer = read_index(path / INDEX_NAME)
            report.was_indexed = len(old_rows)
        if old_producer is None:  # index.json lost: its copy says what made the trials
            old_producer = read_producer_copy(path)
        if resolution is not None and resolution not in RESOLUTIONS:
            raise TrialsError(f"resolution must be one of {RESOLUTIONS}, got {resolution!r}", path)
        probe = cls(path, "full", [])
        rows: list[IndexRow] = []
        with probe._locked():
            for file in sorted(folder.iterdir()):
                if file.name.startswith(".") and file.name.endswith(".tmp"):
                    file.unlink(missing_ok=True)
                    report.removed_temporary += 1
                    continue
                if file.suffix != ".npz":
                    continue
                try:
                    row = trial_row(probe._read_trial(check_key(file.stem)))
                    row["sha256"] = file_checksum(file.read_bytes())
                    rows.append(row)
                except (TrialsError, OSError) as error:
                    why = error.reason if isinstance(error, TrialsError) else str(error)
                    report.moved.append((file.name, why))
                    (path / BROKEN_DIR).mkdir(exist_ok=True)
                    os.replace(file, path / BROKEN_DIR / file.name)
                if on_file is not None:
                    on_file(file.name)
            chosen = resolution or old_resolution
            if chosen is None:
                size = (POOLED_HEIGHT, POOLED_WIDTH)
                pooled = all((r["height"], r["width"]) == size for r in rows)
                chosen = "pooled" if rows and pooled else "full"
            dataset = cls(path, chosen, rows)
            dataset.producer = old_producer  # kept when the old index said it
            bad = [r["key"] for r in rows if dataset._size_problem(r["height"], r["width"])]
            if bad:
                raise TrialsError(
                    f"{len(bad)} trial(s) are not 64x48, e.g. {bad[0]}: a pooled dataset cannot "
                    "hold them (repair with resolution full)",
                    path,
                )
            dataset._write_index()
        report.indexed = len(rows)
        return dataset, report

    @classmethod
    def open(cls, path: str | Path) -> TrialDataset:
        dataset = cls(Path(path), "full", [])
        dataset._reload_rows()
        return dataset

    def refresh(self) -> None:
        """Re-read the index (another process may have added trials)."""
        self._reload_rows()

    # ----- reading -------------------------------------------------------------------------

    def __contains__(self, key: object) -> bool:
        return key in self._rows

    def __len__(self) -> int:
        return len(self._rows)

    def __iter__(self) -> Iterator[str]:
        return iter(self.keys())

    def keys(self) -> list[str]:
        return list(self._sorted_rows())

    @property
    def index(self) -> list[IndexRow]:
        return [row.copy() for row in self._sorted_rows().values()]

    def _sorted_rows(self) -> dict[str, IndexRow]:
        """The rows in (grasped, target, trial) order, as index.json holds them."""
        if not self._in_order:
            self._set_rows(list(self._rows.values()))
        return self._rows

    def pairs(self) -> dict[tuple[str, str], list[str]]:
        """The keys of each (grasped, target) pair, in trial-number order."""
        grouped: dict[tuple[str, str], list[IndexRow]] = {}
        for row in self._sorted_rows().values():
            grouped.setdefault((row["grasped"], row["target"]), []).append(row)
        return {
            pair: [row["key"] for row in sorted(rows, key=lambda r: r["trial"])]
            for pair, rows in grouped.items()
        }

    def trial_path(self, key: str) -> Path:
        return self.path / TRIALS_DIR / f"{check_key(key)}.npz"

    def file_problem(self, key: str) -> str | None:
        """A quick look at a trial's file (no decompression): None when it is in place and its
        archive is whole, else what is wrong. Catches deleted and truncated files."""
        return archive_problem(self.trial_path(key))

    def needs_write(self, key: str) -> bool:
        """Whether a resuming writer must (re-)create this trial: it is not indexed, or its
        file is missing, broken or not the file the index recorded (`checksum_problem`)."""
        return key not in self._rows or self.checksum_problem(key) is not None

    def checksum_problem(self, key: str) -> str | None:
        """None when the trial's file is the one its index row recorded (by its sha256: a
        read of the file, no decompression), else what is wrong. A row that records no
        checksum (written before inon recorded them) is checked by reading the trial in
        full."""
        row = self._rows[key]
        expected = row.get(CHECKSUM_FIELD)
        if not isinstance(expected, str):
            problem = self.file_problem(key)
            if problem is None:
                try:
                    self._read_trial(key)
                except TrialsError as error:
                    problem = error.reason
            return problem
        try:
            data = self.trial_path(key).read_bytes()
        except FileNotFoundError:
            return "trial file is missing"
        except OSError as error:
            return f"trial file is unreadable ({error.strerror})"
        if file_checksum(data) != expected:
            return "trial file is not the one the index recorded (sha256 differs)"
        return None

    def verify(self, on_trial: Callable[[str], None] | None = None) -> VerifyReport:
        """Read every indexed trial in full (arrays, metadata, the index row) and list stray
        files; nothing is changed."""
        self.refresh()
        report = VerifyReport(self.path)
        for key, row in self._sorted_rows().items():
            report.checked += 1
            problem = self.file_problem(key)
            if problem is None and isinstance(row.get(CHECKSUM_FIELD), str):
                problem = self.checksum_problem(key)
            if problem is None:
                try:
                    trial = self._read_trial(key)
                except TrialsError as error:
                    problem = error.reason
                else:
                    differ = [k for k, v in trial_row(trial).items() if row.get(k) != v]
                    if differ:
                        problem = f"the index row disagrees with the file on {differ}"
            if problem is not None:
                report.bad.append((key, f"{self.trial_path(key).name}: {problem}"))
            if on_trial is not None:
                on_trial(key)
        folder = self.path / TRIALS_DIR
        if folder.is_dir():
            for file in sorted(folder.iterdir()):
                if file.name.startswith(".") and file.name.endswith(".tmp"):
                    report.temporary.append(file.name)
                elif file.suffix == ".npz" and file.stem not in self._rows:
                    report.unindexed.append(file.name)
        return report

    def __getitem__(self, key: str) -> Trial:
        return self.get(key)

    def get(self, key: str, pooled: bool = False) -> Trial:
        """Read one trial from its file; with pooled=True a full-resolution trial is pooled."""
        if key not in self._rows:
            raise KeyError(key)
        trial = self._read_trial(key)
        if pooled and (trial.height, trial.width) != (POOLED_HEIGHT, POOLED_WIDTH):
            trial = pool(trial)
        return trial

    def __repr__(self) -> str:
        return (
            f"TrialDataset({str(self.path)!r}, resolution={self.resolution!r}, trials={len(self)})"
        )

    def _read_trial(self, key: str) -> Trial:
        file = self.trial_path(key)
        trial = read_trial_file(file)
        if trial.key != key:
            raise TrialsError(f"file holds trial {trial.key!r}, the index says {key!r}", file)
        return trial

    # ----- writing -------------------------------------------------------------------------

    def add(self, trial: Trial, overwrite: bool = False) -> None:
        self.add_many([trial], overwrite=overwrite)

    def add_many(self, trials: Iterable[Trial], overwrite: bool = False) -> list[str]:
        """Write each trial's file, then the index once. Returns the keys added.

        Everything is checked before anything is written: a duplicate key (already in the
        dataset, unless overwrite, or twice in `trials`) or a wrong size adds nothing.
        """
        trials = list(trials)
        seen: set[str] = set()
        for trial in trials:
            self._check_addable(trial)
            if trial.key in seen:
                raise TrialsError(f"trial {trial.key} is given twice", self.path)
            seen.add(trial.key)
        with self._locked():
            self._catch_up()
            if not overwrite:
                present = sorted(seen & self._rows.keys())
                if present:
                    raise TrialsError(
                        f"{len(present)} trial(s) already in the dataset, e.g. {present[0]}"
                        " (pass overwrite=True to replace)",
                        self.path,
                    )
            rows = [self.store(trial) for trial in trials]
            self._merge_rows(rows)
        return [row["key"] for row in rows]

    def store(self, trial: Trial) -> IndexRow:
        """Write one trial's file only and return its index row, for `register`.

        Lets worker processes do the compression in parallel while one process owns the index.
        """
        self._check_addable(trial)
        return self.store_encoded(*encoded_trial(trial))

    def store_encoded(self, row: IndexRow, payload: bytes) -> IndexRow:
        """Write a trial file encoded elsewhere (`encode_trial`, e.g. in a worker on another
        machine) under its row's key; returns the row, for `register`."""
        if any(name not in row for name in ROW_FIELDS):
            raise TrialsError(f"index row lacks one of the fields {ROW_FIELDS}: {row}")
        key = check_key(row["key"])  # never a path outside the dataset
        if self._size_problem(row["height"], row["width"]):
            raise TrialsError(
                f"trial {key} is {row['width']}x{row['height']} (WxH); this pooled "
                f"dataset holds {POOLED_WIDTH}x{POOLED_HEIGHT} trials only",
                self.path,
            )
        with atomic_open(self.trial_path(key)) as handle:
            handle.write(payload)
        stored = row_copy(row)
        stored["sha256"] = file_checksum(payload)
        return stored

    def register(self, rows: Iterable[IndexRow]) -> list[str]:
        """Add rows returned by `store` (in this or another process) to the index, in one write.

        Returns the keys this call added: those not in the index when it took the lock (another
        process writing the same dataset may have indexed some of them first)."""
        rows = list(rows)
        for row in rows:
            if any(name not in row for name in ROW_FIELDS):
                raise TrialsError(f"index row lacks one of the fields {ROW_FIELDS}: {row}")
            if not self.trial_path(row["key"]).is_file():
                raise TrialsError(
                    "no trial file for this row: store() it first", self.trial_path(row["key"])
                )
        with self._locked():
            self._catch_up()
            new = [row["key"] for row in rows if row["key"] not in self._rows]
            self._append_rows(rows)
        return new

    def compact(self) -> None:
        """Fold the journal into index.json (the end of a run does it; reading needs none),
        and remove the temporary files that killed writers left (`remove_stale_temporaries`:
        never one a live writer holds)."""
        with self._locked():
            self._catch_up()
            if self._journal_offset:
                self._write_index()
            remove_stale_temporaries(self.path / TRIALS_DIR)
            remove_stale_temporaries(self.path)

    def claim_producer(self, producer: Mapping[str, object], compare: Iterable[str]) -> None:
        """Record `producer` (what is about to write trials) in index.json, or refuse with
        TrialsError when the dataset already says it was made otherwise: the values under the
        `compare` keys must be equal (other keys, such as a version, are kept as first said).
        A dataset that holds trials but records no producer is refused too (it cannot be
        told apart); an empty one takes the record."""
        keys = list(compare)
        with self._locked():
            self._catch_up()
            found = self.producer
            if found is None:
                if self._rows:
                    raise TrialsError(
                        f"holds {len(self._rows)} trial(s) that record no settings (made "
                        "before inon recorded them), so adding trials could mix two settings; "
                        "write into a new folder, or delete this one",
                        self.path,
                    )
                self.producer = dict(producer)
                write_json(self.path / PRODUCER_NAME, self.producer)
                self._write_index()
                return
            if not (self.path / PRODUCER_NAME).exists():  # a set from before the copy
                write_json(self.path / PRODUCER_NAME, found)
            differ = [k for k in keys if found.get(k) != producer.get(k)]
            if differ:
                raise TrialsError(
                    f"was made with other settings ({_differences(found, producer, differ)}); "
                    "a resumed run must not mix them: write into a new folder, or rerun "
                    "with the recorded settings",
                    self.path,
                )

    def _size_problem(self, height: int, width: int) -> bool:
        return self.resolution == "pooled" and (height, width) != (POOLED_HEIGHT, POOLED_WIDTH)

    def _check_addable(self, trial: Trial) -> None:
        if not isinstance(trial, Trial):
            raise TrialsError(f"expected a Trial, got {type(trial).__name__}", self.path)
        if self._size_problem(trial.height, trial.width):
            raise TrialsError(
                f"trial {trial.key} is {trial.width}x{trial.height} (WxH); this pooled dataset "
                f"holds {POOLED_WIDTH}x{POOLED_HEIGHT} trials only (use inon.trials.pool)",
                self.path,
            )

    def _set_rows(self, rows: Iterable[IndexRow]) -> None:
        merged = {row["key"]: row for row in rows}  # a key given twice: the last row wins
        ordered = sorted(merged.values(), key=lambda r: (r["grasped"], r["target"], r["trial"]))
        self._rows = {row["key"]: row for row in ordered}
        self._in_order = True

    def _index_file_stamp(self) -> tuple[int, int, int]:
        stat = (self.path / INDEX_NAME).stat()
        return (stat.st_ino, stat.st_size, stat.st_mtime_ns)

    def _reload_rows(self) -> None:
        """Read index.json and the journal in full (under the lock: the state to catch up
        from; without it, as `open` does: a snapshot)."""
        journal, offset = read_journal(self.path / JOURNAL_NAME, 0)
        try:
            stamp: tuple[int, int, int] | None = self._index_file_stamp()
        except FileNotFoundError:
            stamp = None  # read_index_file says so
        self.resolution, rows, self.producer = read_index_file(self.path / INDEX_NAME)
        self._set_rows(rows + journal)
        # Read without the lock, the files may have changed between the reads: the next
        # writer under the lock reads them again in full.
        known = stamp if self._holding_lock else None
        self._index_stamp, self._journal_offset, self._indexed_rows = known, offset, len(rows)

    def _catch_up(self) -> None:
        """Under the lock: take in what other writers added since this object last read
        (only the journal's new lines, unless index.json was rewritten meanwhile)."""
        try:
            stamp = self._index_file_stamp()
        except FileNotFoundError:
            stamp = None
        if stamp is None or stamp != self._index_stamp:
            self._reload_rows()
            return
        rows, self._journal_offset = read_journal(self.path / JOURNAL_NAME, self._journal_offset)
        self._merge_in_memory(rows)

    def _merge_in_memory(self, rows: Iterable[IndexRow]) -> None:
        for row in rows:
            if row["key"] not in self._rows:
                self._in_order = False
            self._rows[row["key"]] = row_copy(row)

    def _append_rows(self, rows: list[IndexRow]) -> None:
        """Under the lock, caught up: add rows to the journal (index.json once it is as long)."""
        rows = [row_copy(row) for row in rows]
        self._merge_in_memory(rows)
        journal_rows = len(self._rows) - self._indexed_rows  # at least (keys may repeat)
        if journal_rows >= max(JOURNAL_MIN_ROWS, self._indexed_rows):
            self._write_index()
            return
        text = "".join(json.dumps(row) + "\n" for row in rows).encode("utf-8")
        with open(self.path / JOURNAL_NAME, "ab") as handle:
            handle.truncate(self._journal_offset)  # a crashed writer's half line goes
            handle.seek(self._journal_offset)
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        self._journal_offset += len(text)

    def _merge_rows(self, rows: list[IndexRow]) -> None:
        self._merge_in_memory(rows)
        self._write_index()

    def _write_index(self) -> None:
        """index.json with every row, then the journal emptied (a crash in between leaves
        its rows in both: read as one)."""
        ordered = list(self._sorted_rows().values())
        write_json(
            self.path / INDEX_NAME,
            {
                "format": FORMAT_NAME,
                "version": FORMAT_VERSION,
                "resolution": self.resolution,
                **({} if self.producer is None else {"producer": self.producer}),
                "trials": ordered,
            },
            indent=1,
        )
        (self.path / JOURNAL_NAME).unlink(missing_ok=True)
        self._index_stamp = self._index_file_stamp()
        self._journal_offset, self._indexed_rows = 0, len(ordered)

    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        # An advisory lock beside the index: concurrent writers re-read and merge, never clobber.
        self.path.mkdir(parents=True, exist_ok=True)
        with open(self.path / ".lock", "a+b") as lock_file:
            fcntl.flock(lock_file.fileno(), fcntl.LOCK_EX)
            self._holding_lock = True
            try:
                yield
            finally:
                self._holding_lock = False
                fcntl.flock(lock_file.fileno(), fcntl.LOCK_UN)


def _differences(found: Mapping[str, object], wanted: Mapping[str, object], keys: list[str]) -> str:
    """`key: recorded -> wanted` for the first differing fields (nested dicts field by field)."""
    parts: list[str] = []
    for key in keys:
        old, new = found.get(key), wanted.get(key)
        if isinstance(old, dict) and isinstance(new, dict):
            names = sorted(set(old) | set(new))
            parts += [
                f"{key}.{n}: recorded {old.get(n)!r}, now {new.get(n)!r}"
                for n in names
                if old.get(n) != new.get(n)
            ]
        else:
            parts.append(f"{key}: recorded {old!r}, now {new!r}")
    shown = parts[:3]
    more = f" and {len(parts) - 3} more" if len(parts) > 3 else ""
    return "; ".join(shown) + more
