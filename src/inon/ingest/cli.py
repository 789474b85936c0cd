"""CLI commands of inon.ingest (registered by inon.cli)."""

import typer

app = typer.Typer(help="ingest commands", no_args_is_help=True)
