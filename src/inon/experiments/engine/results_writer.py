"""Experiment results on disk: one JSON with every number, and a markdown table beside it."""

from __future__ import annotations

import platform
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from inon import __version__
from inon._io import write_json, write_text
from inon.choices import EVAL_FOLDS
from inon.records import Record, ResultsDocument, Stats

# The heading each object-data results file's markdown table gets.
TITLES = {
    "allpairs": "Table A1 — object data on All Pairs",
    "robotpairs_no_ego": "Table A2 (no egocentric input) — Robot Pairs, robot labels",
}
ROW_ORDER = [
    "Ego",
    "Ego att",
    "L",
    "L pre",
    "V",
    "V pre",
    "L+V",
    "L+V pre",
    "L+V soft",
    "G",
    "G pre",
    "L+V+G",
    "L+V+G pre",
    "L+V+G+P",
    "L+V+G+P pre",
    "L+V+G+P soft",
    "L+V+G+P pre-soft",
    "physics, no training",
    "people",
    "Ego+L",
    "Ego+L pre",
    "Ego+V",
    "Ego+V pre",
    "Ego+L+V",
    "Ego+L+V pre",
    "MC",
    "Random",
]


def environment() -> dict[str, str]:
    # Here, so that `inon experiment --help`, which imports this module, loads neither.
    import numpy
    import torch

    from inon.models.convpool import conv_backend

    return {
        "inon": __version__,
        "python": sys.version.split()[0],
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "platform": platform.platform(),
        "conv_backend": conv_backend(),  # M_ego's conv layers: the C kernel or PyTorch
    }


def _cell(stats: Stats | None) -> str:
    if stats is None:
        return "—"
    return f"{stats.mean:.2f} ± {stats.std:.2f}"


def _paper_cell(value: tuple[float, float] | None) -> str:
    return "—" if value is None else f"{value[0]:.2f} ± {value[1]:.2f}"


COLUMNS = ("in", "on", "on:paper")
# What a results table's figures are (below every table, here and in the report).
PROTOCOL_NOTE = (
    "Paper protocol: per seed, the best accuracy over the epochs on the fold shown (as the "
    "paper reports). Honest: per seed, the epoch with the best dev accuracy, evaluated on "
    "the fold shown (for dev the two coincide). Mean ± std over seeds."
)
ON_READINGS_NOTE = (  # below a table with both readings of the robot's ON labels
    "ON as labelled: the robot's label files as they are (in train an object inside a "
    "cup is mostly ON = no; in dev and test it is yes). ON, paper's reading: ON := ON "
    "or IN in every fold (the paper's two modalities of ON; it changes train only). "
    "The paper's figures are for the labels as they are."
)


def column(record: Record) -> str:
    """The table column of a record: its relation, and for ON read the paper's way
    (`inon.data.readings`: ON := ON or IN) a column of its own beside ON as labelled."""
    if record.relation == "on" and record.on_reading == "paper":
        return "on:paper"
    return record.relation


def column_titles(records: Sequence[Record]) -> dict[str, str]:
    """The columns the records fill, in order, with their headings."""
    present = [c for c in COLUMNS if any(column(r) == c for r in records)]
    two_readings = "on:paper" in present
    titles = {"in": "IN", "on": "ON as labelled" if two_readings else "ON"}
    titles["on:paper"] = "ON, paper's reading"
    return {c: titles[c] for c in present}


def markdown_table(records: Sequence[Record], title: str) -> str:
    """Rows x (IN, ON[, ON read the paper's way]): ours under the paper's protocol, ours
    honest (test: epoch chosen on dev), and the paper's reported figure."""
    lines = [f"### {title}", ""]
    columns = column_titles(records) or {"in": "IN", "on": "ON"}
    header = "| Fold | Model | " + " | ".join(
        f"{t} (paper protocol) | {t} (honest) | {t} paper" for t in columns.values()
    )
    lines += [header + " |", "|---|---|" + "---:|---:|---:|" * len(columns)]
    for fold in EVAL_FOLDS:
        by_row: dict[str, dict[str, Record]] = {}
        for record in records:
            if record.fold == fold:
                by_row.setdefault(record.row, {})[column(record)] = record
        order = sorted(by_row, key=lambda r: ROW_ORDER.index(r) if r in ROW_ORDER else 99)
        for row in order:
            cells = []
            for key in columns:
                found = by_row[row].get(key)
                if found is None:
                    cells += ["—", "—", "—"]
                    continue
                cells += [
                    _cell(found.paper_protocol),
                    _cell(found.honest),
                    _paper_cell(found.paper),
                ]
            lines.append(f"| {fold} | {row} | " + " | ".join(cells) + " |")
    lines += ["", PROTOCOL_NOTE]
    if "on:paper" in columns:
        lines.append(ON_READINGS_NOTE)
    return "\n".join(lines) + "\n"


def write_results(
    out_dir: Path, name: str, records: Sequence[Record], meta: dict[str, object], title: str
) -> tuple[Path, Path]:
    """`<out>/<name>.json` (every number) and `<out>/<name>.md` (the table): the records turn
    into JSON here, and only here."""
    json_path, md_path = out_dir / f"{name}.json", out_dir / f"{name}.md"
    document = ResultsDocument(name, meta | {"environment": environment()}, tuple(records))
    write_json(json_path, document.to_json())
    write_text(md_path, markdown_table(records, title))
    return json_path, md_path


def joint_text(joint: Mapping[str, Any]) -> str:
    """What the egocentric rows trained on beside the Robot Pairs (`--joint-with`)."""
    trials = ", ".join(f"{r.upper()} {n}" for r, n in dict(joint.get("train_trials", {})).items())
    return (
        f"The egocentric rows also trained on the train trials of `{joint.get('dataset')}` "
        f"({trials}; each labelled by its own outcome); the epochs, dev, test and the "
        "baselines are the Robot Pairs'."
    )
