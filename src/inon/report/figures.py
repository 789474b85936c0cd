"""The report's figures as PNG bytes, drawn with matplotlib's object API on the Agg canvas (no
pyplot state, no display needed)."""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from inon.choices import EVAL_FOLDS as FOLDS
from inon.choices import RELATIONS
from inon.experiments.engine.spec import BASELINES
from inon.experiments.studies.learning_curve_records import CurvePoint
from inon.records import Record
from inon.report.tables import by_cell, row_order

DPI = 110
WIDE_ROWS = 8  # bar charts with more models than this stack their panels
CONFUSION_COLUMNS = 7  # confusion matrices per line
OURS_PAPER_PROTOCOL = "#4C72B0"
OURS_HONEST = "#55A868"
PAPER = "#B0B0B0"
CORRECT = "#3B6FB6"
WRONG = "#C44E52"


def png_bytes(figure: Figure) -> bytes:
    FigureCanvasAgg(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI, facecolor="white")
    return buffer.getvalue()


def _margins(
    figure: Figure, left: float, right: float, top: float, bottom: float, **space: float
) -> None:
    """Fixed margins in inches. Matplotlib's automatic layouts draw each figure two or three
    times over, which made them most of the report's build time."""
    width, height = figure.get_size_inches()
    figure.subplots_adjust(
        left=left / width,
        right=1 - right / width,
        top=1 - top / height,
        bottom=bottom / height,
        **space,
    )


def _style(axis: Any) -> None:
    axis.spines[["top", "right"]].set_visible(False)
    axis.grid(axis="y", color="#e5e5e5", linewidth=0.8)
    axis.set_axisbelow(True)


def bar_chart(records: Sequence[Record], title: str) -> bytes:
    """Accuracy per model, one panel per fold and relation: ours under both protocols and the
    paper's figure, each with its standard deviation over seeds as the error bar."""
    cells = by_cell(records)
    rows = row_order(records)
    width = max(6.0, 0.55 * len(rows) + 1.5)
    # Up to 8 models two panels fit side by side; more (Table A2) get a full-width row each.
    wide = len(rows) > WIDE_ROWS
    layout = [(fold, rel) for fold in FOLDS for rel in RELATIONS]
    shape = (len(layout), 1) if wide else (len(FOLDS), len(RELATIONS))
    figure = Figure(figsize=(width, 2.9 * len(layout) + 0.3) if wide else (2 * width, 6.6))
    _margins(figure, 0.65, 0.15, 0.55, 0.85, hspace=0.75, wspace=0.05)
    grid = figure.subplots(*shape, sharey=True, squeeze=False)
    flat = [axis for line in grid for axis in line]
    positions = np.arange(len(rows))
    bars = (
        ("paper_protocol", "ours, paper protocol", OURS_PAPER_PROTOCOL),
        ("honest", "ours, honest", OURS_HONEST),
        ("paper", "paper", PAPER),
    )
    for axis, (fold, relation) in zip(flat, layout, strict=True):
        for k, (key, label, color) in enumerate(bars):
            means, stds = [], []
            for row in rows:
                mean, std = _bar(cells.get((fold, row, relation)), key)
                means.append(mean)
                stds.append(std)
            axis.bar(
                positions + (k - 1) * 0.27,
                means,
                0.27,
                yerr=stds,
                color=color,
                label=label,
                error_kw={"elinewidth": 0.9, "capsize": 2, "ecolor": "#333333"},
            )
        axis.set_title(f"{relation.upper()} — {fold}", fontsize=10)
        axis.set_xticks(positions, rows, rotation=35, ha="right", fontsize=8)
        axis.set_ylim(0, 1.05)
        _style(axis)
    for line in grid:
        line[0].set_ylabel("accuracy")
    handles, labels = flat[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="upper right", ncols=3, fontsize=8, frameon=False)
    figure.suptitle(title, fontsize=11, x=0.02, ha="left")
    return png_bytes(figure)


def _bar(record: Record | None, key: str) -> tuple[float, float]:
    """(mean, std) of one bar: ours under a protocol or the paper's; NaN when absent."""
    if record is None:
        return np.nan, 0.0
    if key == "paper":
        return record.paper if record.paper is not None else (np.nan, 0.0)
    stats = record.paper_protocol if key == "paper_protocol" else record.honest
    return (np.nan, 0.0) if stats is None else (stats.mean, stats.std)


def confusion_counts(record: Record) -> np.ndarray:
    """[[TN, FP], [FN, TP]] summed over seeds (each seed at its dev-chosen epoch)."""
    counts = np.zeros((2, 2), dtype=int)
    truth = [pair[2] for pair in record.pairs or ()]
    for predictions in record.predictions or ():
        for label, predicted in zip(truth, predictions, strict=True):
            counts[label, int(predicted)] += 1
    return counts


def learned_rows(records: Sequence[Record], fold: str, relation: str) -> list[Record]:
    cells = by_cell(records)
    found = [cells.get((fold, row, relation)) for row in row_order(records)]
    return [r for r in found if r is not None and r.predictions and r.row not in BASELINES]


def confusion_grid(records: Sequence[Record], fold: str, title: str) -> bytes | None:
    """One confusion matrix per model (columns) and relation (rows) on `fold`, counts summed
    over seeds; None when no record carries per-pair predictions."""
    per_relation = {rel: learned_rows(records, fold, rel) for rel in RELATIONS}
    per_relation = {rel: rows for rel, rows in per_relation.items() if rows}
    if not per_relation:
        return None
    # Each relation's models, wrapped at CONFUSION_COLUMNS per line of the grid.
    lines = [
        (relation, rows[i : i + CONFUSION_COLUMNS])
        for relation, rows in per_relation.items()
        for i in range(0, len(rows), CONFUSION_COLUMNS)
    ]
    columns = max(len(chunk) for _, chunk in lines)
    figure = Figure(figsize=(1.6 * columns + 0.6, 2.0 * len(lines) + 0.5))
    _margins(figure, 0.5, 0.1, 0.55, 0.4, hspace=0.65, wspace=0.45)
    axes = figure.subplots(len(lines), columns, squeeze=False)
    for i, (relation, chunk) in enumerate(lines):
        for j in range(columns):
            axis = axes[i][j]
            if j >= len(chunk):
                axis.set_axis_off()
                continue
            record = chunk[j]
            counts = confusion_counts(record)
            shares = counts / max(1, counts.sum(axis=1, keepdims=True).max())
            axis.imshow(shares, cmap="Blues", vmin=0, vmax=1)
            for (t, p), count in np.ndenumerate(counts):
                color = "white" if shares[t, p] > 0.55 else "#222222"
                axis.text(p, t, str(count), ha="center", va="center", fontsize=9, color=color)
            axis.set_xticks([0, 1], ["no", "yes"], fontsize=7)
            axis.set_yticks([0, 1], ["no", "yes"], fontsize=7)
            axis.set_title(f"{record.row} {relation.upper()}", fontsize=8)
            if j == 0:
                axis.set_ylabel("truth", fontsize=7)
            axis.set_xlabel("predicted", fontsize=7)
    figure.suptitle(title, fontsize=10)
    return png_bytes(figure)


def curve_band(values: np.ndarray, key: str) -> tuple[np.ndarray, np.ndarray]:
    """The band of a training curve over seeds (rows): mean ± std, kept within what the
    quantity can be (a loss is >= 0, an accuracy in [0, 1])."""
    mean, std = values.mean(axis=0), values.std(axis=0)
    high = None if key == "train_loss" else 1.0
    return np.clip(mean - std, 0.0, high), np.clip(mean + std, 0.0, high)


def training_curves(records: Sequence[Record], relation: str, title: str) -> bytes | None:
    """Mean over seeds per epoch (band: ± std) of the training loss and of the dev and test
    accuracy, one line per model; None when no record carries curves."""
    cells = by_cell(records)
    rows = [
        cells[("dev", row, relation)]
        for row in row_order(records)
        if ("dev", row, relation) in cells and cells[("dev", row, relation)].details.get("curves")
    ]
    if not rows:
        return None
    panels = (("train_loss", "training loss"), ("dev", "dev accuracy"), ("test", "test accuracy"))
    figure = Figure(figsize=(13, 3.6))
    _margins(figure, 0.6, 1.5, 0.55, 0.5, wspace=0.22)
    axes = figure.subplots(1, len(panels), squeeze=False)[0]
    # tab10 holds ten distinct colours; the 13-row Table A2 needs tab20's.
    palette = matplotlib.colormaps["tab20" if len(rows) > 10 else "tab10"]
    colors = [palette(i) for i in range(len(rows))]
    for axis, (key, label) in zip(axes, panels, strict=True):
        for color, record in zip(colors, rows, strict=True):
            values = record.details["curves"].get(key)
            if not values:
                continue
            array = np.asarray(values, dtype=float)
            epochs = np.arange(1, array.shape[1] + 1)
            mean = array.mean(axis=0)
            low, high = curve_band(array, key)
            axis.plot(epochs, mean, color=color, label=record.row, linewidth=1.4, marker=".")
            axis.fill_between(epochs, low, high, color=color, alpha=0.15, linewidth=0)
        axis.set_title(label, fontsize=10)
        axis.set_xlabel("epoch")
        axis.xaxis.set_major_locator(MaxNLocator(integer=True))
        _style(axis)
    axes[-1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    figure.suptitle(f"{title} — {relation.upper()}", fontsize=11)
    return png_bytes(figure)


def rgbd_difference(
    pre_rgb: np.ndarray,
    post_rgb: np.ndarray,
    chroma_change: np.ndarray,
    depth_change: np.ndarray,
    caption: str,
) -> bytes:
    """One trial: pre and post colour scans, the chromaticity L2 change and the depth change
    (post - pre, metres; blue = closer to the camera after the drop)."""
    figure = Figure(figsize=(11, 2.4))
    _margins(figure, 0.1, 0.45, 0.5, 0.1, wspace=0.3)
    axes = figure.subplots(1, 4)
    axes[0].imshow(pre_rgb)
    axes[0].set_title("pre", fontsize=9)
    axes[1].imshow(post_rgb)
    axes[1].set_title("post", fontsize=9)
    chroma = axes[2].imshow(chroma_change, cmap="magma", vmin=0)
    axes[2].set_title("chromaticity change (L2)", fontsize=9)
    figure.colorbar(chroma, ax=axes[2], shrink=0.8)
    # A robust range: a few cells at the frame's edge (background, table border) can change by
    # metres and would wash out the centimetres the dropped object makes.
    changes = np.abs(depth_change[np.isfinite(depth_change)])
    limit = max(float(np.percentile(changes, 98)) if changes.size else 0.0, 1e-3)
    depth = axes[3].imshow(depth_change, cmap="RdBu", vmin=-limit, vmax=limit)
    axes[3].set_title("depth change (m, clipped at 98%)", fontsize=9)
    figure.colorbar(depth, ax=axes[3], shrink=0.8)
    for axis in axes:
        axis.set_xticks([])
        axis.set_yticks([])
    figure.suptitle(caption, fontsize=9)
    return png_bytes(figure)


def learning_curve(points: Sequence[CurvePoint], title: str) -> bytes:
    """Honest test accuracy against the number of fine-tuning pairs, one panel per relation:
    from scratch and from the pretrained model, with the std over seeds as a band."""
    relations = [r for r in ("in", "on") if any(p.relation == r for p in points)]
    figure = Figure(figsize=(4.6 * len(relations), 3.4))
    _margins(figure, 0.7, 0.2, 0.55, 0.55, wspace=0.25)
    for index, relation in enumerate(relations):
        axis = figure.add_subplot(1, len(relations), index + 1)
        mine = sorted((p for p in points if p.relation == relation), key=lambda p: p.pairs)
        pairs = [p.pairs for p in mine]
        for figures, color, label in (
            ([p.scratch for p in mine], PAPER, "from scratch"),
            ([p.pretrained for p in mine], OURS_PAPER_PROTOCOL, "pretrained, fine-tuned"),
        ):
            mean = np.array([f.mean for f in figures])
            std = np.array([f.std for f in figures])
            axis.plot(pairs, mean, marker="o", color=color, label=label)
            axis.fill_between(pairs, mean - std, mean + std, color=color, alpha=0.2)
        axis.set_title(f"{relation.upper()} — test", fontsize=10)
        axis.set_xlabel("fine-tuning train pairs")
        axis.set_ylim(0, 1)
        if index == 0:
            axis.set_ylabel("accuracy (honest)")
            axis.legend(frameon=False, fontsize=8, loc="lower right")
        _style(axis)
    figure.suptitle(title, x=0.01, ha="left", fontsize=11)
    return png_bytes(figure)
