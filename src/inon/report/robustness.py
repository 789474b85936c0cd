"""The robustness experiment in the report: its figure (accuracy per test set beside each
set's majority class), the hardest shifted trials with the window the detector looked at,
and the section that shows both (`robustness_section`)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure as PlotFigure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from inon.experiments.studies.robustness_records import (
    HardTrial,
    RobustnessResults,
    majority_text,
)
from inon.features.rgbd import FULL_WIDTH
from inon.report.context import ReportContext, safe_name
from inon.report.document import Block, Code, Figure, Image, Paragraph, Section, Table
from inon.report.figures import _margins, _style, png_bytes
from inon.trials import Trial, TrialDataset, TrialsError

COLORS = ("#4C72B0", "#55A868", "#C44E52", "#8172B2", "#CCB974", "#64B5CD")
MAJORITY = "#333333"
SHOWN_HARD = 8  # thumbnails in the report


def accuracy_chart(results: RobustnessResults, title: str) -> bytes:
    """One panel per relation: per test set a bar per detector (mean ± std over seeds) and
    the set's majority class as a black line across the set's bars."""
    relations = results.relations()
    names = [s.name for s in results.sets]
    detectors = [d.name for d in results.detectors]
    width = 0.8 / max(1, len(detectors))
    figure = PlotFigure(figsize=(max(4.8, 1.1 * len(names) + 1.6), 2.5 * len(relations) + 0.9))
    _margins(figure, 0.7, 0.2, 0.75, 0.75, hspace=0.6)
    for index, relation in enumerate(relations):
        axis = figure.add_subplot(len(relations), 1, index + 1)
        x = np.arange(len(names))
        for j, detector in enumerate(detectors):
            cells = [results.cell(detector, name, relation) for name in names]
            mean = [np.nan if c is None else c.mean for c in cells]
            std = [0.0 if c is None else c.std for c in cells]
            axis.bar(
                x - 0.4 + width * (j + 0.5),
                mean,
                width * 0.9,
                yerr=std,
                color=COLORS[j % len(COLORS)],
                label=detector,
                capsize=2,
            )
        for i, name in enumerate(names):
            test_set = results.test_set(name)
            majority = None if test_set is None else test_set.majority_of(relation)
            if majority is not None:
                axis.hlines(majority.accuracy, i - 0.42, i + 0.42, color=MAJORITY, linewidth=1.6)
        axis.set_xticks(x, names, rotation=20, ha="right", fontsize=8)
        axis.set_ylim(0, 1.05)
        axis.set_ylabel(f"{relation.upper()} accuracy")
        if index == 0:
            handles = [
                Patch(color=COLORS[j % len(COLORS)], label=name) for j, name in enumerate(detectors)
            ] + [Line2D([], [], color=MAJORITY, label="majority class")]
            axis.legend(
                handles=handles,
                frameon=False,
                fontsize=7,
                ncol=len(handles),
                loc="lower left",
                bbox_to_anchor=(0.0, 1.02),
            )
        _style(axis)
    figure.suptitle(title, x=0.01, y=0.995, ha="left", fontsize=11)
    return png_bytes(figure)


def hard_trial_png(trial: Trial, hard: HardTrial) -> bytes:
    """The pre and post colour scans of a trial side by side, the box the detector looked at
    drawn on both (the box is in full-size pixels; a pooled scan is scaled to it)."""
    scale = trial.pre_rgb.shape[1] / FULL_WIDTH
    figure = PlotFigure(figsize=(4.6, 1.95))
    _margins(figure, 0.05, 0.05, 0.42, 0.05, wspace=0.05)
    x0, y0, x1, y1 = (v * scale for v in hard.box)
    for index, (rgb, name) in enumerate(((trial.pre_rgb, "pre"), (trial.post_rgb, "post"))):
        axis = figure.add_subplot(1, 2, index + 1)
        axis.imshow(rgb, interpolation="nearest")
        axis.add_patch(
            Rectangle(
                (x0 - 0.5, y0 - 0.5), x1 - x0, y1 - y0, fill=False, color="#FFD400", linewidth=1.4
            )
        )
        axis.set_title(name, fontsize=8)
        axis.set_axis_off()
    truth = "yes" if hard.label else "no"
    figure.suptitle(
        f"{hard.relation.upper()} {hard.grasped} → {hard.target}: truth {truth}, "
        f"P(yes) {hard.p_yes:.2f}",
        x=0.01,
        ha="left",
        fontsize=7,
    )
    return png_bytes(figure)


def _table(results: RobustnessResults) -> Table:
    header = ["test set", "kind", "relation", "majority class"] + [
        d.name for d in results.detectors
    ]
    rows = []
    for test_set, relation, majority in results.table_rows():
        row = [test_set.name, test_set.kind, relation.upper(), majority_text(majority)]
        for d in results.detectors:
            cell = results.cell(d.name, test_set.name, relation)
            row.append("—" if cell is None else f"{cell.mean:.3f} ± {cell.std:.3f}")
        rows.append(row)
    return Table.simple(header, rows, "results")


def _hard_blocks(ctx: ReportContext, results: RobustnessResults) -> list[Block]:
    blocks: list[Block] = []
    opened: dict[str, TrialDataset | None] = {}
    paths = {s.name: s.path for s in results.sets}
    for hard in results.hardest[:SHOWN_HARD]:
        path = paths.get(hard.test_set)
        if path is None:
            continue
        if path not in opened:
            try:
                opened[path] = TrialDataset.open(path)
            except TrialsError:
                opened[path] = None
        dataset = opened[path]
        if dataset is None or hard.key not in dataset:
            blocks.append(Paragraph(f"{hard.key} of {path}: not readable here", "note"))
            continue
        png = hard_trial_png(dataset.get(hard.key, pooled=True), hard)
        parts = (hard.detector, hard.test_set, hard.key, hard.relation)
        name = "robustness-" + "-".join(safe_name(part) for part in parts) + ".png"
        caption = f"{hard.detector} on {hard.test_set}"
        blocks.append(Figure(Image(ctx.add_asset(name, png), caption)))
    return blocks


def read_results(ctx: ReportContext) -> RobustnessResults | None:
    """The robustness results of the report's folder (checked), or None without them."""
    return ctx.read_other("robustness", RobustnessResults.from_json)


def robustness_section(ctx: ReportContext) -> Section:
    """Accuracy per held-out shift beside the in-domain figure and the majority class; the
    hardest shifted trials with what the detector looked at."""
    anchor, title = "robustness", "Robustness to held-out shifts"
    results = read_results(ctx)
    if results is None:
        return Section.missing(
            anchor,
            title,
            "no robustness.json (`inon experiment robustness --train NAME=SET --shift "
            "NAME=SET ...`; docs/robustness/run.sh makes the sets)",
        )
    note = Paragraph(
        (
            "Test-fold Robot Pairs of each set; pair accuracy, mean ± std over seeds, each "
            "seed's epoch chosen on its own training set's dev pairs; the majority class is "
            "the accuracy of always giving that set's more common answer. Sets: ",
            *[piece for s in results.sets for piece in (Code(s.name), f" ({s.kind}, {s.path}); ")],
        )
    )
    chart = ctx.add_asset("robustness.png", accuracy_chart(results, title))
    blocks: list[Block] = [note, _table(results), Figure(Image(chart, title))]
    if results.hardest:
        blocks.append(
            Paragraph(
                "The hardest shifted trials (lowest P of the true answer), the box the "
                "detector looked at drawn in yellow on the pre and post scans."
            )
        )
        blocks += _hard_blocks(ctx, results)
    return Section(anchor, title, tuple(blocks))
