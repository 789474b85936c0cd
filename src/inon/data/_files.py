"""Reading the data's JSON and CSV files with errors that name the file and the problem."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from inon.data.errors import DataError


def _read_text(path: Path, encoding: str) -> str:
    try:
        return path.read_text(encoding=encoding)
    except FileNotFoundError as exc:
        raise DataError("file not found (run `inon data fetch`)", path) from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"cannot read: {exc}", path) from exc


def read_json(path: Path) -> Any:
    text = _read_text(path, "utf-8")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(
            f"not valid JSON (line {exc.lineno}, column {exc.colno}): {exc.msg}", path
        ) from None


def read_csv_rows(
    path: Path, *, extra_fields: bool = False, columns: Sequence[str] = ()
) -> tuple[list[str], list[tuple[int, dict[str, str]]]]:
    """Header and (line number, row) pairs; rows keyed by stripped header names.

    Header names matching one of `columns` up to letter case are renamed to it (the files
    disagree on case), and the columns must all be present.
    A row with more fields than the header is malformed unless `extra_fields` (trailing free-text
    notes, kept under "_extra"); a row with fewer is malformed unless it is blank.
    """
    text = _read_text(path, "utf-8-sig")
    reader = csv.reader(text.splitlines())
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise DataError("empty CSV file", path) from None
    canonical = {c.lower(): c for c in columns}
    header = [canonical.get(h.lower(), h) for h in header]
    require_columns(path, header, list(columns))
    rows = []
    for line_no, values in enumerate(reader, start=2):
        if not any(v.strip() for v in values):
            continue
        if len(values) < len(header) or (len(values) > len(header) and not extra_fields):
            raise DataError(f"line {line_no}: {len(values)} fields, header has {len(header)}", path)
        row = dict(zip(header, (v.strip() for v in values[: len(header)]), strict=True))
        if len(values) > len(header):
            row["_extra"] = ",".join(values[len(header) :]).strip()
        rows.append((line_no, row))
    return header, rows


def require_columns(path: Path, header: list[str], needed: list[str]) -> None:
    missing = [c for c in needed if c not in header]
    if missing:
        raise DataError(f"missing column(s) {', '.join(missing)}; header is {header}", path)
