"""`inon report build RESULTS_DIR`: thin; the work is `inon.report.build_report`."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from inon._cli_util import err_console, reports_errors

app = typer.Typer(help="Build the results report (markdown and HTML).", no_args_is_help=True)


@app.callback()
def report() -> None:
    """Build the results report (markdown and HTML)."""
    # A callback keeps `build` a sub-command even while it is the only one.


@app.command("build")
@reports_errors
def build_command(
    results_dir: Annotated[
        Path, typer.Argument(help="Results folder written by `inon experiment ...`.")
    ],
    trials: Annotated[
        Path | None,
        typer.Option(
            "--trials",
            help="Trial dataset for the RGB-D thumbnails and Table III's post scans "
            "(default: the one robotpairs_ego.json names).",
        ),
    ] = None,
    root: Annotated[
        Path | None,
        typer.Option("--root", help="The paper's data (photos, expressions); default: installed."),
    ] = None,
) -> None:
    """Write RESULTS_DIR/report.md, a self-contained RESULTS_DIR/report.html and the figures
    under RESULTS_DIR/figures/. Sections whose inputs are missing are left out with a note."""
    from inon.report import build_report  # matplotlib loads only when a report is built

    start = time.perf_counter()
    with err_console.status("building the report"):
        md_path, html_path = build_report(results_dir, trials=trials, data_root=root)
    print(md_path)
    print(html_path)
    err_console.print(f"report built in {time.perf_counter() - start:.1f} s")


@app.command("figures-block")
@reports_errors
def figures_block_command(
    results_dir: Annotated[Path, typer.Argument(help="Results folder of one run.")],
    page: Annotated[
        Path, typer.Option("--page", help="The markdown page whose figures block to rewrite.")
    ] = Path("docs/reproducing.md"),
    goals: Annotated[
        Path,
        typer.Option(
            "--goals", help="The target lines (JSON) the headline figures are set against."
        ),
    ] = Path("benchmarks/goals.json"),
) -> None:
    """Rewrite a page's measured-figures block from RESULTS_DIR's JSON files, so the page's
    figures are one run's and cannot drift."""
    from inon.report.block import Goals, update_block

    changed = update_block(results_dir, page, Goals.load(goals))
    err_console.print(f"{page}: {'updated' if changed else 'already up to date'}")
