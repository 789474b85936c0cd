"""Reading a results folder: the experiments' JSON documents, checked before anything is drawn.

Each `<name>.json` written by `inon.experiments` is {"experiment", "meta", "records"}; other
JSON files (later analyses) are kept as they are for the sections that know them.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from inon.records import Record, RecordError
from inon.report.errors import ReportError

# Files the report writes itself; never read back as results.
OWN_FILES = ("report.json",)


@dataclass(frozen=True)
class Experiment:
    """One experiment's results file."""

    name: str
    path: Path
    sha256: str
    meta: dict[str, Any]
    records: tuple[Record, ...]

    def select(self, rows: tuple[str, ...] | None = None) -> list[Record]:
        """The records of the given rows (all when None), in file order."""
        return [r for r in self.records if rows is None or r.row in rows]

    def record(self, row: str, relation: str, fold: str) -> Record | None:
        for record in self.records:
            if (record.row, record.relation, record.fold) == (row, relation, fold):
                return record
        return None


@dataclass(frozen=True)
class Results:
    """Everything found in a results folder."""

    folder: Path
    experiments: dict[str, Experiment]
    other: dict[str, tuple[Path, Any]]  # name -> (file, parsed JSON) of non-experiment files

    def get(self, name: str) -> Experiment | None:
        return self.experiments.get(name)


def load_experiment(path: Path) -> Experiment | tuple[Path, Any]:
    """An experiment document, or (path, parsed JSON) when the file is some other result."""
    try:
        raw = path.read_bytes()
        document = json.loads(raw)
    except OSError as error:
        raise ReportError(f"cannot read: {error.strerror or error}", path) from error
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ReportError(f"not valid JSON: {error}", path) from error
    if not (isinstance(document, dict) and "records" in document and "experiment" in document):
        return path, document
    records = document["records"]
    if not isinstance(records, list):
        raise ReportError("'records' is not a list", path)
    try:
        typed = tuple(Record.from_json(record, index) for index, record in enumerate(records))
    except RecordError as error:
        raise ReportError(str(error), path) from None
    meta = document.get("meta") or {}
    if not isinstance(meta, dict):
        raise ReportError("'meta' is not an object", path)
    return Experiment(
        name=str(document["experiment"]),
        path=path,
        sha256=hashlib.sha256(raw).hexdigest(),
        meta=meta,
        records=typed,
    )


def load_results(folder: str | Path) -> Results:
    """Every JSON document of a results folder; an error names the first bad file."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ReportError("results folder does not exist (run `inon experiment ...`)", folder)
    experiments: dict[str, Experiment] = {}
    other: dict[str, tuple[Path, Any]] = {}
    for path in sorted(folder.glob("*.json")):
        if path.name in OWN_FILES:
            continue
        loaded = load_experiment(path)
        if isinstance(loaded, Experiment):
            if loaded.name in experiments:
                raise ReportError(
                    f"experiment {loaded.name!r} also in {experiments[loaded.name].path.name}",
                    path,
                )
            experiments[loaded.name] = loaded
        else:
            other[path.stem] = loaded
    if not experiments and not other:
        raise ReportError(
            "no results JSON here (run `inon experiment allpairs` or `robotpairs` first)",
            folder,
        )
    return Results(folder, experiments, other)
