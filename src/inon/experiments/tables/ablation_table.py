"""The ablation's markdown (`inon experiment ablation` writes it; `inon report figures-block` puts
it in the README's figures block): light, no model or encoder is imported."""

from __future__ import annotations

from collections.abc import Sequence

from inon.choices import EVAL_FOLDS
from inon.records import Record


def _value(
    records: Sequence[Record],
    table: str,
    row: str,
    relation: str,
    fold: str,
    reading: str | None,
) -> str:
    for r in records:
        if (r.table, r.row, r.relation, r.fold) != (table, row, relation, fold):
            continue
        if reading is not None and r.on_reading != reading:
            continue
        return "—" if r.honest is None else f"{r.honest.mean:.2f}"
    return "—"


# The columns of each table: (relation, ON reading or None for any, heading).
ROBOT_COLUMNS = (
    ("in", None, "IN"),
    ("on", "labelled", "ON as labelled"),
    ("on", "paper", "ON, paper's reading"),
)
ALL_COLUMNS = (("in", None, "IN"), ("on", None, "ON"))


def _table(
    records: Sequence[Record],
    table: str,
    name: str,
    columns: tuple[tuple[str, str | None, str], ...],
) -> list[str]:
    """One table's lines: a row per row label of `table`, dev then test of each column."""
    rows = dict.fromkeys(r.row for r in records if r.table == table)
    headings = [f"{fold} {heading}" for fold in EVAL_FOLDS for _, _, heading in columns]
    lines = [
        f"| {name} row | " + " | ".join(headings) + " |",
        "|---|" + "---:|" * len(headings),
    ]
    for row in rows:
        cells = [
            _value(records, table, row, relation, fold, reading)
            for fold in EVAL_FOLDS
            for relation, reading, _ in columns
        ]
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    return lines


def ablation_markdown(records: Sequence[Record], command: str) -> str:
    """Two tables (Robot Pairs, All Pairs), dev and test of each row, and the command."""
    lines = [
        "### Ablation: logistic regressions on G, P and G+P (nothing seeded)",
        "",
        f"`{command}`. Penalty and class weighting chosen on dev; one figure per cell. "
        "Robot Pairs ON is trained on the labels as they are (as labelled) or on the paper's "
        "reading (ON := ON or IN; it changes train labels only: dev and test are the same "
        "under both). A row ending in soft fits the crowd's vote shares, not the rounded "
        "labels."
        + (
            " A correction row takes the logit of P's shares unpenalised and corrects it "
            "with G (or L+V+G: 8 principal components per object of each embedding). A row "
            "ending in cv is chosen by 5-fold cross-validation over train+dev grouped by "
            "object (Robot Pairs dealt 10 times, All Pairs twice) and fitted on train+dev: "
            "its dev cell is the cross-validated accuracy over train+dev's held-out pairs "
            "(as labelled, train's ON labels of pairs that landed IN mean no, dev's yes: "
            "those cells mix the two)."
            if any(" correction" in r or r.endswith(" cv") for r in (rec.row for rec in records))
            else ""
        ),
        "",
        *_table(records, "robotpairs", "Robot Pairs", ROBOT_COLUMNS),
        "",
        *_table(records, "allpairs", "All Pairs", ALL_COLUMNS),
    ]
    return "\n".join(lines) + "\n"
