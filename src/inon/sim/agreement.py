"""How often the simulator's five-trial outcome matches the real robot's label.

As the paper rounds a mixed outcome to no, a pair is yes only when every one of its trials is.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from inon.data import RobotPair
from inon.sim.scene import Outcome

RELATIONS = ("in", "on")
# The robot's ON labels follow two readings: in dev and test an object inside a cup is also ON
# it (supported by it, the definition the simulator labels with), while in train it is not
# (ON = perched on the target, not contained in it). `on_top` scores the simulator under the
# second reading: supported, and not resting on a container's floor. It is reported beside
# `on`, never instead of it.
SECONDARY = "on_top"
FOLDS = ("train", "dev", "test")


def three_way(yes_trials: int, trials: int) -> str:
    """The paper's pair annotation: yes (all trials), no (none) or maybe (mixed)."""
    if yes_trials == trials:
        return "yes"
    return "no" if yes_trials == 0 else "maybe"


@dataclass(frozen=True)
class PairComparison:
    grasped: str
    target: str
    fold: str
    relation: str
    robot: int
    sim: int
    sim_yes_trials: int
    sim_trials: int


@dataclass
class AgreementReport:
    comparisons: list[PairComparison]
    missing: list[tuple[str, str]] = field(default_factory=list)  # robot pairs not simulated

    def subset(self, fold: str | None = None, relation: str | None = None) -> list[PairComparison]:
        return [
            c
            for c in self.comparisons
            if (fold is None or c.fold == fold) and (relation is None or c.relation == relation)
        ]

    def rate(self, fold: str | None = None, relation: str | None = None) -> tuple[int, int]:
        """(agreeing pairs, pairs)."""
        rows = self.subset(fold, relation)
        return sum(c.robot == c.sim for c in rows), len(rows)

    def confusion(self, relation: str) -> dict[str, int]:
        """Counts keyed robot_<y|n>_sim_<y|n>."""
        counts = {f"robot_{r}_sim_{s}": 0 for r in "yn" for s in "yn"}
        for c in self.subset(relation=relation):
            counts[f"robot_{'y' if c.robot else 'n'}_sim_{'y' if c.sim else 'n'}"] += 1
        return counts

    def disagreements(self) -> list[PairComparison]:
        return [c for c in self.comparisons if c.robot != c.sim and c.relation in RELATIONS]

    def to_dict(self) -> dict[str, Any]:
        table = []
        for relation in (*RELATIONS, SECONDARY):
            for fold in (*FOLDS, None):
                agree, total = self.rate(fold, relation)
                table.append(
                    {
                        "fold": fold or "all",
                        "relation": relation,
                        "pairs": total,
                        "agree": agree,
                        "agreement": agree / total if total else None,
                    }
                )
        return {
            "agreement": table,
            "confusion": {relation: self.confusion(relation) for relation in RELATIONS},
            "disagreements": [
                {**asdict(c), "sim_annotation": three_way(c.sim_yes_trials, c.sim_trials)}
                for c in self.disagreements()
            ],
            "missing_pairs": [list(pair) for pair in self.missing],
        }

    def lines(self) -> list[str]:
        out = [
            "agreement of the simulator's 5-trial outcome with the robot's label",
            f"{'relation':<9}{'fold':<7}{'pairs':>6}{'agree':>7}{'rate':>8}",
        ]
        for relation in (*RELATIONS, SECONDARY):
            for fold in (*FOLDS, None):
                agree, total = self.rate(fold, relation)
                if not total:
                    continue
                out.append(
                    f"{relation:<9}{fold or 'all':<7}{total:>6}{agree:>7}{agree / total:>8.1%}"
                )
        if self.subset(relation=SECONDARY):
            out.append(
                "on_top: ON read as 'perched on O_T, not resting on its floor' (the "
                "train labels' reading; dev/test labels count inside as ON too)"
            )
        for relation in RELATIONS:
            c = self.confusion(relation)
            out.append(
                f"confusion {relation}: robot yes -> sim yes {c['robot_y_sim_y']}, "
                f"sim no {c['robot_y_sim_n']}; robot no -> sim yes {c['robot_n_sim_y']}, "
                f"sim no {c['robot_n_sim_n']}"
            )
        wrong = self.disagreements()
        out.append(f"{len(wrong)} disagreeing pair-relations:")
        for c in wrong:
            verdict = three_way(c.sim_yes_trials, c.sim_trials)
            out.append(
                f"  {c.relation:<3}{c.fold:<6}{c.grasped} -> {c.target}: robot "
                f"{'yes' if c.robot else 'no'}, sim {verdict} "
                f"({c.sim_yes_trials}/{c.sim_trials} trials yes)"
            )
        if self.missing:
            out.append(
                f"{len(self.missing)} robot pairs have no simulated trials, e.g. "
                f"{self.missing[0][0]} -> {self.missing[0][1]}"
            )
        return out


def compare(
    robot_pairs: Sequence[RobotPair],
    sim_labels: Mapping[tuple[str, str], Mapping[str, Sequence[int | None]]],
) -> AgreementReport:
    """`sim_labels[(grasped, target)]["in" | "on"]` holds the per-trial labels (1/0)."""
    report = AgreementReport([])
    for pair in robot_pairs:
        labels = sim_labels.get((pair.grasped, pair.target))
        if not labels:
            report.missing.append((pair.grasped, pair.target))
            continue
        for relation in (*RELATIONS, SECONDARY):
            robot = pair.label("on" if relation == SECONDARY else relation)
            trials = [v for v in labels.get(relation, ()) if v is not None]
            if robot is None or not trials:
                continue
            yes = sum(trials)
            report.comparisons.append(
                PairComparison(
                    pair.grasped,
                    pair.target,
                    pair.fold,
                    relation,
                    int(robot),
                    int(yes == len(trials)),
                    yes,
                    len(trials),
                )
            )
    return report


def labels_from_index(
    rows: Sequence[Mapping[str, Any]],
) -> dict[tuple[str, str], dict[str, list[int | None]]]:
    """Per-pair trial labels from a trial dataset's index rows."""
    labels: dict[tuple[str, str], dict[str, list[int | None]]] = {}
    for row in sorted(rows, key=lambda r: (r["grasped"], r["target"], r["trial"])):
        entry = labels.setdefault((row["grasped"], row["target"]), {"in": [], "on": []})
        entry["in"].append(row["label_in"])
        entry["on"].append(row["label_on"])
    return labels


def outcome_labels(outcomes: Sequence[Outcome]) -> dict[str, list[int | None]]:
    """Per-trial labels of one pair from physics outcomes, with the secondary ON reading."""
    return {
        "in": [o.label_in for o in outcomes],
        "on": [o.label_on for o in outcomes],
        SECONDARY: [int(bool(o.label_on) and not o.rests_on_floor) for o in outcomes],
    }
