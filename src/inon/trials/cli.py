"""CLI commands of inon.trials (registered by inon.cli)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import typer

from inon.errors import InonError
from inon.trials.dataset import TrialDataset
from inon.trials.summary import summarize

app = typer.Typer(help="Inspect trial datasets.", no_args_is_help=True)


@app.command("info")
def info(
    dataset: Path = typer.Argument(..., help="Trial dataset directory (holding index.json)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Summarise a trial dataset: pairs, trials per pair, label counts, resolution, sources."""
    try:
        summary = summarize(TrialDataset.open(dataset))
    except InonError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=1) from error
    if as_json:
        typer.echo(json.dumps(dataclasses.asdict(summary), indent=2))
    else:
        typer.echo("\n".join(summary.lines()))
