"""A page's measured figures, written from one results folder so that they cannot drift.

`inon report figures-block RESULTS --page PAGE --goals GOALS` replaces the block between the
markers below with tables computed from RESULTS' JSON files (each figure names the file it
comes from), each headline figure set against a target line read from GOALS (a JSON file:
the targets are the project's, not the package's).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inon._io import write_text
from inon.experiments.tables.ablation_table import ablation_markdown
from inon.records import Record
from inon.report.errors import ReportError
from inon.report.results_reader import Experiment, Results, load_results

BEGIN = "<!-- inon:figures:begin (written by `inon report figures-block`; do not edit by hand) -->"
END = "<!-- inon:figures:end -->"


@dataclass(frozen=True)
class Goals:
    """Target lines for the headline figures (test fold, honest protocol; agreement over all
    folds), read from a JSON file: {"robot_pairs": {"in", "on_paper", "on_labelled"},
    "all_pairs": {"in", "on"}, "sim_agreement": {"in", "on"}}."""

    robot_in: float
    robot_on_paper: float
    robot_on_labelled: float
    allpairs_in: float
    allpairs_on: float
    agreement_in: float
    agreement_on: float

    @classmethod
    def load(cls, path: str | Path) -> Goals:
        path = Path(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            robot, allpairs, agreement = doc["robot_pairs"], doc["all_pairs"], doc["sim_agreement"]
            values = (
                robot["in"],
                robot["on_paper"],
                robot["on_labelled"],
                allpairs["in"],
                allpairs["on"],
                agreement["in"],
                agreement["on"],
            )
        except OSError as error:
            raise ReportError(f"cannot read: {error.strerror or error}", path) from error
        except (ValueError, KeyError, TypeError) as error:
            raise ReportError(f"not a goals file ({error})", path) from error
        if not all(isinstance(v, int | float) and 0.0 <= v <= 1.0 for v in values):
            raise ReportError("every goal must be an accuracy between 0 and 1", path)
        return cls(*(float(v) for v in values))


def _bar(goal: float) -> str:
    """A goal as the tables write it: .92."""
    return f"{goal:.2f}".removeprefix("0")


# The rows the headline figures are read from (test fold, honest protocol).
HEADLINE_ROBOT_ROW = "L+V+G+P pre"  # the complete object-data model, named before any run
HEADLINE_ALLPAIRS_ROW = "L+V+G+P soft"
# The linear rows: G+P; P's logit corrected by G, by L+V+G; chosen on dev or by CV.
LINEAR_ABLATION = (
    "G+P linear",
    "G+P linear cv",
    "G+P correction",
    "G+P correction cv",
    "L+V+G+P correction",
    "L+V+G+P correction cv",
)
ROBOT_ABLATION = ("L+V pre", "L+V+G pre", "L+V+G+P pre", "L+V+G+P pre-soft", *LINEAR_ABLATION)
ALLPAIRS_ABLATION = ("L+V", "L+V+G", "L+V+G+P", "L+V+G+P soft", *LINEAR_ABLATION)
CV_CHOSEN = "cv over train+dev"  # a linear row's `chosen_on` when chosen by cross-validation
BASELINE_ROWS = ("MC", "physics, no training", "people")


def _reading(record: Record) -> str:
    return record.on_reading or "labelled"


def _find(
    experiment: Experiment | None, row: str, relation: str, reading: str | None, fold: str = "test"
) -> Record | None:
    if experiment is None:
        return None
    for record in experiment.records:
        if (record.row, record.relation, record.fold) != (row, relation, fold):
            continue
        if reading is None or relation == "in" or _reading(record) == reading:
            return record
    return None


def _chosen_on(linear: object) -> str:
    return str(linear.get("chosen_on", "dev")) if isinstance(linear, dict) else "dev"


def _chosen_on_dev(
    experiment: Experiment | None, relation: str, reading: str | None, by: str = "dev"
) -> Record | None:
    """The test record of the learned row (not a baseline; the seeded rows and the linear
    rows chosen on dev) with the best dev mean (first on ties, in file order): a row chosen
    without the test fold. With `by` = CV_CHOSEN: of the linear rows chosen by
    cross-validation, the one with the best cross-validated accuracy (their dev cell)."""
    if experiment is None:
        return None
    best: tuple[float, str] | None = None
    for record in experiment.records:
        linear = record.details.get("linear")
        if by == CV_CHOSEN:
            learned = linear is not None and _chosen_on(linear) == CV_CHOSEN
        else:
            learned = "curves" in record.details or (
                linear is not None and _chosen_on(linear) == "dev"
            )
        if record.fold != "dev" or record.relation != relation or not learned:
            continue
        if relation == "on" and reading and _reading(record) != reading:
            continue
        value = _value(record)
        if value is not None and (best is None or value > best[0]):
            best = (value, record.row)
    return None if best is None else _find(experiment, best[1], relation, reading)


def _pooled_epoch(record: Record | None) -> tuple[int, float] | None:
    """(epoch, mean test accuracy there) for one epoch chosen for all seeds at once, by their
    mean dev accuracy (first on ties): dev pooled over the seeds, less noisy than each seed's
    own dev choice. From the record's training curves; None without them."""
    curves = None if record is None else record.details.get("curves")
    if not isinstance(curves, dict) or not curves.get("dev") or not curves.get("test"):
        return None
    dev, test = np.asarray(curves["dev"], dtype=float), np.asarray(curves["test"], dtype=float)
    if dev.ndim != 2 or dev.shape != test.shape:
        return None
    epoch = int(np.argmax(dev.mean(axis=0)))
    return epoch + 1, float(test[:, epoch].mean())


def _value(record: Record | None) -> float | None:
    """The honest mean of a record (test: the epoch chosen on dev)."""
    if record is None or record.honest is None:
        return None
    return record.honest.mean


def _fmt(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f}"


def _goal(value: float | None, goal: float) -> str:
    if value is None:
        return "not measured"
    if value >= goal:
        return "reached"
    # Two decimals can round a miss up to the goal (.915 shows as 0.92): say the figure then.
    return f"not reached ({value:.3f})" if round(value, 2) >= goal else "not reached"


def _agreement(results: Results, relation: str, reading: str, fold: str = "all") -> float | None:
    found = results.other.get("sim_agreement")
    if found is None:
        return None
    for row in found[1].get("agreement", []):
        wanted = "both" if relation == "in" else reading
        if (row["relation"], row.get("on_reading"), row["fold"]) == (relation, wanted, fold):
            return row["agreement"]
    return None


def figures_markdown(results: Results, goals: Goals) -> str:
    """The block: goals against what this results folder measured, and the ablation."""
    robot = results.get("robotpairs_no_ego")
    allpairs = results.get("allpairs")
    lines = [
        BEGIN,
        "",
        f"From `{results.folder.name}/` of one run (`inon report figures-block "
        f"{results.folder.name}` rewrites this block). Test fold, honest protocol (epoch "
        "chosen on dev), mean of the seeds; the robot's ON read as labelled and as the paper "
        "defines ON (ON or IN).",
        "",
        "| Goal | Measured | | Source |",
        "|---|---:|---|---|",
    ]
    g = goals
    robot_on = (
        (g.robot_on_paper, "paper", "paper's reading"),
        (g.robot_on_labelled, "labelled", "as labelled"),
    )
    headline = [
        (f"Robot Pairs IN >= {_bar(g.robot_in)}", "in", None, g.robot_in),
        *(
            (f"Robot Pairs ON >= {_bar(v)}, {says}", "on", reading, v)
            for v, reading, says in robot_on
        ),
    ]
    goal_rows = [
        (name, _find(robot, HEADLINE_ROBOT_ROW, relation, reading), value, robot)
        for name, relation, reading, value in headline
    ]
    goal_rows += [
        (
            f"All Pairs {relation.upper()} >= {_bar(value)}",
            _find(allpairs, HEADLINE_ALLPAIRS_ROW, relation, None),
            value,
            allpairs,
        )
        for relation, value in (("in", g.allpairs_in), ("on", g.allpairs_on))
    ]
    for name, record, goal, experiment in goal_rows:
        value = _value(record)
        source = (
            "—" if experiment is None else f"`{experiment.path.name}`, row {record and record.row}"
        )
        lines.append(f"| {name} | {_fmt(value)} | {_goal(value, goal)} | {source} |")
    for name, record, goal, experiment in goal_rows:
        pooled = _pooled_epoch(record)
        if pooled is None or experiment is None or record is None:
            continue
        epoch, value = pooled
        lines.append(
            f"| {name}, one epoch for all seeds (the best mean dev accuracy: epoch {epoch}) "
            f"| {_fmt(value)} | {_goal(value, goal)} | `{experiment.path.name}`, row "
            f"{record.row}, its curves |"
        )
    chosen_goals = [
        (robot, "robotpairs_no_ego.json", name, relation, reading, goal)
        for name, relation, reading, goal in headline
    ] + [
        (
            allpairs,
            "allpairs.json",
            f"All Pairs {relation.upper()} >= {_bar(goal)}",
            relation,
            None,
            goal,
        )
        for relation, goal in (("in", g.allpairs_in), ("on", g.allpairs_on))
    ]
    for experiment, file, name, relation, reading, goal in chosen_goals:
        record = _chosen_on_dev(experiment, relation, reading)
        value = _value(record)
        row = record.row if record else "—"
        lines.append(
            f"| {name}, the learned row with the best dev accuracy | {_fmt(value)} "
            f"| {_goal(value, goal)} | `{file}`, row {row} (chosen on dev) |"
        )
    for experiment, file, name, relation, reading, goal in chosen_goals:
        record = _chosen_on_dev(experiment, relation, reading, by=CV_CHOSEN)
        if record is None:
            continue  # a folder made without the cross-validated rows
        value = _value(record)
        lines.append(
            f"| {name}, the linear row with the best cross-validated accuracy | {_fmt(value)} "
            f"| {_goal(value, goal)} | `{file}`, row {record.row} (chosen by CV over "
            "train+dev) |"
        )
    for relation, reading, goal in (
        ("in", "paper", g.agreement_in),
        ("on", "paper", g.agreement_on),
    ):
        value = _agreement(results, relation, reading)
        lines.append(
            f"| Simulator agreement, all folds, {relation.upper()} >= {_bar(goal)} (paper's "
            f"reading) | {_fmt(value)} | {_goal(value, goal)} | `sim_agreement.json` |"
        )
    lines += [
        "",
        "What each ingredient adds (test, honest; Robot Pairs rows are pretrained on the All "
        "Pairs row of the same inputs; a correction row takes the logit of P unpenalised and "
        "corrects it with G or L+V+G; a row ending in cv is chosen by cross-validation over "
        "train+dev grouped by object and fitted on train+dev, the others on dev; "
        "`inon experiment ablation` says more):",
        "",
        "| Robot Pairs row | IN | ON as labelled | ON, paper's reading |",
        "|---|---:|---:|---:|",
    ]
    for row in (*ROBOT_ABLATION, *BASELINE_ROWS):
        cells = [
            _fmt(_value(_find(robot, row, "in", None))),
            _fmt(_value(_find(robot, row, "on", "labelled"))),
            _fmt(_value(_find(robot, row, "on", "paper"))),
        ]
        if row in LINEAR_ABLATION[1:] and set(cells) == {"—"}:
            continue  # a folder made before these rows
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    lines += ["", "| All Pairs row | IN | ON |", "|---|---:|---:|"]
    for row in (*ALLPAIRS_ABLATION, "MC", "physics, no training"):
        cells = [_fmt(_value(_find(allpairs, row, r, None))) for r in ("in", "on")]
        if row in LINEAR_ABLATION[1:] and set(cells) == {"—"}:
            continue
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    lines += _linear_ablation_lines(results)
    lines += _agreement_lines(results)
    lines += _tuning_lines(results)
    footnote = _train_footnote(robot, allpairs)
    if footnote:
        lines += ["", footnote]
    lines += ["", END]
    return "\n".join(lines)


def _linear_ablation_lines(results: Results) -> list[str]:
    """The deterministic ablation (`inon experiment ablation`: G, P, G+P; both readings; vote
    shares), dev and test, when the folder holds it."""

    found = results.get("ablation")
    if found is None:
        return []
    command = str(found.meta.get("command", "inon experiment ablation"))
    text = ablation_markdown(found.records, command)
    return ["", *text.rstrip("\n").removeprefix("### ").splitlines()]


def _agreement_lines(results: Results) -> list[str]:
    """The simulator's agreement with the robot per fold, under both readings of ON."""
    if results.other.get("sim_agreement") is None:
        return []
    lines = [
        "",
        "The simulator's five-trial outcome against the robot's label, per Robot Pair "
        "(`inon sim agreement`; `sim_agreement.json`):",
        "",
        "| Fold | IN | ON as labelled | ON, paper's reading |",
        "|---|---:|---:|---:|",
    ]
    for fold in ("train", "dev", "test", "all"):
        cells = [
            _fmt(_agreement(results, "in", "paper", fold)),
            _fmt(_agreement(results, "on", "labelled", fold)),
            _fmt(_agreement(results, "on", "paper", fold)),
        ]
        lines.append(f"| {fold} | " + " | ".join(cells) + " |")
    return lines


def _tuning_lines(results: Results) -> list[str]:
    """The simulator settings tried, scored on train+dev only, and the chosen one's test."""
    found = results.other.get("sim_tuning")
    if found is None:
        return []
    doc = found[1]
    lines = [
        "",
        f"Simulator drop settings, chosen on {' and '.join(doc['chosen_on'])} agreement only "
        f"(`inon sim tune`, {doc['trials_per_pair']} physics-only drops per pair, ON read the "
        "paper's way; `sim_tuning.json`):",
        "",
        "| Candidate | train+dev IN | train+dev ON | score |",
        "|---|---:|---:|---:|",
    ]
    for c in doc["candidates"]:
        chosen = " (chosen)" if c["name"] == doc["chosen"] else ""
        lines.append(
            f"| {c['name']}{chosen} | {c['train_dev']['in']['agreement']:.3f} | "
            f"{c['train_dev']['on:paper']['agreement']:.3f} | {c['score']:.3f} |"
        )
    test = doc["test_of_chosen"]
    if test is None:  # `inon sim tune --no-test`: train+dev only
        return lines
    lines.append(
        f"| test, the chosen one only (reported, never used) | {test['in']['agreement']:.3f} | "
        f"{test['on:paper']['agreement']:.3f} | |"
    )
    return lines


def _train_footnote(*experiments: Experiment | None) -> str:
    """The paper's footnote: every learned model >= .85 on train at its chosen epoch."""
    below, total = [], 0
    for experiment in experiments:
        if experiment is None:
            continue
        for record in experiment.records:
            train = record.details.get("train_accuracy")
            learned = "curves" in record.details
            if record.fold != "test" or not isinstance(train, dict) or not learned:
                continue  # learned rows only (the physics row's train figure is its rule's)
            total += 1
            value = float(train["at_dev_epoch"]["mean"])
            if value < 0.85:
                label = f"{experiment.name} {record.row} {record.relation.upper()}"
                if record.on_reading == "paper":
                    label += " (paper's reading)"
                below.append(f"{label} {value:.2f}")
    if not total:
        return ""
    if not below:
        return f"Train accuracy at the dev-chosen epoch is >= .85 for all {total} learned cells."
    return (
        f"Train accuracy at the dev-chosen epoch (the paper's footnote says >= .85 for every "
        f"model): {total - len(below)} of {total} learned cells reach .85; below: "
        + "; ".join(below)
        + "."
    )


def update_block(results_dir: str | Path, page: str | Path, goals: Goals) -> bool:
    """Rewrite the figures block of `page` from `results_dir`; True when it changed."""
    readme = Path(page)
    try:
        text = readme.read_text(encoding="utf-8")
    except OSError as error:
        raise ReportError(f"cannot read: {error.strerror or error}", readme) from error
    if BEGIN not in text or END not in text:
        raise ReportError(f"no figures block (a line {BEGIN!r} ... {END!r})", readme)
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    new = head + figures_markdown(load_results(results_dir), goals) + tail
    if new == text:
        return False
    write_text(readme, new)
    return True
