"""CLI commands of inon.trials (registered by inon.cli)."""

import typer

app = typer.Typer(help="trials commands", no_args_is_help=True)
