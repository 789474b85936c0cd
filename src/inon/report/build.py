"""`build_report`: a results folder -> report.md, a self-contained report.html, figures/."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

from inon._io import write_bytes, write_json, write_text
from inon.report.context import ReportContext
from inon.report.document import Section
from inon.report.page import render_html, render_markdown
from inon.report.results_reader import Results, load_results
from inon.report.sections import SECTIONS, SectionFunction

REPORT_FORMAT = "inon-report"
REPORT_VERSION = 1


def _dataset_named_by(results: Results) -> Path | None:
    """The trial dataset the egocentric experiment ran on, as its results record it."""
    experiment = results.get("robotpairs_ego")
    if experiment is None:
        return None
    for key in ("trials_dataset", "dataset"):
        value = experiment.meta.get(key)
        if isinstance(value, str) and value:
            path = Path(value)
            # A relative path was relative to where the experiment ran; try the results too.
            if not path.is_absolute() and not path.exists():
                beside = results.folder / path
                path = beside if beside.exists() else path
            return path
    return None


def _chips(ctx: ReportContext) -> list[str]:
    experiments = ctx.results.experiments.values()
    chips = [
        f"{len(ctx.results.experiments)} experiments: " + ", ".join(e.name for e in experiments)
    ]
    configs = {
        (len(c.get("seeds") or []), c.get("epochs"))
        for e in experiments
        if (c := e.meta.get("train_config"))
    }
    chips += [f"{seeds} seeds × {epochs} epochs" for seeds, epochs in sorted(configs, key=str)]
    encoders = {
        f"{kind}: {name}"
        for e in experiments
        for kind, name in (e.meta.get("encoders") or {}).items()
    }
    chips += sorted(encoders)
    if ctx.trials_path is not None:
        chips.append(f"trials: {ctx.trials_path.name}")
    return chips


def _previous_figures(folder: Path) -> list[str]:
    with contextlib.suppress(OSError, ValueError, TypeError, KeyError):
        document = json.loads((folder / "report.json").read_text())
        return [str(p) for p in document["figures"]]
    return []


def build_sections(
    ctx: ReportContext, sections: tuple[SectionFunction, ...] = SECTIONS
) -> list[Section]:
    return [section(ctx) for section in sections]


def build_report(
    results_dir: Path, *, trials: Path | None = None, data_root: Path | None = None
) -> tuple[Path, Path]:
    """Write results_dir/report.md, results_dir/report.html (images inline) and the figures
    as PNG under results_dir/figures/; returns (markdown path, HTML path).

    trials: the trial dataset for the RGB-D thumbnails and Table III's post scans (default:
    the one robotpairs_ego.json names); data_root: the paper's data for the object photos and
    expressions (default: the installed cache). Sections whose inputs are missing are left out
    with a note. Everything is built in memory first, so a bad input writes nothing."""
    results_dir = Path(results_dir)
    results = load_results(results_dir)
    ctx = ReportContext(
        results,
        trials_path=Path(trials) if trials is not None else _dataset_named_by(results),
        trials_explicit=trials is not None,
        data_root=None if data_root is None else Path(data_root),
        data_root_explicit=data_root is not None,
    )
    sections = build_sections(ctx)
    chips = _chips(ctx)
    markdown = render_markdown(sections, chips)
    page = render_html(sections, chips)
    summary: dict[str, object] = {
        "format": REPORT_FORMAT,
        "version": REPORT_VERSION,
        "sources": [
            {"file": e.path.name, "experiment": e.name, "sha256": e.sha256}
            for e in results.experiments.values()
        ],
        "trials": None if ctx.trials_path is None else str(ctx.trials_path),
        "sections": [
            {"anchor": s.anchor, "title": s.title, "omitted": s.omitted} for s in sections
        ],
        "figures": sorted(ctx.assets),
    }
    stale = set(_previous_figures(results_dir)) - set(ctx.assets)
    for asset in ctx.assets.values():
        write_bytes(results_dir / asset.path, asset.data)
    md_path, html_path = results_dir / "report.md", results_dir / "report.html"
    write_text(md_path, markdown)
    write_text(html_path, page)
    write_json(results_dir / "report.json", summary)
    for relative in stale:  # figures of an earlier build that this one no longer shows
        path = (results_dir / relative).resolve()
        if (results_dir / "figures").resolve() in path.parents:
            path.unlink(missing_ok=True)
    return md_path, html_path
