"""The `inon` command line: thin; each stage's package owns its sub-commands."""

from __future__ import annotations

import typer

from inon.data.cli import app as data_app
from inon.experiments.cli import app as experiment_app
from inon.ingest.cli import app as ingest_app
from inon.objects.cli import app as objects_app
from inon.predict import predict_command
from inon.report.cli import app as report_app
from inon.reproduce_cli import reproduce_command
from inon.serve.cli import ros_command, serve_command
from inon.sim.cli import app as sim_app
from inon.trials.cli import app as trials_app

app = typer.Typer(
    help="inon: detect whether a dropped object landed IN or ON another object.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
app.add_typer(data_app, name="data", help="Fetch, verify and summarise the paper's public data.")
app.add_typer(experiment_app, name="experiment", help="Run the paper's experiments.")
app.add_typer(
    trials_app, name="trials", help="Inspect trial datasets (RGB-D scans of drop trials)."
)
app.add_typer(ingest_app, name="ingest", help="Ingest ROS bags or the paper's trial JSON files.")
app.add_typer(sim_app, name="sim", help="Simulate drop trials in PyBullet.")
app.add_typer(
    objects_app, name="objects", help="Register your own objects (photos, descriptions, geometry)."
)
app.command("reproduce")(reproduce_command)
app.command("predict")(predict_command)
app.command("serve")(serve_command)
app.command("ros")(ros_command)
app.add_typer(report_app, name="report", help="Build the results report (markdown and HTML).")
