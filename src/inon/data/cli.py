"""`inon data ...`: fetch and verify the paper's data, print Table I."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from inon._cli_util import err_console, progress_bar, reports_errors
from inon.data.cache import default_data_root
from inon.data.fetch import fetch, verify
from inon.data.manifest import load_manifest
from inon.data.objects import load_objects
from inon.data.pairs import load_all_pairs, load_robot_pairs
from inon.data.stats import table_i, table_i_markdown

app = typer.Typer(help="The paper's public data (YCBLanguage).", no_args_is_help=True)
console = Console()

RootOption = Annotated[
    Path | None,
    typer.Option("--root", help="Installed data directory (default: $INON_CACHE/ycblanguage)."),
]


@app.command("fetch")
@reports_errors
def fetch_command(
    mirror: Annotated[
        Path | None,
        typer.Option(help="Copy from this local mirror directory instead of downloading."),
    ] = None,
    root: RootOption = None,
    retries: Annotated[int, typer.Option(help="Retries per file on network errors.")] = 4,
    timeout: Annotated[
        float, typer.Option(help="Seconds before a stalled download is retried.")
    ] = 30.0,
) -> None:
    """Download (or copy with --mirror) every file of the data manifest, verify its size and
    sha256, and install it. Files already verified are skipped; a file that fails verification
    is reported and not installed, and the command exits 1."""
    manifest = load_manifest()
    dest = root or default_data_root()
    source = f"mirror {mirror}" if mirror else "upstream"
    with progress_bar() as progress:
        task = progress.add_task(f"fetching from {source}", total=len(manifest.files))
        report = fetch(
            dest,
            mirror=mirror,
            manifest=manifest,
            retries=retries,
            timeout_s=timeout,
            on_file=lambda path, outcome: progress.advance(task),
        )
    err_console.print(
        f"{len(report.installed)} installed, {len(report.already_verified)} already verified, "
        f"{len(report.failed)} failed -> {dest}"
    )
    for path, reason in report.failed:
        err_console.print(f"[red]failed:[/] {path}: {reason}", highlight=False)
    if not report.ok:
        raise typer.Exit(code=1)


@app.command("verify")
@reports_errors
def verify_command(root: RootOption = None) -> None:
    """Re-hash every installed data file against the manifest; exit 1 if any is wrong."""
    dest = root or default_data_root()
    problems = verify(dest)
    for _path, reason in problems:
        err_console.print(f"[red]bad:[/] {reason}", highlight=False)
    err_console.print(f"{len(load_manifest().files) - len(problems)} files verified in {dest}")
    if problems:
        raise typer.Exit(code=1)


@app.command("stats")
@reports_errors
def stats_command(
    root: RootOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """Print the paper's Table I (objects, containers, Robot Pairs, All Pairs per fold)
    computed from the data, with the paper's figure beside any cell that differs."""
    objects = load_objects(root)
    robot = load_robot_pairs(root, objects=objects)
    rows = table_i(objects, load_all_pairs(root), robot)
    if as_json:
        doc = {"table_i": [vars(r) for r in rows], "robot_pairs_skipped": len(robot.skipped)}
        console.print_json(json.dumps(doc))
        return
    print(table_i_markdown(rows))
    kinds: dict[str, int] = {}
    for row in robot.skipped:
        kinds[row.kind] = kinds.get(row.kind, 0) + 1
    labels = {
        "not-run": "not run",
        "partial": "fewer than 5 trials",
        "note": "a note instead of a trial count",
        "excluded": "train pairs with 065-f_cups (near-duplicate of test's 065-e_cups)",
    }
    print(f"\nRobot Pairs rows left out: {len(robot.skipped)}")
    for kind, n in sorted(kinds.items()):
        print(f"  {n:4d}  {labels[kind]}")
