"""The `inon` command line: thin; each stage's package owns its sub-commands.

Sub-commands are imported when they are run, not to list them: `inon --help` imports no
stage (no torch, numpy or rosbags), and `inon trials info` imports only inon.trials.
"""

from __future__ import annotations

import contextlib
import importlib
import sys
import warnings
from typing import Any, TextIO

import typer
from typer.core import TyperCommand, TyperGroup

from inon._workers import INTERRUPTED_EXIT, say_interrupted
from inon.errors import bounded_message

# name -> (module:attribute, one-line help). The attribute is a Typer sub-app or a command
# function; the help is shown by `inon --help` without importing the module.
COMMANDS: dict[str, tuple[str, str]] = {
    "data": ("inon.data.cli:app", "Fetch, verify and summarise the paper's public data."),
    "experiment": ("inon.experiments.cli:app", "Run the paper's experiments."),
    "trials": (
        "inon.trials.cli:app",
        "Inspect, verify and repair trial datasets (RGB-D scans of drop trials).",
    ),
    "ingest": ("inon.ingest.cli:app", "Ingest ROS bags or the paper's trial JSON files."),
    "sim": ("inon.sim.cli:app", "Simulate drop trials in PyBullet."),
    "objects": (
        "inon.objects_cli:app",
        "Register your own objects (photos, descriptions, geometry).",
    ),
    "reproduce": (
        "inon.reproduce_cli:reproduce_command",
        "Verify or fetch the data, encode the objects, run every experiment of the paper and "
        "write results/.",
    ),
    "predict": (
        "inon.predict_cli:predict_command",
        "P(in) and P(on) for one drop trial, printed as JSON.",
    ),
    "serve": ("inon.serve.cli:serve_command", "Serve the model over HTTP."),
    "ros": ("inon.serve.cli:ros_command", "A ROS 1 node answering inon predict on ~answer."),
    "kept": (
        "inon.serve.kept_cli:app",
        "Check the answers inon serve and inon ros keep (for /review and fine-tuning).",
    ),
    "report": ("inon.report.cli:app", "Build the results report (markdown and HTML)."),
}


def load_command(name: str) -> Any:
    """The click command behind `inon NAME` (imports its module)."""
    import typer.main

    target, help_text = COMMANDS[name]
    module_name, attribute = target.split(":")
    obj = getattr(importlib.import_module(module_name), attribute)
    if isinstance(obj, typer.Typer):
        command = typer.main.get_command(obj)
        command.help = help_text
    else:
        single = typer.Typer()
        single.command(name)(obj)
        command = typer.main.get_command(single)
    command.name = name
    return command


class LazyGroup(TyperGroup):
    """A group whose sub-commands are listed from `COMMANDS` and imported when resolved."""

    def __init__(self, **attrs: Any) -> None:
        super().__init__(**attrs)
        for name, (_, help_text) in COMMANDS.items():
            # A stand-in that only knows its help, until the command is run.
            self.commands.setdefault(name, TyperCommand(name=name, help=help_text))
        self._loaded: set[str] = set()

    def resolve_command(self, ctx: Any, args: list[str]) -> Any:
        name = args[0] if args else None
        if name in COMMANDS and name not in self._loaded:
            self.commands[name] = load_command(name)
            self._loaded.add(name)
        return super().resolve_command(ctx, args)


def one_line_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    """A Python warning as the CLI prints it: `warning: MESSAGE` on one line of stderr (not
    the library's file, line and source line)."""

    text = " ".join(str(message).split())
    with contextlib.suppress(OSError, ValueError):  # stderr is gone
        (file or sys.stderr).write(f"warning: {bounded_message(text, 400)}\n")


class InonApp(typer.Typer):
    """The top-level app: Ctrl-C ends with one line and exit 130; an unforeseen OSError (a
    read-only folder, a full disk) with one line naming the file, not a traceback."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        warnings.showwarning = one_line_warning
        try:
            return super().__call__(*args, **kwargs)
        except KeyboardInterrupt:
            pass
        except SystemExit as exit_:
            if exit_.code != INTERRUPTED_EXIT:
                raise
        except OSError as error:
            where = f"{error.filename}: " if error.filename else ""
            sys.stderr.write(f"error: {where}{error.strerror or error}\n")
            sys.exit(1)
        say_interrupted()
        sys.exit(INTERRUPTED_EXIT)


app = InonApp(
    cls=LazyGroup,
    help="inon: detect whether a dropped object landed IN or ON another object.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """inon: detect whether a dropped object landed IN or ON another object."""
