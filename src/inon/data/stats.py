"""The paper's Table I (fold sizes), computed from the data."""

from __future__ import annotations

from dataclasses import dataclass

from inon.choices import FOLDS
from inon.data.pairs import AllPairs, RobotPairs
from inon.objects import ObjectTable

# Table I of the paper, as printed.
PAPER_TABLE_I = {
    "train": {
        "objects": 51,
        "containers": 17,
        "robot_in": 191,
        "robot_on": 191,
        "all_in": 800,
        "all_on": 2500,
    },
    "dev": {
        "objects": 20,
        "containers": 5,
        "robot_in": 47,
        "robot_on": 58,
        "all_in": 100,
        "all_on": 400,
    },
    "test": {
        "objects": 19,
        "containers": 6,
        "robot_in": 60,
        "robot_on": 60,
        "all_in": 114,
        "all_on": 361,
    },
}
COLUMNS = ("objects", "containers", "robot_in", "robot_on", "all_in", "all_on")


@dataclass(frozen=True)
class FoldSizes:
    fold: str
    objects: int
    containers: int
    robot_in: int
    robot_on: int
    all_in: int
    all_on: int


def table_i(objects: ObjectTable, all_pairs: AllPairs, robot_pairs: RobotPairs) -> list[FoldSizes]:
    rows = []
    for fold in FOLDS:
        members = objects.in_fold(fold)
        rows.append(
            FoldSizes(
                fold,
                len(members),
                sum(o.is_container for o in members),
                len(robot_pairs.get(fold, "in")),
                len(robot_pairs.get(fold, "on")),
                len(all_pairs.get(fold, "in")),
                len(all_pairs.get(fold, "on")),
            )
        )
    return rows


def table_i_markdown(rows: list[FoldSizes]) -> str:
    """Markdown table; a cell that differs from the paper shows the paper's figure beside it."""
    head = (
        "| Fold | Objects Y | Containers C | Robot Pairs in | Robot Pairs on "
        "| All Pairs in | All Pairs on |"
    )
    lines = [head, "|---|" + "---:|" * len(COLUMNS)]
    for row in rows:
        cells = []
        for column in COLUMNS:
            ours, paper = getattr(row, column), PAPER_TABLE_I[row.fold][column]
            cells.append(str(ours) if ours == paper else f"{ours} (paper {paper})")
        lines.append(f"| {row.fold} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
