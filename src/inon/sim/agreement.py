"""How often the simulator's five-trial outcome matches the real robot's label.

As the paper rounds a mixed outcome to no, a pair is yes only when every one of its trials is.
ON is compared under both readings of the robot's ON labels (`inon.data.readings`): as
labelled, and as the paper defines ON (ON or IN). The simulator's own ON is one thing in every
fold: O_G supported by O_T and not touching the table (so an object inside a cup is ON it).
Under the paper's reading the simulator's trials are read the same way as the robot's: ON :=
ON or IN per trial (which changes a trial only when IN does not imply ON, e.g. with
`DropSettings.leaning_counts_in`: a long object leaning in a cup, its far end on the table).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from inon.choices import FOLDS, RELATIONS, one_of
from inon.data import RobotPair
from inon.data.readings import ON_READINGS, READING_TITLES, check_reading, read_pair
from inon.sim.scene import Outcome

# IN labels do not depend on the reading of ON: their rows say "both".
BOTH = "both"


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
    on_reading: str = BOTH  # the reading of the robot's ON label ("both" for IN)


@dataclass
class AgreementReport:
    comparisons: list[PairComparison]
    missing: list[tuple[str, str]] = field(default_factory=list)  # robot pairs not simulated

    def subset(
        self, fold: str | None = None, relation: str | None = None, reading: str | None = None
    ) -> list[PairComparison]:
        """`reading` None: ON as labelled (and every IN row)."""
        wanted = _reading_of(reading)
        return [
            c
            for c in self.comparisons
            if (fold is None or c.fold == fold)
            and (relation is None or c.relation == relation)
            and (c.relation == "in" or c.on_reading == wanted)
        ]

    def rate(
        self, fold: str | None = None, relation: str | None = None, reading: str | None = None
    ) -> tuple[int, int]:
        """(agreeing pairs, pairs); ON as labelled unless `reading` says otherwise."""
        rows = self.subset(fold, relation, reading)
        return sum(c.robot == c.sim for c in rows), len(rows)

    def confusion(self, relation: str, reading: str | None = None) -> dict[str, int]:
        """Counts keyed robot_<y|n>_sim_<y|n>."""
        counts = {f"robot_{r}_sim_{s}": 0 for r in "yn" for s in "yn"}
        for c in self.subset(relation=relation, reading=reading):
            counts[f"robot_{'y' if c.robot else 'n'}_sim_{'y' if c.sim else 'n'}"] += 1
        return counts

    def disagreements(self, reading: str | None = None) -> list[PairComparison]:
        return [c for c in self.subset(reading=reading) if c.robot != c.sim]

    def _rows(self) -> list[tuple[str, str, str | None]]:
        """(relation, reading, fold) of every line of the agreement table."""
        keys = [("in", BOTH)] + [("on", r) for r in ON_READINGS]
        return [(rel, reading, fold) for rel, reading in keys for fold in (*FOLDS, None)]

    def to_dict(self) -> dict[str, Any]:
        table = []
        for relation, reading, fold in self._rows():
            agree, total = self.rate(fold, relation, None if reading == BOTH else reading)
            table.append(
                {
                    "fold": fold or "all",
                    "relation": relation,
                    "on_reading": reading,
                    "pairs": total,
                    "agree": agree,
                    "agreement": agree / total if total else None,
                }
            )
        return {
            "agreement": table,
            "on_readings": dict(READING_TITLES),
            "confusion": {
                "in": self.confusion("in"),
                **{f"on:{r}": self.confusion("on", r) for r in ON_READINGS},
            },
            "disagreements": [
                {**asdict(c), "sim_annotation": three_way(c.sim_yes_trials, c.sim_trials)}
                for r in ON_READINGS
                for c in self.disagreements(r)
                if c.relation == "on" or r == ON_READINGS[0]
            ],
            "missing_pairs": [list(pair) for pair in self.missing],
        }

    def lines(self) -> list[str]:
        out = [
            "agreement of the simulator's 5-trial outcome with the robot's label",
            f"{'relation':<9}{'ON reading':<12}{'fold':<7}{'pairs':>6}{'agree':>7}{'rate':>8}",
        ]
        for relation, reading, fold in self._rows():
            agree, total = self.rate(fold, relation, None if reading == BOTH else reading)
            if not total:
                continue
            out.append(
                f"{relation:<9}{reading:<12}{fold or 'all':<7}{total:>6}{agree:>7}"
                f"{agree / total:>8.1%}"
            )
        out.append("ON readings: " + "; ".join(f"{k} = {v}" for k, v in READING_TITLES.items()))
        for relation, read in (("in", None), *(("on", r) for r in ON_READINGS)):
            c = self.confusion(relation, read)
            name = relation if read is None else f"{relation} ({read})"
            out.append(
                f"confusion {name}: robot yes -> sim yes {c['robot_y_sim_y']}, "
                f"sim no {c['robot_y_sim_n']}; robot no -> sim yes {c['robot_n_sim_y']}, "
                f"sim no {c['robot_n_sim_n']}"
            )
        for reading in ON_READINGS:
            wrong = self.disagreements(reading)
            out.append(f"{len(wrong)} disagreeing pair-relations (ON {reading}):")
            for pair in wrong:
                verdict = three_way(pair.sim_yes_trials, pair.sim_trials)
                out.append(
                    f"  {pair.relation:<3}{pair.fold:<6}{pair.grasped} -> {pair.target}: robot "
                    f"{'yes' if pair.robot else 'no'}, sim {verdict} "
                    f"({pair.sim_yes_trials}/{pair.sim_trials} trials yes)"
                )
        if self.missing:
            out.append(
                f"{len(self.missing)} robot pairs have no simulated trials, e.g. "
                f"{self.missing[0][0]} -> {self.missing[0][1]}"
            )
        return out


def _reading_of(reading: str | None) -> str:
    """The reading that ON rows are filtered by: as labelled unless named."""
    return check_reading(reading) if reading is not None else ON_READINGS[0]


def compare(
    robot_pairs: Sequence[RobotPair],
    sim_labels: Mapping[tuple[str, str], Mapping[str, Sequence[int | None]]],
) -> AgreementReport:
    """`sim_labels[(grasped, target)]["in" | "on"]` holds the per-trial labels (1/0). The robot
    pairs are as loaded (labelled); ON is compared under every reading."""
    report = AgreementReport([])
    for pair in robot_pairs:
        labels = sim_labels.get((pair.grasped, pair.target))
        if not labels:
            report.missing.append((pair.grasped, pair.target))
            continue
        for relation in RELATIONS:
            readings = (BOTH,) if relation == "in" else ON_READINGS
            for reading in readings:
                trials = _sim_trials(labels, relation, reading)
                on_reading = one_of(reading, ON_READINGS)  # None for IN's "both"
                read = pair if on_reading is None else read_pair(pair, on_reading)
                robot = read.label(relation)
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
                        reading,
                    )
                )
    return report


def _sim_trials(
    labels: Mapping[str, Sequence[int | None]], relation: str, reading: str
) -> list[int]:
    """The simulator's per-trial labels of `relation` under `reading` (ON := ON or IN under
    the paper's); trials without a label are left out."""
    values = list(labels.get(relation, ()))
    if relation == "on" and reading == "paper":
        inside = list(labels.get("in", ()))
        inside += [None] * (len(values) - len(inside))
        values = [v if v is None else max(v, i or 0) for v, i in zip(values, inside, strict=False)]
    return [int(v) for v in values if v is not None]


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
    """Per-trial labels of one pair from physics outcomes."""
    return {"in": [o.label_in for o in outcomes], "on": [o.label_on for o in outcomes]}
