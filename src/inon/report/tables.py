"""The paper's tables as report data: which experiment file and rows each one shows, and the
results table, the paper's figure beside ours, as a document table (`inon.report.document`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from inon.choices import EVAL_FOLDS as FOLDS
from inon.choices import RELATIONS
from inon.experiments.engine.results_writer import (
    ON_READINGS_NOTE,
    PROTOCOL_NOTE,
    ROW_ORDER,
    column,
    column_titles,
)
from inon.experiments.engine.spec import (
    ATTENTION_ROW,
    BASELINES,
    ROBOT_EGO_ROWS,
    ROBOT_NO_EGO_ROWS,
    TABLE_II_ROWS,
)
from inon.records import Record, Stats
from inon.report.document import Block, Cell, Column, Inline, Marginal, Paragraph, Row, Span, Table
from inon.report.results_reader import Results

TABLE_II_LABELS = (*(row.label for row in TABLE_II_ROWS), *BASELINES)
TABLE_A2_LABELS = (
    *(row.label for row in (*ROBOT_NO_EGO_ROWS, *ROBOT_EGO_ROWS, ATTENTION_ROW)),
    *BASELINES,
)


@dataclass(frozen=True)
class TableSpec:
    """One table of the report: the experiment file it comes from and the rows it shows."""

    anchor: str
    title: str
    experiment: str
    rows: tuple[str, ...] | None  # None: every row of the file
    run_hint: str  # the command that writes the experiment file


TABLES = (
    TableSpec(
        "table-ii",
        "Table II — egocentric models on Robot Pairs (RGB-D trials)",
        "robotpairs_ego",
        TABLE_II_LABELS,
        "inon experiment robotpairs --trials DATASET",
    ),
    TableSpec(
        "table-a1",
        "Table A1 — object data on All Pairs (human judgements)",
        "allpairs",
        None,
        "inon experiment allpairs",
    ),
    TableSpec(
        "table-a2",
        "Table A2 — ablations on Robot Pairs (RGB-D trials)",
        "robotpairs_ego",
        TABLE_A2_LABELS,
        "inon experiment robotpairs --trials DATASET",
    ),
    TableSpec(
        "table-a2-no-ego",
        "Table A2 without egocentric input — every Robot Pair",
        "robotpairs_no_ego",
        None,
        "inon experiment robotpairs-no-ego",
    ),
)


def table_records(results: Results, spec: TableSpec) -> list[Record]:
    experiment = results.get(spec.experiment)
    return [] if experiment is None else experiment.select(spec.rows)


def row_order(records: Sequence[Record]) -> list[str]:
    """The table's row labels in the paper's order (unknown labels last, as found)."""
    labels = list(dict.fromkeys(r.row for r in records))
    return sorted(labels, key=lambda r: ROW_ORDER.index(r) if r in ROW_ORDER else len(ROW_ORDER))


def by_cell(records: Sequence[Record]) -> dict[tuple[str, str, str], Record]:
    """(fold, row, column) -> record; the column is the relation, or "on:paper" for ON read
    the paper's way (`inon.experiments.engine.results_writer.column`)."""
    return {(r.fold, r.row, column(r)): r for r in records}


def beats_paper(ours: Stats | None, paper: tuple[float, float] | None) -> bool | None:
    """Whether our mean is above the paper's, at the two decimals both are shown with; None
    when there is nothing to compare."""
    if ours is None or paper is None:
        return None
    return round(ours.mean, 2) > round(paper[0], 2)


def _stats_cell(stats: Stats | None, paper: tuple[float, float] | None, row: str) -> Cell:
    if stats is None:
        return Cell("—", "num missing")
    text: list[Inline] = [f"{stats.mean:.2f}", Span(f" ± {stats.std:.2f}", "sd")]
    # Beating the paper's majority class or random guess means nothing: not highlighted.
    beat = None if row in BASELINES else beats_paper(stats, paper)
    if beat is None or paper is None:
        return Cell(tuple(text), "num")
    delta = round(stats.mean, 2) - round(paper[0], 2)
    hint = f"{delta:+.2f} vs the paper"
    if not beat:
        return Cell(tuple(text), "num", hint)
    return Cell((*text, Marginal(f"{delta:+.2f}", "delta")), "num beat", hint)


def _paper_cell(paper: tuple[float, float] | None) -> Cell:
    if paper is None:
        return Cell("—", "num paper missing")
    return Cell((f"{paper[0]:.2f}", Span(f" ± {paper[1]:.2f}", "sd")), "num paper")


def results_table(records: Sequence[Record]) -> Table:
    """Rows grouped by fold; per relation our two protocols, then the paper's figure. A cell
    where our mean is above the paper's is highlighted and shows the difference (HTML)."""
    cells = by_cell(records)
    rows = row_order(records)
    titles = column_titles(records) or {rel: rel.upper() for rel in RELATIONS}
    columns = [Column("Fold"), Column("Model")]
    for title in titles.values():
        columns += [
            Column("ours, paper protocol", title, numeric=True),
            Column("ours, honest", title, numeric=True),
            Column("paper", title, numeric=True, css="paper"),
        ]
    body = []
    for fold in FOLDS:
        fold_rows = [row for row in rows if any((fold, row, c) in cells for c in titles)]
        for position, row in enumerate(fold_rows):
            parts = [Cell(fold, "fold", rows=len(fold_rows), header=True)] if position == 0 else []
            parts.append(Cell(row, "model", header=True))
            for key in titles:
                record = cells.get((fold, row, key))
                if record is None:
                    parts.append(Cell("—", "num missing", span=3))
                    continue
                parts += [
                    _stats_cell(record.paper_protocol, record.paper, row),
                    _stats_cell(record.honest, record.paper, row),
                    _paper_cell(record.paper),
                ]
            body.append(Row(tuple(parts), "baseline" if row in BASELINES else None))
    return Table(tuple(columns), tuple(body), "results")


def results_blocks(records: Sequence[Record]) -> list[Block]:
    """A results table and what its figures are (both protocols; both readings of ON)."""
    notes = [PROTOCOL_NOTE]
    if "on:paper" in column_titles(records):
        notes.append(ON_READINGS_NOTE)
    notes.append(
        "In the HTML page, highlighted cells are above the paper's figure, by the difference shown."
    )
    return [results_table(records), Paragraph(" ".join(notes), "note")]


def beat_count(records: Sequence[Record]) -> tuple[int, int]:
    """(cells where our paper-protocol mean is above the paper's, cells compared); the
    baselines are not counted."""
    outcomes = [beats_paper(r.paper_protocol, r.paper) for r in records if r.row not in BASELINES]
    compared = [o for o in outcomes if o is not None]
    return sum(compared), len(compared)
