"""CLI commands of inon.sim (registered by inon.cli)."""

import typer

app = typer.Typer(help="sim commands", no_args_is_help=True)
