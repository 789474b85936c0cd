"""The report's sections, one function each: `(ReportContext) -> Section`, each built once
from the document model (`inon.report.document`, which says how to add a section) and
rendered as Markdown and as HTML by `inon.report.render`.
"""

from __future__ import annotations

import contextlib
import platform
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from typing import Any

from inon import __version__
from inon.choices import RELATIONS
from inon.experiments.engine.results_writer import joint_text
from inon.experiments.studies.learning_curve_records import LearningCurve
from inon.features.rgbd import rgbd_features
from inon.records import Calibration, FoldCoverage, Record, RecordError
from inon.report import figures
from inon.report.adaptation import adaptation_section
from inon.report.context import FIGURES_DIR, ReportContext, safe_name
from inon.report.disagreements import OBJECT_ROW, find_disagreements
from inon.report.document import (
    Absent,
    Block,
    Break,
    Bullets,
    Cell,
    Code,
    Column,
    Emphasis,
    Figure,
    Heading,
    Image,
    Inline,
    Paragraph,
    Row,
    Section,
    Span,
    Strong,
    Table,
    Text,
    prose,
)
from inon.report.errors import ReportError
from inon.report.media import photo_thumbnail, scan_png
from inon.report.results_reader import Experiment
from inon.report.robustness import robustness_section
from inon.report.tables import TABLES, TableSpec, beat_count, results_blocks, table_records
from inon.trials import TrialDataset
from inon.trials.index import IndexRow

SectionFunction = Callable[[ReportContext], Section]
OWN_SECTIONS = (
    "learning_curve",
    "sim_agreement",
    "calibration",
    "robustness",
    "adaptation",
    # reproduce's own log, written after the report: a rerun's report listed it under "Other
    # results" where the first run's had none (the fault-injection benchmark found it)
    "reproduce",
)  # non-experiment result files with a section of their own (or none to show)
EXPRESSIONS_SHOWN = 9  # as the paper's Table III
MAX_DISAGREEMENTS = 40  # per relation; the rest are counted
SAMPLE_TRIALS = 6


def _seconds(value: Any) -> str:
    return f"{value:.0f} s" if isinstance(value, int | float) else "—"


def _config(meta: dict[str, Any]) -> str:
    config = meta.get("train_config") or {}
    seeds = config.get("seeds")
    seeds_text = (
        f"{len(seeds)} ({seeds[0]}–{seeds[-1]})" if isinstance(seeds, list) and seeds else "—"
    )
    return f"seeds {seeds_text}, epochs {config.get('epochs', '—')}"


def _encoders(meta: dict[str, Any]) -> str:
    encoders = meta.get("encoders") or {}
    return ", ".join(f"{kind}: {name}" for kind, name in encoders.items()) or "—"


def _coverage_text(experiment: Experiment | None) -> str:
    """How many of each fold's Robot Pairs the egocentric experiment's trials covered."""
    if experiment is None or not isinstance(experiment.meta.get("coverage"), list):
        return ""
    parts = []
    for index, value in enumerate(experiment.meta["coverage"]):
        with contextlib.suppress(RecordError):  # a row that does not read is left out
            row = FoldCoverage.from_json(value, f"coverage {index}")
            parts.append(f"{row.relation.upper()} {row.fold} {row.found}/{row.expected}")
    return ", ".join(parts)


def run_section(ctx: ReportContext) -> Section:
    """What was run: each results file with its configuration, encoders, data and versions."""
    experiments = list(ctx.results.experiments.values())
    header = ["experiment", "file", "records", "training", "encoders", "time", "sha256"]
    rows = []
    for exp in experiments:
        rows.append(
            [
                exp.name,
                exp.path.name,
                str(len(exp.records)),
                _config(exp.meta),
                _encoders(exp.meta),
                _seconds(exp.meta.get("seconds")),
                exp.sha256[:12],
            ]
        )
    manifests = sorted({str(e.meta.get("data_manifest_sha256", "—")) for e in experiments})
    environments: dict[str, dict[str, Any]] = {
        e.name: e.meta["environment"] for e in experiments if e.meta.get("environment")
    }
    trials = ctx.trials()
    trials_text: list[Inline] = (
        [Code(str(ctx.trials_path)), f" ({len(trials)} trials, {trials.resolution})"]
        if isinstance(trials, TrialDataset)
        else [f"none — {trials}"]
    )
    built = (
        f"inon {__version__} on Python {platform.python_version()}, "
        f"{datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}"
    )
    coverage = _coverage_text(ctx.results.get("robotpairs_ego"))
    if coverage:
        trials_text.append(f"; Robot Pairs with trials: {coverage}")
    ego = ctx.results.get("robotpairs_ego")
    joint = ego.meta.get("joint_with") if ego is not None else None
    if isinstance(joint, dict):
        trials_text.append(f"; {joint_text(joint)}")
    facts: list[Text] = [
        (Strong("Data manifest sha256"), ": ", *_joined([(Code(m),) for m in manifests])),
        (Strong("Trial dataset"), ": ", *trials_text),
        (Strong("Report built with"), " ", built),
    ]
    for name, env in environments.items():
        facts.append(
            (
                Strong(name),
                " ran with ",
                *_joined([(f"{k} ", Code(str(v))) for k, v in env.items()]),
            )
        )
    return Section(
        "run",
        "What was run",
        (Table.simple(header, rows), Bullets(tuple(facts))),
    )


def _joined(runs: Sequence[Sequence[Inline]]) -> list[Inline]:
    """Runs of inline pieces joined by ", "; "—" when there are none."""
    joined: list[Inline] = []
    for number, run in enumerate(runs):
        joined += [", ", *run] if number else run
    return joined or ["—"]


def _table_section(spec: TableSpec) -> SectionFunction:
    def section(ctx: ReportContext) -> Section:
        records = table_records(ctx.results, spec)
        if not records:
            return Section.missing(
                spec.anchor,
                spec.title,
                f"no {spec.experiment}.json in the results folder (run `{spec.run_hint}`)",
            )
        chart = ctx.add_asset(f"bars-{spec.anchor}.png", figures.bar_chart(records, spec.title))
        beaten, compared = beat_count(records)
        summary = (
            f"Ours (paper protocol) is above the paper in {beaten} of {compared} cells."
            if compared
            else "The paper reports no figures for these rows."
        )
        experiment = ctx.results.experiments.get(spec.experiment)
        if experiment is not None and experiment.meta.get("labels") == "trials":
            summary += (
                " These pairs are labelled by their trials' own outcomes (e.g. the simulator's "
                "physics), not by the real robot: the paper's column is the robot's task, shown "
                "for reference, so above or below it compares two different tasks."
            )
        figure = Figure(
            Image(chart, f"Accuracy per model: {spec.title}"),
            "Accuracy per model and relation; error bars: standard deviation over seeds (the "
            "paper's as reported).",
        )
        blocks = (Paragraph(summary, "summary"), *results_blocks(records), figure)
        return Section(spec.anchor, spec.title, blocks)

    section.__name__ = f"table_section_{spec.anchor.replace('-', '_')}"
    return section


def _experiments_with(ctx: ReportContext, has: Callable[[Record], bool]) -> list[Experiment]:
    """The experiments with at least one record that `has` what a section shows."""
    return [exp for exp in ctx.results.experiments.values() if any(map(has, exp.records))]


def _has_predictions(record: Record) -> bool:
    return bool(record.predictions)


def _has_curves(record: Record) -> bool:
    return bool(record.details.get("curves"))


def confusion_section(ctx: ReportContext) -> Section:
    """Test-fold confusion matrices of every learned row, summed over seeds."""
    anchor, title = "confusion", "Confusion matrices (test fold)"
    blocks: list[Block] = []
    for exp in _experiments_with(ctx, _has_predictions):
        png = figures.confusion_grid(exp.records, "test", f"{exp.name}: test fold")
        if png is None:
            continue
        asset = ctx.add_asset(f"confusion-{safe_name(exp.name)}.png", png)
        blocks += [Heading(exp.name), Figure(Image(asset, exp.name))]
    if not blocks:
        return Section.missing(anchor, title, "no results record per-pair predictions")
    note = Paragraph(
        "Rows: truth, columns: prediction; each seed's pair predictions at its dev-chosen "
        "epoch, counts summed over seeds."
    )
    return Section(anchor, title, (note, *blocks))


def curves_section(ctx: ReportContext) -> Section:
    """Training loss and dev/test accuracy per epoch, mean ± std over seeds."""
    anchor, title = "curves", "Training curves"
    blocks: list[Block] = []
    for exp in _experiments_with(ctx, _has_curves):
        for relation in RELATIONS:
            png = figures.training_curves(exp.records, relation, exp.name)
            if png is None:
                continue
            asset = ctx.add_asset(f"curves-{safe_name(exp.name)}-{relation}.png", png)
            blocks.append(Figure(Image(asset, f"{exp.name} {relation.upper()}")))
    if not blocks:
        return Section.missing(anchor, title, "no results record training curves")
    return Section(anchor, title, tuple(blocks))


def _category(row: IndexRow) -> str:
    if row.get("label_in") == 1:
        return "IN"
    if row.get("label_on") == 1:
        return "ON"
    if row.get("label_on") == 0:
        return "neither IN nor ON"
    return "outcome unknown"


def sample_keys(dataset: TrialDataset, count: int = SAMPLE_TRIALS) -> list[str]:
    """A few trials spread over the dataset, taken in turn from each outcome (IN, ON, neither)
    so every kind of change is shown; deterministic."""
    by_category: dict[str, list[str]] = {}
    for row in sorted(dataset.index, key=lambda r: r["key"]):
        by_category.setdefault(_category(row), []).append(row["key"])
    picks: list[str] = []
    per_category = {name: keys for name, keys in sorted(by_category.items())}
    rank = 0
    while len(picks) < count and any(rank < len(keys) for keys in per_category.values()):
        for keys in per_category.values():
            if rank < len(keys) and len(picks) < count:
                # Evenly spaced through the sorted keys: different objects, not one pair's trials.
                step = max(1, len(keys) // max(1, count))
                picks.append(keys[(rank * step) % len(keys)])
        rank += 1
    return list(dict.fromkeys(picks))


def samples_section(ctx: ReportContext) -> Section:
    """RGB-D differences of sample trials: the model's two change maps (inon.features.rgbd)."""
    anchor, title = "rgbd", "RGB-D differences of sample trials"
    dataset = ctx.trials()
    if not isinstance(dataset, TrialDataset):
        return Section.missing(anchor, title, dataset)
    if len(dataset) == 0:
        return Section.missing(anchor, title, f"the trial dataset {ctx.trials_path} is empty")
    blocks: list[Block] = [
        Paragraph(
            "The egocentric input of the models: the chromaticity L2 change between the pooled "
            "pre and post scans and the depth change (post − pre), both on the 64×48 grid."
        )
    ]
    for key in sample_keys(dataset):
        trial = dataset[key]
        color, depth = rgbd_features(
            trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth
        )
        row = next(r for r in dataset.index if r["key"] == key)
        caption = f"{trial.grasped} → {trial.target}, trial {trial.trial}: {_category(row)}"
        png = figures.rgbd_difference(trial.pre_rgb, trial.post_rgb, color[3], depth[0], caption)
        asset = ctx.add_asset(f"rgbd-{safe_name(key)}.png", png)
        blocks.append(Figure(Image(asset, caption)))
    return Section(anchor, title, tuple(blocks))


def _verdict(prediction: int, truth: int, relation: str) -> Cell:
    """A prediction cell: blue when right, red when wrong, as the paper."""
    word = relation.upper() if prediction else f"not {relation.upper()}"
    if prediction == truth:
        return Cell(f"✓ {word}", "verdict right")
    return Cell(f"✗ {word}", "verdict wrong")


def table_iii_section(ctx: ReportContext) -> Section:
    """Pairs where the egocentric and egocentric + pretrained object models disagree."""
    anchor, title = "table-iii", "Table III — where the object data changes the answer"
    experiment = ctx.results.get("robotpairs_ego")
    if experiment is None:
        return Section.missing(
            anchor, title, "no robotpairs_ego.json (run `inon experiment robotpairs --trials`)"
        )
    found = find_disagreements(experiment)
    if not found:
        return Section.missing(
            anchor,
            title,
            f"robotpairs_ego.json has no per-pair predictions of Ego and {OBJECT_ROW}",
        )
    objects = ctx.objects()
    dataset = ctx.trials()
    notes = [n for n in (objects, dataset) if isinstance(n, str)]
    pair_keys = dataset.pairs() if isinstance(dataset, TrialDataset) else {}

    def described(name: str) -> Cell:
        """An object's photo, name and first expressions."""
        if isinstance(objects, str):
            return Cell((Absent("no photo"), " ", name), "words")
        info = objects.resolve(name)
        words = ", ".join(" ".join(tokens) for tokens in info.expressions[:EXPRESSIONS_SHOWN])
        if not info.image_paths:
            return Cell((Absent("no photo"), " ", name, ": ", Emphasis(words)), "words")
        asset = ctx.assets.get(f"{FIGURES_DIR}/objects/{safe_name(name)}.jpg")
        if asset is None:  # each object's photo is decoded once, however often it appears
            asset = ctx.add_asset(
                f"objects/{safe_name(name)}.jpg",
                photo_thumbnail(info.image_paths[0]),
                "image/jpeg",
            )
        return Cell((Image(asset, name, "photo"), Break(), name, ": ", Emphasis(words)), "words")

    def post_scan(grasped: str, target: str) -> Cell:
        keys = pair_keys.get((grasped, target))
        if not keys:
            return Cell(Absent("no trial in the dataset"), "scan")
        key = sorted(keys)[0]
        if not isinstance(dataset, TrialDataset):
            raise ReportError(f"no trial dataset to show the scan of {key}")
        asset = ctx.add_asset(f"scans/{safe_name(key)}.png", scan_png(dataset[key].post_rgb))
        return Cell(Image(asset, f"post scan of {key}", "scan"), "scan")

    blocks: list[Block] = [
        Paragraph(
            (
                "Each model at its best seed (highest dev accuracy), as the paper chose; the "
                "test pairs where ",
                Strong("Ego"),
                " and ",
                Strong(OBJECT_ROW),
                " disagree, with the post scan of the pair's first trial, both objects' photos "
                "and expressions, both predictions and the truth. ",
                Span("✓ right", "right-chip"),
                ", ",
                Span("✗ wrong", "wrong-chip"),
                ".",
            )
        ),
        *(Paragraph(note, "note") for note in notes),
    ]
    columns = tuple(
        Column(name) for name in ("post scan", "grasped", "target", "Ego", OBJECT_ROW, "truth")
    )
    for group in found:
        blocks.append(
            Heading(
                f"{group.relation.upper()}: {len(group.items)} of {group.test_pairs} test pairs "
                f"(Ego seed {group.ego_seed}, dev {group.ego_dev:.2f}; {OBJECT_ROW} seed "
                f"{group.object_seed}, dev {group.object_dev:.2f})"
            )
        )
        if not group.items:
            blocks.append(Paragraph("The two models agree on every test pair."))
            continue
        rows = []
        for item in group.items[:MAX_DISAGREEMENTS]:
            truth = item.relation.upper() if item.truth else f"not {item.relation.upper()}"
            cells = (
                post_scan(item.grasped, item.target),
                described(item.grasped),
                described(item.target),
                _verdict(item.ego, item.truth, item.relation),
                _verdict(item.with_objects, item.truth, item.relation),
                Cell(truth, "truth"),
            )
            rows.append(Row(cells))
        blocks.append(Table(columns, tuple(rows), "disagree"))
        if len(group.items) > MAX_DISAGREEMENTS:
            extra = len(group.items) - MAX_DISAGREEMENTS
            blocks.append(Paragraph(f"… and {extra} more.", "note"))
    return Section(anchor, title, tuple(blocks))


def learning_curve_section(ctx: ReportContext) -> Section:
    """How accuracy grows with the number of fine-tuning pairs, pretrained vs from scratch."""
    anchor, title = "learning-curve", "Sim-to-real learning curve"
    found = ctx.results.other.get("learning_curve")
    if found is None:
        return Section.missing(
            anchor,
            title,
            "no learning_curve.json. The curve fine-tunes on a second, real trial set: "
            "`inon reproduce --trials YOUR_DATASET` runs it (pretraining on the simulated set), "
            "or `inon experiment learning-curve --pretrain SIM --finetune YOURS`",
        )
    path, doc = found
    if not (isinstance(doc, dict) and doc.get("points")):
        return Section.missing(anchor, title, "learning_curve.json holds no points")
    try:
        curve = LearningCurve.from_json(doc)
    except RecordError as error:
        raise ReportError(str(error), path) from None
    meta = curve.meta
    pretrain, finetune = meta.get("pretrain", {}), meta.get("finetune", {})
    note = Paragraph(
        (
            "M_ego pretrained on ",
            Code(str(pretrain.get("dataset"))),
            f" ({pretrain.get('labels')} labels), then fine-tuned on n train pairs of ",
            Code(str(finetune.get("dataset"))),
            f" ({finetune.get('labels')} labels); test accuracy at the epoch chosen on dev, "
            "mean ± std over seeds, beside the same model trained from scratch on the same "
            "pairs.",
        )
    )
    asset = ctx.add_asset("learning-curve.png", figures.learning_curve(curve.points, title))
    return Section(anchor, title, (note, Figure(Image(asset, title))))


def _percent(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:.1f}%"


def sim_agreement_section(ctx: ReportContext) -> Section:
    """How often the simulator's five-trial outcome matches the real robot's label."""
    anchor, title = "sim-agreement", "Simulator against the real robot"
    found = ctx.results.other.get("sim_agreement")
    if found is None:
        return Section.missing(anchor, title, "no sim_agreement.json (run `inon reproduce`)")
    _, doc = found
    rows = [
        [
            r["relation"].upper(),
            r.get("on_reading", "both" if r["relation"] == "in" else "labelled"),
            r["fold"],
            f"{r['agree']}/{r['pairs']}",
            _percent(r["agreement"]),
        ]
        for r in doc.get("agreement", [])
        if r.get("pairs") and r["relation"] in ("in", "on")
    ]
    table = Table.simple(
        ["relation", "robot's ON read", "fold", "pairs agreeing", "agreement"], rows, "results"
    )
    note = prose(
        "Per Robot Pair: the simulator says yes when all its trials say yes (mixed rounds to "
        "no, as the paper's labels do), compared with the robot's label. The robot's ON "
        "labels are read two ways: as labelled (in train an object inside a cup is mostly ON "
        "= no; in dev and test it is yes) and as the paper defines ON (ON or IN, every fold). "
        "`inon sim agreement DATASET` lists every disagreeing pair."
    )
    return Section(anchor, title, (Paragraph(note), table))


def _or_nan(value: float | None) -> float:
    return float("nan") if value is None else value


def _ece_remark(cal: Calibration) -> str:
    """What the report says when temperature scaling raised an ECE: on dev (where T was
    fitted), or on test (stated only: test chooses nothing)."""
    if cal.fitted_on is None:
        return ""
    said = ""
    dev = (cal.ece_dev_before, cal.ece_dev_after)
    if dev[0] is not None and dev[1] is not None and dev[1] > dev[0]:
        said += " Temperature scaling raised the dev ECE (T minimises the dev NLL, not the ECE)."
    test = (cal.ece_test_before, cal.ece_test_after)
    if test[0] is not None and test[1] is not None and test[1] > test[0]:
        said += " It raised the test ECE; T was fitted on dev alone, and test chose nothing."
    return said


def calibration_section(ctx: ReportContext) -> Section:
    """Temperature scaling of the saved model: ECE before and after, and abstention."""
    anchor, title = "calibration", "Calibrated answers"
    found = ctx.results.other.get("calibration")
    if found is None:
        return Section.missing(anchor, title, "no calibration.json (run `inon reproduce`)")
    path, doc = found
    blocks: list[Block] = [
        Paragraph(
            prose("`inon predict --min-confidence X` answers only at or above X, else abstains.")
        )
    ]
    for relation, info in (doc.get("relations") or {}).items():
        try:
            cal = Calibration.from_json(info.get("calibration"), f"{relation} calibration")
        except RecordError as error:
            raise ReportError(str(error), path) from None
        head = (
            f"{relation.upper()}: temperature {cal.temperature:.2f} "
            f"(fitted on {cal.fitted_on}); test ECE "
            f"{_or_nan(cal.ece_test_before):.3f} before, {_or_nan(cal.ece_test_after):.3f} after."
        )
        if cal.ece_dev_before is not None and cal.ece_dev_after is not None:
            head += f" Dev ECE {cal.ece_dev_before:.3f} before, {cal.ece_dev_after:.3f} after."
        if cal.note:
            head += f" {cal.note[0].upper()}{cal.note[1:]}."
        head += _ece_remark(cal)
        rows = [
            [f"{a.threshold:.2f}", _percent(a.coverage), _percent(a.accuracy)]
            for a in cal.abstention_test or ()
        ]
        header = ["min confidence", "test trials answered", "accuracy"]
        blocks += [Paragraph(Strong(head)), Table.simple(header, rows, "results")]
    if len(blocks) == 1:
        return Section.missing(anchor, title, "calibration.json holds no relation")
    return Section(anchor, title, tuple(blocks))


def _covered(name: str) -> bool:
    return any(spec.experiment == name for spec in TABLES)


def other_results_section(ctx: ReportContext) -> Section:
    """Result files that no section above knows: experiments as a generic table, other JSON
    listed (so a new analysis shows up before it has a section of its own)."""
    anchor, title = "other", "Other results"
    blocks: list[Block] = []
    for name, exp in ctx.results.experiments.items():
        if not _covered(name):
            blocks += [Heading(name), *results_blocks(exp.records)]
    listed: list[Text] = []
    for name, (path, document) in ctx.results.other.items():
        if name in OWN_SECTIONS:
            continue
        keys = (
            ", ".join(map(str, document)) if isinstance(document, dict) else type(document).__name__
        )
        listed.append((Code(path.name), f": {keys}"))
    if listed:
        blocks.append(Bullets(tuple(listed)))
    if not blocks:
        return Section.missing(anchor, title, "no other result files")
    return Section(anchor, title, tuple(blocks))


SECTIONS: tuple[SectionFunction, ...] = (
    run_section,
    *(_table_section(spec) for spec in TABLES),
    confusion_section,
    curves_section,
    samples_section,
    table_iii_section,
    sim_agreement_section,
    calibration_section,
    learning_curve_section,
    robustness_section,
    adaptation_section,
    other_results_section,
)
