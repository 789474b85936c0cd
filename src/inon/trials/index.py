"""A trial dataset's folder and index: the names of its files, the index rows (one per trial,
checked as keys written are, so an index cannot name a file outside `trials/`), and reading
index.json, its journal and the producer record kept beside it."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import NotRequired, TypedDict, cast

from inon.choices import RESOLUTIONS, Relation, Resolution, one_of
from inon.trials.errors import TrialsError
from inon.trials.trial import Trial, check_name, make_key
from inon.trials.trialfile import FORMAT_NAME, check_version, encode_trial

INDEX_NAME = "index.json"
JOURNAL_NAME = "index.journal"  # rows added since index.json was last written, one a line
TRIALS_DIR = "trials"
BROKEN_DIR = "broken"  # where `repair` moves trial files it cannot read
# A copy of the index's producer record, so that `repair` keeps it when index.json is lost
# (without it a repaired simulated set could not be resumed: its settings would be unknown).
PRODUCER_NAME = "producer.json"
ROW_FIELDS = (
    "key",
    "grasped",
    "target",
    "trial",
    "label_in",
    "label_on",
    "source",
    "height",
    "width",
)
# The sha256 of the trial's file as written: a resuming writer compares it to tell a file
# that was damaged or replaced (a flipped byte, another trial's file copied over it) without
# decompressing it. Optional: rows written before it was recorded lack it.
CHECKSUM_FIELD = "sha256"


class IndexRow(TypedDict):
    """One trial's row in index.json (and in its journal)."""

    key: str
    grasped: str
    target: str
    trial: int
    label_in: int | None
    label_on: int | None
    source: str
    height: int
    width: int
    sha256: NotRequired[str]  # `CHECKSUM_FIELD`


# What made a dataset's trials, as index.json records it (a JSON object, e.g.
# {"kind": "inon.sim", "settings": {...}}); its readers look its fields up and check them.
Producer = dict[str, object]


def row_copy(row: IndexRow) -> IndexRow:
    """A row's fields (the checksum too, when it has one)."""
    fields: Mapping[str, object] = row  # read by name, in `ROW_FIELDS` order
    copy = cast(IndexRow, {name: fields[name] for name in ROW_FIELDS})
    checksum = row.get(CHECKSUM_FIELD)
    if isinstance(checksum, str):
        copy["sha256"] = checksum
    return copy


def row_label(row: IndexRow, relation: Relation) -> int | None:
    """A row's label for `relation` (1 yes, 0 no, None not labelled)."""
    return row["label_in"] if relation == "in" else row["label_on"]


def trial_row(trial: Trial) -> IndexRow:
    """The index row describing a trial (its attributes of the row's names)."""
    return cast(IndexRow, {name: getattr(trial, name) for name in ROW_FIELDS})


# A trial's index row and its file's bytes: what a worker hands the process that writes the
# dataset (`TrialDataset.store_encoded`), so that only that process touches the folder.
EncodedTrial = tuple[IndexRow, bytes]


def encoded_trial(trial: Trial) -> EncodedTrial:
    """The trial's index row and its file's bytes (`encode_trial`)."""
    return trial_row(trial), encode_trial(trial)


def read_index(
    index_path: Path,
) -> tuple[Resolution, list[IndexRow], Producer | None]:
    """The resolution, the rows of index.json and its journal (see the module doc), and the
    producer record (what made the trials, e.g. the simulator's settings; None: not said)."""
    # The journal first: a writer folds it into index.json before emptying it, so a reader
    # that races with that sees each row at least once (a key seen twice is one row).
    journal, _ = read_journal(index_path.parent / JOURNAL_NAME, 0)
    resolution, rows, producer = read_index_file(index_path)
    return resolution, rows + journal, producer


def read_index_file(
    index_path: Path,
) -> tuple[Resolution, list[IndexRow], Producer | None]:
    try:
        document = json.loads(index_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        folder = index_path.parent
        if any((folder / TRIALS_DIR).glob("*.npz")):
            raise TrialsError(
                "index.json is missing but trials/ holds trial files; rebuild the index with "
                f"`inon trials repair {folder}`",
                folder,
            ) from None
        raise TrialsError("not a trial dataset: index.json is missing", folder) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise TrialsError(f"unreadable index: {error}", index_path) from error
    if not isinstance(document, dict) or document.get("format") != FORMAT_NAME:
        raise TrialsError(f'not a trial dataset index (no "format": "{FORMAT_NAME}")', index_path)
    check_version(document.get("version"), index_path)
    producer = document.get("producer")
    if producer is not None and not isinstance(producer, dict):
        raise TrialsError('"producer" must be a JSON object (what made the trials)', index_path)
    found = document.get("resolution")
    resolution = one_of(found, RESOLUTIONS) if isinstance(found, str) else None
    if resolution is None:
        raise TrialsError(f"resolution must be one of {RESOLUTIONS}, got {found!r}", index_path)
    rows = document.get("trials")
    if not isinstance(rows, list):
        raise TrialsError('"trials" must be a list of rows', index_path)
    for number, row in enumerate(rows):
        check_row(row, f"trial row {number}", index_path)
    return resolution, rows, producer


def read_producer_copy(folder: Path) -> Producer | None:
    """The producer record kept beside the index (`PRODUCER_NAME`); None when there is none
    or it is not a JSON object."""
    try:
        record = json.loads((folder / PRODUCER_NAME).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return record if isinstance(record, dict) else None


def check_row(row: object, where: str, path: Path) -> None:
    if not isinstance(row, dict) or any(name not in row for name in ROW_FIELDS):
        raise TrialsError(f"{where} lacks one of the fields {ROW_FIELDS}", path)
    problem = row_key_problem(row)
    if problem is not None:
        raise TrialsError(f"{where}: {problem}", path)


def read_journal(path: Path, offset: int) -> tuple[list[IndexRow], int]:
    """The rows of the journal's whole lines from byte `offset` on, and the offset after the
    last whole line (a line without its newline is a crashed writer's and is left out)."""
    try:
        with path.open("rb") as handle:
            handle.seek(offset)
            data = handle.read()
    except FileNotFoundError:
        return [], 0
    except OSError as error:
        raise TrialsError(f"unreadable index journal: {error}", path) from error
    whole = data[: data.rfind(b"\n") + 1]
    rows: list[IndexRow] = []
    for number, line in enumerate(whole.splitlines()):
        try:
            row = json.loads(line)
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise TrialsError(f"unreadable index journal line: {error}", path) from error
        check_row(row, f"journal row {number}", path)
        rows.append(row)
    return rows, offset + len(whole)


def row_key_problem(row: Mapping[str, object]) -> str | None:
    """Why a row's key cannot name a trial file (None when it can), as a key written would."""
    grasped, target, number = row["grasped"], row["target"], row["trial"]
    try:
        check_name("grasped", grasped)
        check_name("target", target)
    except TrialsError as error:
        return error.reason
    if isinstance(number, bool) or not isinstance(number, int) or number < 0:
        return f"trial must be an integer >= 0, got {number!r}"
    expected = make_key(str(grasped), str(target), number)
    if row["key"] != expected:
        return f"key {row['key']!r} is not grasped#target#trial ({expected!r})"
    return None


def check_key(key: object) -> str:
    """`key` when it is a well-formed trial key (GRASPED#TARGET#N), else TrialsError."""
    parts = key.split("#") if isinstance(key, str) else []
    if len(parts) != 3 or not parts[2].isdigit():
        raise TrialsError(f"not a trial key (GRASPED#TARGET#N): {key!r}")
    row = {"grasped": parts[0], "target": parts[1], "trial": int(parts[2]), "key": key}
    problem = row_key_problem(row)
    if problem is not None:
        raise TrialsError(f"not a trial key: {problem}")
    return str(key)
