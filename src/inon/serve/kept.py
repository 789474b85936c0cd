"""Kept answers: every answer the service (`inon serve`, `inon ros`) gives, kept with its scans
so that an operator can mark the truth on `/review` and the lab can fine-tune on its own robot.

A store is a folder:

    kept.sqlite                 the records (SQLite, WAL mode), one row per answer
    scans/<ab>/<id>-w<pid>.scans  the four scan arrays of each answer (pre_rgb, pre_depth,
                                post_rgb, post_depth), as the model was given them

Writing an answer (`KeptStore.keep`): the scan file is written to a temporary name and renamed
(so a file under its final name is whole), then the record goes in in one statement, whose
transaction also adds its size to the store's running total (a trigger). A record therefore
only ever points at a file that exists; a process killed between the two leaves a scan file
without a record (an *orphan*: the answer in flight, which no client was told was kept). The
writer's process id is in the file's name, so the next store opened on the folder removes the
orphans of writers that are no longer running (and never those of a live writer, which may be
about to commit).

Durability: SQLite in WAL mode with synchronous=NORMAL. A committed record survives its process
being killed (kill -9, the OOM killer) at any moment; a power cut may lose the last moments'
records (never corrupt the store). `keep` returns only after the commit, so an answer the
service reports as kept (its "kept" field) is in the store.

Several processes may write one store (`inon serve --workers N`): SQLite's lock serialises the
transactions, each connection waits up to `BUSY_TIMEOUT_MS` for the lock.

The size cap (`max_bytes`) drops the oldest answers that carry no label, never a labelled one;
the record goes first (one transaction), then its file.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import re
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from inon.data.cache import cache_dir
from inon.serve.errors import KeptError
from inon.serve.kept_scans import KeptScans, read_scan_file, scan_file_parts

# 2: the running size total is kept by triggers on the answers table (1: by each writer).
STORE_VERSION = 2
DB_NAME = "kept.sqlite"
SCANS_DIR = "scans"
KEEP_DIRNAME = "kept"  # the default store under inon's data folder
BUSY_TIMEOUT_MS = 10_000
PRUNE_TO = 0.9  # a store over its cap is pruned to this fraction of it
_SCAN_NAME = re.compile(r"^(?P<id>[0-9a-f]{32})-w(?P<pid>\d+)\.scans$")
_TEMP_NAME = re.compile(r"^\.(?P<id>[0-9a-f]{32})-w(?P<pid>\d+)\.scans\.tmp$")

Relation = Literal["in", "on"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS answers (
    id TEXT PRIMARY KEY,
    created REAL NOT NULL,
    source TEXT NOT NULL,
    grasped TEXT NOT NULL,
    target TEXT NOT NULL,
    target_location TEXT,
    answer TEXT NOT NULL,
    model TEXT NOT NULL,
    scans TEXT NOT NULL,
    scans_bytes INTEGER NOT NULL,
    scans_sha256 TEXT NOT NULL,
    height INTEGER NOT NULL,
    width INTEGER NOT NULL,
    label_in INTEGER,
    label_on INTEGER,
    skipped INTEGER NOT NULL DEFAULT 0,
    labelled REAL
);
CREATE INDEX IF NOT EXISTS answers_unlabelled ON answers (created)
    WHERE label_in IS NULL AND label_on IS NULL;
CREATE TRIGGER IF NOT EXISTS answers_bytes_added AFTER INSERT ON answers BEGIN
    UPDATE meta SET value = value + NEW.scans_bytes WHERE key = 'bytes';
END;
CREATE TRIGGER IF NOT EXISTS answers_bytes_dropped AFTER DELETE ON answers BEGIN
    UPDATE meta SET value = value - OLD.scans_bytes WHERE key = 'bytes';
END;
"""


def _statements(script: str) -> list[str]:
    """A script's SQL statements, each whole (a trigger's body holds semicolons of its own)."""
    statements, pending = [], ""
    for line in script.splitlines(keepends=True):
        pending += line
        if sqlite3.complete_statement(pending):
            statements.append(pending.strip())
            pending = ""
    return statements


_COLUMNS = (
    "rowid, id, created, source, grasped, target, target_location, answer, model, scans, "
    "scans_bytes, scans_sha256, height, width, label_in, label_on, skipped, labelled"
)


def default_keep_dir() -> Path:
    """Where `inon serve` and `inon ros` keep answers unless told: under inon's data folder
    ($INON_CACHE, else ~/.cache/inon)."""

    return cache_dir() / KEEP_DIRNAME


@dataclass(frozen=True)
class KeptAnswer:
    """One kept answer (a record of the store)."""

    seq: int  # the order the store received them in (newest: largest)
    id: str
    created: float  # unix seconds
    source: str  # scans, bag, ros
    grasped: str
    target: str
    target_location: Any  # what the request said of where the target is (None: not given)
    answer: dict[str, object]
    model: str
    scans: str  # the scan file, relative to the store
    scans_bytes: int
    scans_sha256: str
    height: int
    width: int
    label_in: int | None = None
    label_on: int | None = None
    skipped: bool = False
    labelled: float | None = None  # when the operator last marked it

    @property
    def is_labelled(self) -> bool:
        return self.label_in is not None or self.label_on is not None

    def to_json(self) -> dict[str, object]:
        out = dataclasses.asdict(self)
        out["skipped"] = bool(self.skipped)
        return out


@dataclass
class VerifyReport:
    """What `KeptStore.verify` found: damage (records without their file, files that differ
    from their records, a database that fails its integrity check) and orphans (scan files
    without a record: answers cut off before their record was written; harmless)."""

    records: int = 0
    labelled: int = 0
    problems: list[str] = field(default_factory=list)
    orphans: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def lines(self) -> list[str]:
        out = [f"{self.records} kept answers ({self.labelled} labelled)"]
        out += [f"problem: {line}" for line in self.problems]
        out += [
            f"orphan (no record; an answer cut off while being kept): {name}"
            for name in self.orphans
        ]
        out.append("ok" if self.ok else f"{len(self.problems)} problem(s)")
        return out


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


def _label_value(value: object, name: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool):
        return int(value)
    raise KeptError(f"{name} must be true, false or null, got {value!r}")


class KeptStore:
    """The kept answers of one folder (created when absent). Thread-safe; several processes
    may open one folder at once.

    max_bytes: the cap on the scan files' total size (None: no cap); over it, the oldest
    unlabelled answers are dropped. recover: remove the orphans of writers no longer running
    (`remove_dead_orphans`) on opening (False: change nothing, as `inon kept verify`).
    """

    def __init__(
        self, folder: str | Path, *, max_bytes: int | None = None, recover: bool = True
    ) -> None:
        if max_bytes is not None and max_bytes <= 0:
            raise KeptError("the size cap must be positive")
        self.folder = Path(folder)
        self.max_bytes = max_bytes
        self._lock = threading.Lock()
        self._pid = os.getpid()
        self._made_dirs: set[str] = set()
        try:
            (self.folder / SCANS_DIR).mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(
                self.folder / DB_NAME,
                timeout=BUSY_TIMEOUT_MS / 1000,
                isolation_level=None,  # transactions are begun explicitly
                check_same_thread=False,
            )
            self._db.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
            mode = self._db.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise KeptError(f"SQLite refused WAL mode here (got {mode})", self.folder)
            self._db.execute("PRAGMA synchronous = NORMAL")
            with self._transaction():
                self._db.execute(
                    "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL)"
                )
                self._db.execute(
                    "INSERT OR IGNORE INTO meta VALUES ('version', ?), ('bytes', 0)",
                    (STORE_VERSION,),
                )
                version = self._db.execute("SELECT value FROM meta WHERE key='version'")
                found = version.fetchone()[0]
                if found <= STORE_VERSION:
                    for statement in _statements(_SCHEMA):
                        self._db.execute(statement)
                    # A store of version 1 gains the triggers; an inon that keeps the total
                    # itself (version 1) then refuses the store rather than count twice.
                    self._db.execute(
                        "UPDATE meta SET value = ? WHERE key = 'version'", (STORE_VERSION,)
                    )
            if found > STORE_VERSION:
                raise KeptError(
                    f"kept by a newer inon (store version {found}, this reads {STORE_VERSION})",
                    self.folder,
                )
        except sqlite3.Error as error:
            raise KeptError(f"cannot open the kept answers: {error}", self.folder) from error
        except OSError as error:
            raise KeptError(
                f"cannot create the kept answers folder: {error.strerror}", self.folder
            ) from error
        if recover:
            self.remove_dead_orphans()

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def __enter__(self) -> KeptStore:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """BEGIN IMMEDIATE ... COMMIT (the caller holds `_lock` or is in __init__)."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    # -- writing --------------------------------------------------------------------------

    def keep(
        self,
        scans: KeptScans,
        *,
        grasped: str,
        target: str,
        answer: Mapping[str, Any],
        model: str,
        source: str,
        target_location: Any = None,
        created: float | None = None,
    ) -> str:
        """Keep one answer; its id, once the record is committed."""
        answer_id = uuid.uuid4().hex
        relative = f"{SCANS_DIR}/{answer_id[:2]}/{answer_id}-w{self._pid}.scans"
        parts = scan_file_parts(scans)
        checksum = hashlib.sha256()
        for part in parts:
            checksum.update(part)
        digest = checksum.hexdigest()
        size = sum(len(part) for part in parts)
        path = self.folder / relative
        self._write_file(path, parts, size)
        height, width = scans.pre_rgb.shape[:2]
        row = (
            answer_id,
            time.time() if created is None else created,
            source,
            grasped,
            target,
            None if target_location is None else json.dumps(target_location),
            json.dumps(dict(answer)),
            model,
            relative,
            size,
            digest,
            int(height),
            int(width),
        )
        try:
            with self._lock:
                # One statement, so one transaction of its own; a trigger adds the size to
                # the running total in it.
                self._db.execute(
                    "INSERT INTO answers (id, created, source, grasped, target, "
                    "target_location, answer, model, scans, scans_bytes, scans_sha256, "
                    "height, width) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    row,
                )
                if self.max_bytes is not None:
                    total = self._db.execute(
                        "SELECT value FROM meta WHERE key = 'bytes'"
                    ).fetchone()[0]
                    if total > self.max_bytes:
                        self._prune_locked(spare=answer_id)
        except sqlite3.Error as error:
            with contextlib.suppress(OSError):
                path.unlink()
            raise KeptError(f"cannot keep the answer: {error}", self.folder) from error
        return answer_id

    def _write_file(self, path: Path, parts: list[bytes | memoryview], size: int) -> None:
        folder = path.parent
        if folder.name not in self._made_dirs:
            folder.mkdir(parents=True, exist_ok=True)
            self._made_dirs.add(folder.name)
        temporary = folder / f".{path.name}.tmp"
        try:
            # os-level calls: a buffered file object costs more than the 40 kB write itself.
            # The mode is a plain open()'s (0o666 less the umask).
            descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
            try:
                written = os.writev(descriptor, parts)
                if written < size:  # a short write (rare: a signal, a full disk): the rest
                    rest = memoryview(b"".join(parts))[written:]
                    while rest:
                        rest = rest[os.write(descriptor, rest) :]
            finally:
                os.close(descriptor)
            os.replace(temporary, path)
        except OSError as error:
            with contextlib.suppress(OSError):
                temporary.unlink()
            raise KeptError(f"cannot write the scans: {error.strerror}", path) from error

    def _prune_locked(self, spare: str = "") -> int:
        """Drop the oldest unlabelled answers (never `spare`, the answer just kept) until the
        store is under PRUNE_TO of its cap; how many were dropped."""
        assert self.max_bytes is not None
        goal = int(self.max_bytes * PRUNE_TO)
        dropped = 0
        while True:
            with self._transaction() as db:
                total = db.execute("SELECT value FROM meta WHERE key = 'bytes'").fetchone()[0]
                if total <= goal:
                    return dropped
                oldest = db.execute(
                    "SELECT id, scans, scans_bytes FROM answers WHERE label_in IS NULL AND "
                    "label_on IS NULL AND id != ? ORDER BY created LIMIT 256",
                    (spare,),
                ).fetchall()
                gone: list[tuple[str, int]] = []
                freed = 0
                for answer_id, relative, size in oldest:
                    if total - freed <= goal:
                        break
                    gone.append((relative, size))
                    freed += size
                    # a trigger takes its size off the running total
                    db.execute("DELETE FROM answers WHERE id = ?", (answer_id,))
            for relative, _ in gone:
                with contextlib.suppress(FileNotFoundError):
                    (self.folder / relative).unlink()
            dropped += len(gone)
            if not gone:
                return dropped  # only labelled answers are left: they stay, over the cap

    def prune(self) -> int:
        """Apply the size cap now; how many answers were dropped."""
        if self.max_bytes is None:
            return 0
        with self._lock:
            return self._prune_locked()

    def label(
        self,
        answer_id: str,
        *,
        label_in: bool | None | object = ...,
        label_on: bool | None | object = ...,
        skipped: bool | None = None,
    ) -> KeptAnswer:
        """Mark the truth of a kept answer (True: yes, False: no, None: clear; `...`: leave
        as it is), or mark it skipped; the record as it now is."""
        sets: list[str] = []
        values: list[Any] = []
        for column, value in (("label_in", label_in), ("label_on", label_on)):
            if value is not ...:
                sets.append(f"{column} = ?")
                values.append(_label_value(value, column))
        if skipped is not None:
            sets.append("skipped = ?")
            values.append(int(bool(skipped)))
        if not sets:
            raise KeptError("nothing to mark: give in, on or skip")
        sets.append("labelled = ?")
        values.append(time.time())
        with self._lock:
            try:
                with self._transaction() as db:
                    changed = db.execute(
                        f"UPDATE answers SET {', '.join(sets)} WHERE id = ?",
                        (*values, answer_id),
                    ).rowcount
            except sqlite3.Error as error:
                raise KeptError(f"cannot write the label: {error}", self.folder) from error
        if not changed:
            raise KeptError(f"no kept answer {answer_id!r}", status=404)
        return self.get(answer_id)

    # -- reading --------------------------------------------------------------------------

    def _rows(self, sql: str, parameters: Sequence[Any] = ()) -> list[KeptAnswer]:
        with self._lock:
            try:
                rows = self._db.execute(sql, parameters).fetchall()
            except sqlite3.Error as error:
                raise KeptError(f"cannot read the kept answers: {error}", self.folder) from error
        return [_answer_of(row) for row in rows]

    def get(self, answer_id: str) -> KeptAnswer:
        found = self._rows(f"SELECT {_COLUMNS} FROM answers WHERE id = ?", (answer_id,))
        if not found:
            raise KeptError(f"no kept answer {answer_id!r}", status=404)
        return found[0]

    def newest(self, limit: int = 50, before: int | None = None) -> list[KeptAnswer]:
        """Up to `limit` answers, newest first; `before`: only those older than this seq."""
        if before is None:
            return self._rows(
                f"SELECT {_COLUMNS} FROM answers ORDER BY rowid DESC LIMIT ?", (limit,)
            )
        return self._rows(
            f"SELECT {_COLUMNS} FROM answers WHERE rowid < ? ORDER BY rowid DESC LIMIT ?",
            (before, limit),
        )

    def labelled(self) -> list[KeptAnswer]:
        """Every answer with a label, oldest first."""
        return self._rows(
            f"SELECT {_COLUMNS} FROM answers WHERE label_in IS NOT NULL OR label_on IS NOT "
            "NULL ORDER BY rowid"
        )

    def counts(self) -> dict[str, int]:
        with self._lock:
            total, labelled, size = self._db.execute(
                "SELECT COUNT(*), COUNT(label_in) + COUNT(label_on) - COUNT(CASE WHEN "
                "label_in IS NOT NULL AND label_on IS NOT NULL THEN 1 END), "
                "(SELECT value FROM meta WHERE key = 'bytes') FROM answers"
            ).fetchone()
        return {"answers": int(total), "labelled": int(labelled), "bytes": int(size or 0)}

    def scans(self, answer: KeptAnswer) -> KeptScans:
        return read_scan_file(self.folder / answer.scans)

    # -- checking -------------------------------------------------------------------------

    def _scan_files(self) -> Iterator[Path]:
        root = self.folder / SCANS_DIR
        for sub in sorted(root.iterdir()) if root.is_dir() else ():
            if sub.is_dir():
                yield from sorted(sub.iterdir())

    def remove_dead_orphans(self) -> int:
        """Remove scan files (and temporary files) without a record whose writer process is
        no longer running: answers cut off before they were kept. How many were removed."""
        known = {a.scans for a in self._rows(f"SELECT {_COLUMNS} FROM answers")}
        removed = 0
        for path in self._scan_files():
            match = _SCAN_NAME.match(path.name) or _TEMP_NAME.match(path.name)
            relative = f"{SCANS_DIR}/{path.parent.name}/{path.name}"
            if match is None or relative in known or _alive(int(match["pid"])):
                continue
            # Read the records again: the file may have been committed since the first look.
            if _TEMP_NAME.match(path.name) or not self._rows(
                f"SELECT {_COLUMNS} FROM answers WHERE scans = ?", (relative,)
            ):
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()
                    removed += 1
        return removed

    def verify(self, *, check_files: bool = True) -> VerifyReport:
        """Every record against its scan file (there, its size and checksum, readable), the
        running size total, SQLite's integrity check, and the files no record names."""
        report = VerifyReport()
        with self._lock:
            integrity = [r[0] for r in self._db.execute("PRAGMA integrity_check").fetchall()]
            total = self._db.execute("SELECT value FROM meta WHERE key = 'bytes'").fetchone()[0]
        if integrity != ["ok"]:
            report.problems += [f"{DB_NAME}: {line}" for line in integrity[:10]]
        answers = self._rows(f"SELECT {_COLUMNS} FROM answers ORDER BY rowid")
        report.records = len(answers)
        report.labelled = sum(a.is_labelled for a in answers)
        named = set()
        for answer in answers:
            named.add(answer.scans)
            path = self.folder / answer.scans
            if not path.is_file():
                report.problems.append(f"answer {answer.id}: its scan file {answer.scans} is gone")
                continue
            if not check_files:
                continue
            data = path.read_bytes()
            if len(data) != answer.scans_bytes or hashlib.sha256(data).hexdigest() != (
                answer.scans_sha256
            ):
                report.problems.append(
                    f"answer {answer.id}: {answer.scans} differs from its record (size or checksum)"
                )
                continue
            try:
                scans = read_scan_file(path)
            except KeptError as error:
                report.problems.append(f"answer {answer.id}: {error.reason}")
                continue
            if scans.pre_rgb.shape[:2] != (answer.height, answer.width):
                report.problems.append(
                    f"answer {answer.id}: scans are not {answer.width}x{answer.height} as recorded"
                )
        size = sum(a.scans_bytes for a in answers)
        if size != total:
            report.problems.append(f"the store's size total says {total} bytes, its records {size}")
        for path in self._scan_files():
            relative = f"{SCANS_DIR}/{path.parent.name}/{path.name}"
            if relative not in named:
                report.orphans.append(relative)
        return report


def _answer_of(row: Sequence[Any]) -> KeptAnswer:
    (seq, answer_id, created, source, grasped, target, location, answer, model, scans,
     size, digest, height, width, label_in, label_on, skipped, labelled) = row  # fmt: skip
    return KeptAnswer(
        seq=int(seq),
        id=answer_id,
        created=float(created),
        source=source,
        grasped=grasped,
        target=target,
        target_location=None if location is None else json.loads(location),
        answer=json.loads(answer),
        model=model,
        scans=scans,
        scans_bytes=int(size),
        scans_sha256=digest,
        height=int(height),
        width=int(width),
        label_in=None if label_in is None else int(label_in),
        label_on=None if label_on is None else int(label_on),
        skipped=bool(skipped),
        labelled=None if labelled is None else float(labelled),
    )
