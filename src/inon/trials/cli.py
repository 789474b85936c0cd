"""CLI commands of inon.trials (registered by inon.cli)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import typer

from inon.errors import InonError

app = typer.Typer(help="Inspect, verify and repair trial datasets.", no_args_is_help=True)

_DATASET_HELP = "Trial dataset directory (holding index.json)."


def _fail(error: InonError) -> typer.Exit:
    typer.echo(f"error: {error}", err=True)
    return typer.Exit(code=1)


@app.command("info")
def info(
    dataset: Path = typer.Argument(..., help=_DATASET_HELP),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Summarise a trial dataset: pairs, trials per pair, label counts, resolution, sources,
    and whether every trial file is there."""
    from inon.trials.dataset import TrialDataset
    from inon.trials.summary import summarize

    try:
        summary = summarize(TrialDataset.open(dataset))
    except InonError as error:
        raise _fail(error) from None
    if as_json:
        typer.echo(json.dumps(dataclasses.asdict(summary), indent=2))
    else:
        typer.echo("\n".join(summary.lines()))


@app.command("verify")
def verify(dataset: Path = typer.Argument(..., help=_DATASET_HELP)) -> None:
    """Read every trial file in full and list the bad ones (missing, truncated, unreadable, or
    disagreeing with the index), one line each; exit 1 if any. Changes nothing."""
    from inon.trials.dataset import TrialDataset

    try:
        report = TrialDataset.open(dataset).verify()
    except InonError as error:
        raise _fail(error) from None
    for _, problem in report.bad:
        typer.echo(f"{report.dataset}: {problem}", err=True)
    typer.echo(report.summary())
    advice = report.advice()
    if advice is not None:
        typer.echo(advice, err=True)
    if not report.ok:
        raise typer.Exit(code=1)


@app.command("repair")
def repair(
    dataset: Path = typer.Argument(..., help="Trial dataset directory (its trials/ folder)."),
    resolution: str | None = typer.Option(
        None,
        help="'full' or 'pooled' (default: the old index's, else pooled when every trial "
        "is 64x48).",
    ),
) -> None:
    """Rebuild index.json from the trial files (after it or some files were deleted or
    damaged). Unreadable files are moved to broken/, never deleted."""
    from inon.trials.dataset import TrialDataset

    try:
        _, report = TrialDataset.repair(dataset, resolution)  # type: ignore[arg-type]
    except InonError as error:
        raise _fail(error) from None
    lines = report.lines()
    for line in lines[:-1]:
        typer.echo(line, err=True)
    typer.echo(lines[-1])
