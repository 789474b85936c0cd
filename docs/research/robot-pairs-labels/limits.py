"""What limits the goals on the real robot's outcomes, from one results folder.

    .venv/bin/python docs/research/robot-pairs-labels/limits.py RESULTS [--out docs/research/robot-pairs-labels.md]

Reads RESULTS/sim_agreement.json (`inon sim agreement --json ...`) and
RESULTS/robotpairs_no_ego.json (`inon experiment robotpairs-no-ego --out RESULTS`), the
robot's and the people's labels, and the physics prior of the default settings from the inon
cache (made by those runs; this script never simulates it). It writes a markdown report:

1. per fold, how often each source of evidence that needs no training (the majority class,
   the physics prior read as an answer, the simulator's five drops, the people's majority)
   agrees with the robot, and on the test fold the pairs where the robot's answer is backed
   by none of physics and people, with the robot's notes;
2. the simulator's train+dev disagreements with the robot (IN, and ON read the paper's way),
   each drop of each disagreeing pair simulated again here (5 drops, the settings of
   sim_agreement.json: the same drops, checked against its counts) to read its end state
   (O_T tipped over? O_G on the table, across the mouth, inside?), grouped by cause.

Nothing here chooses anything; dev and test are described, not used to pick.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from inon._io import write_text
from inon.data.cache import default_data_root
from inon.data.objects import load_objects
from inon.data.pairs import RobotPair, load_all_pairs, load_human_judgements, load_robot_pairs
from inon.data.readings import read_on
from inon.data.votes import load_vote_shares
from inon.experiments.tables.people import people_answers
from inon.experiments.tables.physics_row import _rule_scores, physics_rule
from inon.features.geometry import FIT_MARGIN, object_geometry
from inon.report.results_reader import Experiment, load_experiment
from inon.experiments.engine.physics_prior import PhysicsPrior, PriorConfig, physics_prior, prior_path
from inon.sim.runner import SimConfig, TrialSimulator
from inon.sim.scene import DropSettings
from inon.objects.shapes import quat_matrix

FOLDS = ("train", "dev", "test")
HEADLINE = "L+V+G+P pre"
READING_NAMES = {"labelled": "ON, as labelled", "paper": "ON, the paper's reading"}


class LimitsError(Exception):
    """A results file that this script cannot read, or one made by other code."""

    def __init__(self, message: str, path: Path) -> None:
        super().__init__(f"{path}: {message}")


def _load_json_doc(path: Path) -> dict[str, Any]:
    if not path.exists():
        raise LimitsError("missing (run the command named in this script's docstring)", path)
    found = load_experiment(path)
    if isinstance(found, Experiment):
        return {"experiment": found}
    document = found[1]
    if not isinstance(document, dict):
        raise LimitsError("not a JSON object", path)
    return document


def _robot_notes(root: Path) -> dict[tuple[str, str], str]:
    """The robot operators' free-text notes per pair (both notes columns joined), keyed by
    the object table's names."""
    objects = load_objects(root)
    notes: dict[tuple[str, str], str] = {}
    for fold in FOLDS:
        path = root / "src" / "robo_exec_gt" / f"{fold}.labels.csv"
        with path.open(newline="", encoding="utf-8") as handle:
            for row in csv.DictReader(handle):
                parts = [p.strip() for p in (row.get("Pair") or "").split("+")]
                if len(parts) != 2:
                    continue
                text = "; ".join(
                    v.strip()
                    for k in ("Notes", "Jesse RGB Annotation Notes")
                    if (v := row.get(k) or "").strip()
                )
                if text:
                    key = (objects.resolve(parts[0]).name, objects.resolve(parts[1]).name)
                    notes[key] = text
    return notes


def _note(notes: dict[tuple[str, str], str], pair: RobotPair) -> str:
    return notes.get((pair.grasped, pair.target), "").replace("|", "/")


def _sim_answers(
    agreement: dict[str, Any], pairs: Sequence[RobotPair], relation: str, reading: str
) -> dict[tuple[str, str], int]:
    """The simulator's five-drop answer per pair: the robot's label unless listed as a
    disagreement in sim_agreement.json (which lists every disagreeing pair)."""
    wrong = {
        (d["grasped"], d["target"]): d["sim"]
        for d in agreement["disagreements"]
        if d["relation"] == relation and (relation == "in" or d["on_reading"] == reading)
    }
    return {
        (p.grasped, p.target): wrong.get((p.grasped, p.target), int(p.label(relation) or 0))
        for p in pairs
    }


def _accuracy(answers: dict[tuple[str, str], int], pairs: Sequence[RobotPair], rel: str) -> str:
    found = [
        (answers[(p.grasped, p.target)], p.label(rel))
        for p in pairs
        if (p.grasped, p.target) in answers
    ]
    if not found:
        return "—"
    agree = sum(a == b for a, b in found)
    return f"{agree / len(found):.2f} ({agree}/{len(found)})"


def _record_value(experiment: Experiment, row: str, relation: str, reading: str) -> float | None:
    for record in experiment.records:
        if (record.row, record.relation, record.fold) != (row, relation, "test"):
            continue
        if relation == "in" or (record.on_reading or "labelled") == reading:
            return None if record.honest is None else record.honest.mean
    return None


@dataclass(frozen=True)
class Drop:
    """One simulated drop's end state."""

    label_in: int
    label_on: int
    touches_target: bool
    touches_table: bool
    target_tilt_deg: float
    depth_below_rim_m: float
    grasped_height_m: float


def _drops(sim: TrialSimulator, grasped: str, target: str, trials: int) -> list[Drop]:
    out = []
    for trial in range(trials):
        outcome = sim.outcome(grasped, target, trial)
        _, orientation = sim.scene.object_pose("target")
        up = quat_matrix(orientation)[2][2]
        _, g_orientation = sim.scene.object_pose("grasped")
        model = sim.catalog.resolve(grasped)
        points = model.surface_points() @ np.array(quat_matrix(g_orientation)).T
        out.append(
            Drop(
                outcome.label_in,
                outcome.label_on,
                outcome.touches_target,
                outcome.touches_table,
                math.degrees(math.acos(max(-1.0, min(1.0, up)))),
                outcome.depth_below_rim_m,
                float(np.ptp(points[:, 2])),
            )
        )
    return out


# Causes, and what would fix the physics (see docs/simulator.md).
CAUSES: dict[str, str] = {
    "O_T tipped over": "the catalog's cups weigh 20-40 g and stand free; the robot's notes say "
    "its cups were fixed to the table (`DropSettings.fixed_targets`, scored by `inon sim tune`)",
    "O_G too wide for the rigid mouth": "O_G's narrowest cross-section does not pass 92% of the "
    "mouth, so the simulated operator cannot turn it in and the rigid body stays across the rim, "
    "where the robot's (the notes: 'in/on') wedged corner-first partly into the plastic cup: an "
    "outcome rule that counts O_G wedged in the mouth (supported by the rim only, its lowest "
    "point below it) as IN, or a compliant rim (pybullet's contact stiffness on the cups)",
    "O_G rests across or in the mouth, not deep enough": "O_G fits but stops high in the mouth "
    "(less than `in_depth_fraction` of its height below the rim); whether the robot's was IN "
    "depends on how deep is inside",
    "O_G touches O_T and the table": "a long object leaning in or against a container, one "
    "end on the table: `leaning_counts_in` needs its deepest point inside the mouth 40% of the "
    "depth below the rim, and a hammer that ends beside the cup has none; the robot's went "
    "in (putting long objects in narrow end first: `end_first`, scored by `inon sim tune`)",
    "O_G falls off onto the table": "the simulator's drop ends beside the target where the "
    "robot's stayed: less bounce or more friction on small tops, or a lower release",
    "O_G stays on the target": "the simulator keeps O_G on a small or round target where the "
    "robot's fell off: more placement error for large objects, a harder release",
    "O_G goes in": "the simulator's O_G sinks into the mouth where the robot's stayed on the "
    "rim or outside: a tighter fit margin, or a deeper `in_depth_fraction`",
    "mixed: at least 3 of 5 drops as the robot": "the simulator mostly agrees; the all-five "
    "rule of the paper's rounding makes a 3/5 or 4/5 a no (within the noise of 5 drops)",
}


def _cause(relation: str, robot: int, drops: list[Drop], fits: bool) -> str:
    """One cause per disagreeing pair, from the drops that disagree with the robot."""

    def yes(d: Drop) -> int:
        return d.label_in if relation == "in" else max(d.label_in, d.label_on)

    same = sum(yes(d) == robot for d in drops)
    if robot == 1 and same >= 3:
        return "mixed: at least 3 of 5 drops as the robot"
    wrong = [d for d in drops if yes(d) != robot]
    votes: Counter[str] = Counter()
    for d in wrong:
        if robot == 1:
            if d.target_tilt_deg > DropSettings().max_container_tilt_deg:
                votes["O_T tipped over"] += 1
            elif d.touches_target and d.touches_table:
                votes["O_G touches O_T and the table"] += 1
            elif d.touches_table:
                votes["O_G falls off onto the table"] += 1
            elif relation == "in" and not fits:
                votes["O_G too wide for the rigid mouth"] += 1
            else:
                votes["O_G rests across or in the mouth, not deep enough"] += 1
        else:
            votes["O_G goes in" if d.label_in else "O_G stays on the target"] += 1
    return votes.most_common(1)[0][0]


def _evidence_section(
    robot_all: Any,
    judgements: Any,
    prior: PhysicsPrior,
    agreement: dict[str, Any],
    experiment: Experiment,
    notes: dict[tuple[str, str], str],
) -> tuple[list[str], list[str]]:
    lines: list[str] = []
    checks: list[str] = []
    for relation, reading in (("in", "labelled"), ("on", "labelled"), ("on", "paper")):
        robot = read_on(robot_all, reading)
        folds = {f: robot.get(f, relation) for f in FOLDS}
        train = folds["train"]
        yes_share = {f: np.mean([p.label(relation) for p in folds[f]]) for f in FOLDS}
        majority = int(yes_share["train"] >= 0.5)
        rule, threshold, _ = physics_rule(prior, train, relation)
        people = people_answers(judgements, relation)
        title = "IN" if relation == "in" else READING_NAMES[reading]
        lines += [
            "",
            f"**{title}** (train share of yes {yes_share['train']:.2f}, dev "
            f"{yes_share['dev']:.2f}, test {yes_share['test']:.2f}; the physics rule chosen on "
            f"train: {rule} share >= {threshold:.2f})",
            "",
            "| Source (no training) | train | dev | test |",
            "|---|---:|---:|---:|",
        ]
        sources: dict[str, dict[str, dict[tuple[str, str], int]]] = defaultdict(dict)
        for fold in FOLDS:
            pairs = folds[fold]
            keys = [(p.grasped, p.target) for p in pairs]
            scores = _rule_scores(prior, pairs, relation, rule) if pairs else np.zeros(0)
            sources["majority class (train's)"][fold] = {k: majority for k in keys}
            sources["physics prior as an answer (3 drops)"][fold] = {
                k: int(s >= threshold - 1e-9) for k, s in zip(keys, scores, strict=True)
            }
            sources["simulator, five drops"][fold] = _sim_answers(
                agreement, pairs, relation, reading
            )
            sources["people's majority"][fold] = {
                k: people[(fold, *k)] for k in keys if (fold, *k) in people
            }
        for name, by_fold in sources.items():
            cells = [_accuracy(by_fold[f], folds[f], relation) for f in FOLDS]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        headline = _record_value(experiment, HEADLINE, relation, reading)
        lines.append(
            f"| the learned headline row ({HEADLINE}, for reference) | | | "
            f"{'—' if headline is None else f'{headline:.2f}'} |"
        )
        # The recomputed physics and MC figures must be the results file's.
        for name, row in (
            ("physics prior as an answer (3 drops)", "physics, no training"),
            ("majority class (train's)", "MC"),
        ):
            test = sources[name]["test"]
            mine = float(
                np.mean([test[(p.grasped, p.target)] == p.label(relation) for p in folds["test"]])
            )
            theirs = _record_value(experiment, row, relation, reading)
            if theirs is None or abs(mine - theirs) > 1e-9:
                checks.append(f"{title}: {row} recomputed {mine:.3f}, file {theirs}")
        unbacked_by_fold: dict[str, list[tuple[RobotPair, int, int, int, int | None]]] = {}
        for fold in ("dev", "test"):
            unbacked_by_fold[fold] = []
            for p in folds[fold]:
                key = (p.grasped, p.target)
                label = int(p.label(relation) or 0)
                phys = sources["physics prior as an answer (3 drops)"][fold][key]
                sim = sources["simulator, five drops"][fold][key]
                person = sources["people's majority"][fold].get(key)
                if not (label in (phys, sim) or person == label):
                    unbacked_by_fold[fold].append((p, label, phys, sim, person))
        unbacked = unbacked_by_fold["test"]
        n = len(folds["test"])
        no_pairs = sum(1 for p in folds["test"] if not p.label(relation))
        unbacked_no = sum(1 for u in unbacked if u[1] == 0)
        dev_n, dev_unbacked = len(folds["dev"]), len(unbacked_by_fold["dev"])
        lines += [
            "",
            f"Test: on {n - len(unbacked)} of {n} pairs ({(n - len(unbacked)) / n:.2f}) the "
            "robot's answer is that of the physics prior, the simulator or the people; on the "
            f"other {len(unbacked)} all three say the opposite ({unbacked_no} of them among the "
            f"{no_pairs} pairs the robot labelled no). On dev: {dev_unbacked} of {dev_n} "
            f"({dev_unbacked / dev_n:.2f}). The test pairs:",
        ]
        if unbacked:
            lines += [
                "",
                "| Test pair | robot | prior | sim | people | robot's notes |",
                "|---|---|---|---|---|---|",
            ]
            for p, label, phys, sim, person in unbacked:
                yn = {1: "yes", 0: "no", None: "—"}
                lines.append(
                    f"| {p.grasped} + {p.target} | {yn[label]} | {yn[phys]} | {yn[sim]} | "
                    f"{yn[person]} | {_note(notes, p)} |"
                )
    return lines, checks


def _disagreement_section(
    robot_all: Any, agreement: dict[str, Any], notes: dict[tuple[str, str], str], path: Path
) -> tuple[list[str], float]:
    producer = agreement.get("producer") or {}
    trials = 5
    config = SimConfig(trials=trials, seed=int(producer.get("seed", 0)), render=False)
    recorded = producer.get("settings")
    if recorded is not None and recorded != config.record()["settings"]:
        raise LimitsError("made with other drop settings than today's defaults", path)
    wanted = [
        d
        for d in agreement["disagreements"]
        if d["fold"] in ("train", "dev") and (d["relation"] == "in" or d["on_reading"] == "paper")
    ]
    by_name = {(p.grasped, p.target): p for p in robot_all.pairs}
    start = time.process_time()
    cache: dict[tuple[str, str], list[Drop]] = {}
    rows: dict[str, list[tuple[str, str]]] = defaultdict(list)
    with TrialSimulator(config) as sim:
        for d in wanted:
            key = (d["grasped"], d["target"])
            if key not in cache:
                cache[key] = _drops(sim, *key, trials)
            drops = cache[key]
            relation = d["relation"]
            yes = sum(
                dr.label_in if relation == "in" else max(dr.label_in, dr.label_on) for dr in drops
            )
            if yes != d["sim_yes_trials"]:
                raise LimitsError(
                    f"{key[0]} + {key[1]} {relation}: {yes} of 5 drops yes here, "
                    f"{d['sim_yes_trials']} in the file (other code or settings)",
                    path,
                )
            pair = by_name[key]
            g = object_geometry(sim.catalog.resolve(key[0]))
            t = object_geometry(sim.catalog.resolve(key[1]))
            fits = t.container and g.narrowest_radius <= t.opening_radius * FIT_MARGIN
            cause = _cause(relation, d["robot"], drops, fits)
            tilt = max(dr.target_tilt_deg for dr in drops)
            depths = [dr.depth_below_rim_m for dr in drops if math.isfinite(dr.depth_below_rim_m)]
            depth = (
                f"; O_G's lowest point {round(float(np.median(depths)) * 100, 1) + 0.0:.1f} cm "
                "below the rim "
                "(median of the drops)"
                if depths
                else ""
            )
            facts = (
                f"O_G {g.extents[0] * 100:.0f} cm long, {g.mass * 1000:.0f} g; O_T "
                f"{t.mass * 1000:.0f} g"
                + (
                    f", mouth {t.opening_radius * 200:.1f} cm, depth "
                    f"{t.opening_depth * 100:.1f} cm, O_G's narrowest "
                    f"{g.narrowest_radius * 200:.1f} cm across"
                    if t.container
                    else ""
                )
                + depth
                + f"; O_T tilts up to {tilt:.0f} deg"
            )
            rows[cause].append(
                (
                    relation,
                    f"| {relation.upper()} | {d['fold']} | {key[0]} + {key[1]} | "
                    f"{'yes' if d['robot'] else 'no'} | {d['sim_yes_trials']}/5 | {facts} | "
                    f"{_note(notes, pair)} |",
                )
            )
    cpu = time.process_time() - start
    total = sum(len(v) for v in rows.values())
    lines = [
        f"{total} train+dev pair-relations disagree (IN, and ON read the paper's way), "
        f"{len(cache)} pairs; each simulated again here, 5 drops (the same drops as "
        "`sim_agreement.json`: every count checked), its cause the end state of most drops "
        "that disagree with the robot:",
        "",
        "| Cause | IN | ON | What would fix the physics |",
        "|---|---:|---:|---|",
    ]
    order = sorted(rows, key=lambda c: -len(rows[c]))
    for cause in order:
        count = Counter(rel for rel, _ in rows[cause])
        lines.append(f"| {cause} | {count['in']} | {count['on']} | {CAUSES[cause]} |")
    for cause in order:
        lines += [
            "",
            f"*{cause}*",
            "",
            "| | fold | pair | robot | sim yes | the objects (catalog) | robot's notes |",
            "|---|---|---|---|---|---|---|",
            *(row for _, row in rows[cause]),
        ]
    return lines, cpu


def _allpairs_section(prior_config: PriorConfig) -> list[str]:
    """All Pairs: how many pairs the crowd split on (their label is no: yes needs every
    vote), and how the physics prior and the voters' own majority fare on them."""
    all_pairs = load_all_pairs()
    votes = load_vote_shares()
    lines = [
        "| Relation | fold | pairs | labelled yes | split votes (labelled no) | of those, most "
        "voters yes | physics prior: unanimous / split pairs | the voters' majority against "
        "the label |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for relation in ("in", "on"):
        keys = [(p.grasped, p.target) for f in FOLDS for p in all_pairs.get(f, relation)]
        prior = physics_prior(keys, prior_config)
        rule, threshold, _ = physics_rule(prior, all_pairs.get("train", relation), relation)
        for fold in FOLDS:
            pairs = all_pairs.get(fold, relation)
            share = np.array([votes[(relation, p.grasped, p.target)] for p in pairs])
            label = np.array([p.label for p in pairs])
            right = (_rule_scores(prior, pairs, relation, rule) >= threshold - 1e-9) == label
            split = (share > 0) & (share < 1)
            lines.append(
                f"| {relation.upper()} | {fold} | {len(pairs)} | {label.mean():.2f} | "
                f"{split.mean():.2f} ({split.sum()}) | {(share[split] > 0.5).mean():.2f} | "
                f"{right[~split].mean():.2f} / {right[split].mean():.2f} | "
                f"{((share > 0.5) == label).mean():.2f} |"
            )
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--out", type=Path, default=Path("docs/research/robot-pairs-labels.md"))
    args = parser.parse_args(argv)
    root = default_data_root()
    agreement_path = args.results / "sim_agreement.json"
    experiment_path = args.results / "robotpairs_no_ego.json"
    agreement = _load_json_doc(agreement_path)
    found = _load_json_doc(experiment_path).get("experiment")
    if not isinstance(found, Experiment):
        raise LimitsError("not an experiment's results", experiment_path)
    robot_all = load_robot_pairs(root)
    judgements = load_human_judgements(root)
    config = PriorConfig()
    cached = prior_path(config)
    if not cached.exists():
        raise LimitsError("the physics prior of the default settings is not cached", cached)
    keys = [(p.grasped, p.target) for p in robot_all.pairs]
    prior = physics_prior(keys, config, robot_pairs=keys)
    notes = _robot_notes(root)
    evidence, checks = _evidence_section(robot_all, judgements, prior, agreement, found, notes)
    if checks:
        raise LimitsError(
            "recomputed figures differ from the file: " + "; ".join(checks), experiment_path
        )
    causes, cpu = _disagreement_section(robot_all, agreement, notes, agreement_path)
    all_pairs = _allpairs_section(config)
    text = "\n".join(
        [
            "# Label limits of Robot Pairs: what limits the goals on the real robot's outcomes",
            "",
            f"Written by `python docs/research/robot-pairs-labels/limits.py {args.results}` from "
            f"`{agreement_path.name}` and `{experiment_path.name}` of that folder (see the "
            "figures block of docs/reproducing.md for the commands), the robot's and the "
            "people's label files, All Pairs' labels and crowd votes, and the cached physics "
            "prior of the default settings "
            f"(`{cached.name}`). The drops of section 2 took {cpu:.0f} s of CPU.",
            "",
            "## 1. The evidence that needs no training, per fold",
            "",
            "Accuracy against the robot's labels of what needs no training: the majority class "
            "of train (under the reading), the physics prior read as an answer (rule and "
            'threshold chosen on train: the "physics, no training" row; the recomputed test '
            "figures equal the results file's), the simulator's five drops "
            "(`sim_agreement.json`; ON read the same way as the robot's), the people's "
            "majority (dev and test only). Dev and test ON labels are the same under both "
            "readings; only train differs.",
            *evidence,
            "",
            "## 2. The simulator's train+dev disagreements, by cause",
            "",
            *causes,
            "",
            "## 3. All Pairs: the crowd's split votes",
            "",
            "An All Pairs label is yes only when every voter (3 to 5 a pair) said yes; a split "
            "vote is labelled no (the paper's rounding of maybe). Per fold: the pairs whose "
            "votes were split, how many of those most voters called yes, the physics prior "
            "as an answer (rule and threshold chosen on train) on the unanimous and on the "
            "split pairs, and how often the voters' own majority (more than half yes) is the "
            "label.",
            "",
            *all_pairs,
            "",
        ]
    )
    write_text(args.out, text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except LimitsError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(1)
