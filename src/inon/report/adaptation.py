"""The adaptation experiment in the report: its figure (test accuracy against the number of
labelled trials of the held-out domain, fine-tuned and from scratch, beside the detector as
loaded, the in-domain detector and the majority class) and the section that shows it with
its table (`adaptation_section`)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure as PlotFigure

from inon.experiments.studies.adaptation import AdaptationResults, Curve, goal_lines
from inon.report.context import ReportContext
from inon.report.document import Block, Bullets, Code, Figure, Image, Paragraph, Section, Table
from inon.report.figures import _margins, _style, png_bytes

FINETUNED, SCRATCH, IN_DOMAIN, MAJORITY = "#4C72B0", "#C44E52", "#55A868", "#333333"


def _positions(curve: Curve) -> tuple[list[int], np.ndarray]:
    sizes = [p.n for p in curve.points]
    return sizes, np.arange(len(sizes), dtype=float)


def adaptation_chart(results: AdaptationResults, title: str) -> bytes:
    """One panel per relation: per n (evenly spaced), the fine-tuned and the from-scratch
    models' test accuracy (mean ± std over seeds), the in-domain detector as a green line,
    the test fold's majority class as a black one."""
    curves = results.curves
    figure = PlotFigure(figsize=(5.6, 2.5 * len(curves) + 0.9))
    _margins(figure, 0.7, 0.2, 0.75, 0.6, hspace=0.6)
    for index, curve in enumerate(curves):
        axis = figure.add_subplot(len(curves), 1, index + 1)
        sizes, x = _positions(curve)
        tuned = [p.finetuned for p in curve.points]
        axis.errorbar(
            x,
            [a.mean for a in tuned],
            yerr=[a.std for a in tuned],
            color=FINETUNED,
            marker="o",
            capsize=2,
            label="fine-tuned",
        )
        fresh = [(i, p.scratch) for i, p in zip(x, curve.points, strict=True) if p.scratch]
        if fresh:
            axis.errorbar(
                [i for i, _ in fresh],
                [a.mean for _, a in fresh],
                yerr=[a.std for _, a in fresh],
                color=SCRATCH,
                marker="s",
                capsize=2,
                label="from scratch",
            )
        axis.axhline(
            curve.in_domain.mean,
            color=IN_DOMAIN,
            linestyle="--",
            label=f"in-domain ({curve.in_domain_trials} trials)",
        )
        axis.axhline(
            curve.majority_class["test"]["accuracy"],
            color=MAJORITY,
            linestyle=":",
            label="majority class",
        )
        axis.set_xticks(x, [str(n) for n in sizes], fontsize=8)
        axis.set_xlabel("labelled trials of the domain (0: the detector as loaded)", fontsize=8)
        axis.set_ylim(0, 1.05)
        axis.set_ylabel(f"{curve.relation.upper()} test accuracy")
        if index == 0:
            axis.legend(
                frameon=False, fontsize=7, ncol=4, loc="lower left", bbox_to_anchor=(0.0, 1.02)
            )
        _style(axis)
    figure.suptitle(title, x=0.01, y=0.995, ha="left", fontsize=11)
    return png_bytes(figure)


def _table(results: AdaptationResults) -> Table:
    header = ["relation", "n trials", "fine-tuned", "from scratch", "gap recovered"]
    rows = []
    for curve in results.curves:
        for point in curve.points:
            share = curve.recovered(point)
            rows.append(
                [
                    curve.relation.upper(),
                    str(point.n),
                    f"{point.finetuned.mean:.3f} ± {point.finetuned.std:.3f}",
                    "—"
                    if point.scratch is None
                    else f"{point.scratch.mean:.3f} ± {point.scratch.std:.3f}",
                    "—" if share is None else f"{share:.0%}",
                ]
            )
    return Table.simple(header, rows, "results")


def read_results(ctx: ReportContext) -> AdaptationResults | None:
    """The adaptation results of the report's folder (checked), or None without them."""
    return ctx.read_other(
        "adaptation",
        AdaptationResults.from_json,
        (ValueError, KeyError, TypeError, AttributeError),
        lambda error: f"not adaptation results: {error!r}",
    )


def adaptation_section(ctx: ReportContext) -> Section:
    """Test accuracy against the number of labelled trials of the held-out domain."""
    anchor, title = "adaptation", "Adapting to a held-out domain"
    results = read_results(ctx)
    if results is None:
        return Section.missing(
            anchor,
            title,
            "no adaptation.json (`inon experiment adaptation --trials DATASET --model MODEL`)",
        )
    meta = results.meta
    start = meta.get("start") or {}
    note = Paragraph(
        (
            "The detector ",
            Code(str(start.get("model"))),
            f" ({start.get('row')}) fine-tuned on n labelled trials of the train fold of ",
            Code(str(meta.get("dataset"))),
            ", against the same row trained from scratch on the same n, and the in-domain "
            "detector (green); each model's epoch chosen on the dev fold; test-fold pair "
            "accuracy, mean ± std over seeds. Gap recovered: (fine-tuned − detector) / "
            "(in-domain − detector).",
        )
    )
    blocks: list[Block] = [note]
    for curve in results.curves:
        majority = curve.majority_class["test"]
        blocks.append(
            Paragraph(
                f"{curve.relation.upper()}: detector as loaded {curve.before['test']:.3f}, "
                f"in-domain {curve.in_domain.mean:.3f} ± {curve.in_domain.std:.3f} "
                f"({curve.in_domain_trials} trials), majority class "
                f"{majority['accuracy']:.3f} ({majority['answer']})."
            )
        )
    chart = ctx.add_asset("adaptation.png", adaptation_chart(results, title))
    blocks += [
        _table(results),
        Figure(Image(chart, title)),
        Bullets(tuple(goal_lines(results))),
    ]
    return Section(anchor, title, tuple(blocks))
