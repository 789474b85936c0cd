"""`inon kept`: look after the answers `inon serve` and `inon ros` keep (`inon.serve.kept`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from inon._cli_util import reports_errors
from inon.serve.errors import KeptError

if TYPE_CHECKING:
    from inon.serve.kept import KeptStore

# Commands import the store inside, so `--help` loads no numpy (tests/test_cli.py).
app = typer.Typer(no_args_is_help=True, pretty_exceptions_enable=False)

KeptFolder = Annotated[
    Path | None,
    typer.Argument(help="The kept answers' folder (default: the one inon serve keeps in)."),
]


def _open(folder: Path | None, *, recover: bool = False) -> tuple[Path, KeptStore]:
    from inon.serve.kept import KeptStore, default_keep_dir

    chosen = folder if folder is not None else default_keep_dir()
    if not (chosen / "kept.sqlite").is_file():
        raise KeptError("no kept answers here (kept.sqlite is missing)", chosen)
    return chosen, KeptStore(chosen, recover=recover)


@app.command("verify")
@reports_errors
def verify_command(
    folder: KeptFolder = None,
    quick: Annotated[
        bool, typer.Option("--quick", help="Check that each file is there, not its contents.")
    ] = False,
) -> None:
    """Check every kept answer against its scan file (there, whole, its checksum), the store's
    size total and SQLite's integrity; list the scan files no record names (answers cut off
    while being kept). One line per finding; exit 1 if anything is damaged. Changes nothing."""
    chosen, store = _open(folder)
    with store:
        report = store.verify(check_files=not quick)
    for line in report.lines():
        typer.echo(line)
    if not report.ok:
        raise typer.Exit(code=1)


@app.command("info")
@reports_errors
def info_command(folder: KeptFolder = None) -> None:
    """How many answers are kept, how many labelled, and their size."""
    chosen, store = _open(folder)
    with store:
        counts = store.counts()
    typer.echo(
        f"{chosen}: {counts['answers']} kept answers, {counts['labelled']} labelled, "
        f"{counts['bytes'] / 1e6:.1f} MB of scans"
    )
