"""The egocentric results on disk: the JSON with every number, and its markdown."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from inon._io import write_json, write_text
from inon.experiments.engine.results_writer import environment, joint_text, markdown_table
from inon.experiments.engine.spec import BASELINES
from inon.experiments.tables.egocentric.tables import (
    EXPERIMENT_NAME,
    TABLE_A2_LABELS,
    TABLE_II_LABELS,
)
from inon.records import FoldCoverage, ResultsDocument


def render_markdown(result: ResultsDocument) -> str:
    """Coverage of the Robot Pairs, then Table II and Table A2 beside the paper's numbers."""
    meta = result.meta
    lines = [
        f"Trials: `{meta['dataset']}` ({meta['trials_used']} of {meta['dataset_trials']} "
        "trials belong to Robot Pairs).",
        "",
        "| relation | fold | Robot Pairs found | trials | missing (first 5) |",
        "|---|---|---:|---:|---|",
    ]
    coverage: tuple[FoldCoverage, ...] = meta["coverage"]
    for row in coverage:
        missing = ", ".join(row.missing[:5]) + (" …" if len(row.missing) > 5 else "")
        lines.append(
            f"| {row.relation} | {row.fold} | {row.found}/{row.expected} "
            f"| {row.trials} | {missing or '—'} |"
        )
    if meta.get("scoring"):
        lines += ["", f"Labels: {meta['labels']}; scored {meta['scoring']}."]
    joint = meta.get("joint_with")
    if joint:
        lines += ["", joint_text(joint)]
    records = result.records
    tables = (
        ("Table II — egocentric models on Robot Pairs (RGB-D trials)", TABLE_II_LABELS),
        ("Table A2 — ablations on Robot Pairs (RGB-D trials)", TABLE_A2_LABELS),
    )
    for title, labels in tables:
        chosen = [record for record in records if record.row in labels]
        if chosen:
            lines += ["", markdown_table(chosen, title)]
    not_run = rows_not_run(result)
    if not_run:
        lines += [
            "",
            f"Rows not run here: {', '.join(not_run)} (`inon reproduce --full`, or "
            "`inon experiment robotpairs --trials DATASET --table A2`).",
        ]
    return "\n".join(lines) + "\n"


def rows_not_run(result: ResultsDocument) -> list[str]:
    """The learned rows of Table II and A2 that this result does not have (a run of some rows:
    `inon reproduce` leaves out Table A2's egocentric rows that are not in Table II)."""
    present = {record.row for record in result.records}
    learned = (label for label in (*TABLE_II_LABELS, *TABLE_A2_LABELS) if label not in BASELINES)
    return [label for label in dict.fromkeys(learned) if label not in present]


def write_egocentric_results(out_dir: str | Path, result: ResultsDocument) -> tuple[Path, Path]:
    """`<out>/robotpairs_ego.json` (every number, with the environment) and `.md`: the
    records turn into JSON here."""
    out_dir = Path(out_dir)
    json_path = out_dir / f"{EXPERIMENT_NAME}.json"
    md_path = out_dir / f"{EXPERIMENT_NAME}.md"
    document = replace(result, meta=result.meta | {"environment": environment()})
    write_json(json_path, document.to_json())
    write_text(md_path, render_markdown(result))
    return json_path, md_path
