"""Experiment results on disk: one JSON with every number, and a markdown table beside it."""

from __future__ import annotations

import platform
import sys
from pathlib import Path
from typing import Any

from inon import __version__
from inon._io import write_json, write_text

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


def _cell(stats: dict[str, float] | None) -> str:
    if not stats:
        return "—"
    return f"{stats['mean']:.2f} ± {stats['std']:.2f}"


def _paper_cell(value: list[float] | tuple[float, float] | None) -> str:
    return "—" if value is None else f"{value[0]:.2f} ± {value[1]:.2f}"


def markdown_table(records: list[dict[str, Any]], title: str) -> str:
    """Rows x (IN, ON): ours under the paper's protocol, ours honest (test: epoch chosen on
    dev), and the paper's reported figure."""
    lines = [f"### {title}", ""]
    header = (
        "| Fold | Model | IN (paper protocol) | IN (honest) | IN paper "
        "| ON (paper protocol) | ON (honest) | ON paper |"
    )
    lines += [header, "|---|---|---:|---:|---:|---:|---:|---:|"]
    for fold in ("dev", "test"):
        by_row: dict[str, dict[str, dict[str, Any]]] = {}
        for record in records:
            if record["fold"] == fold:
                by_row.setdefault(record["row"], {})[record["relation"]] = record
        order = sorted(by_row, key=lambda r: ROW_ORDER.index(r) if r in ROW_ORDER else 99)
        for row in order:
            cells = []
            for relation in ("in", "on"):
                record = by_row[row].get(relation)
                if record is None:
                    cells += ["—", "—", "—"]
                    continue
                cells += [
                    _cell(record.get("paper_protocol")),
                    _cell(record.get("honest")),
                    _paper_cell(record.get("paper")),
                ]
            lines.append(f"| {fold} | {row} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Paper protocol: per seed, the best accuracy over the epochs on the fold shown (as the "
        "paper reports). Honest: per seed, the epoch with the best dev accuracy, evaluated on "
        "the fold shown (for dev the two coincide). Mean ± std over seeds.",
    ]
    return "\n".join(lines) + "\n"


def write_results(
    out_dir: Path, name: str, records: list[dict[str, Any]], meta: dict[str, Any], title: str
) -> tuple[Path, Path]:
    """`<out>/<name>.json` (every number) and `<out>/<name>.md` (the table)."""
    json_path, md_path = out_dir / f"{name}.json", out_dir / f"{name}.md"
    write_json(
        json_path,
        {"experiment": name, "meta": meta | {"environment": environment()}, "records": records},
    )
    write_text(md_path, markdown_table(records, title))
    return json_path, md_path
