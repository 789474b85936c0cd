"""CLI commands of inon.trials (registered by inon.cli)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Annotated

import typer

from inon._cli_util import failed, reports_errors
from inon.choices import RESOLUTIONS, Resolution, parser
from inon.cli_options import DataRoot, Registry
from inon.errors import InonError
from inon.trials.errors import TrialsError

# Commands import the dataset inside, so `--help` loads no numpy (tests/test_cli.py).
app = typer.Typer(help="Inspect, verify and repair trial datasets.", no_args_is_help=True)

_DATASET_HELP = "Trial dataset directory (holding index.json)."


@app.command("info")
def info(
    dataset: Annotated[Path, typer.Argument(help=_DATASET_HELP)],
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Summarise a trial dataset: pairs, trials per pair, label counts, resolution, sources,
    and whether every trial file is there."""
    from inon.trials.dataset import TrialDataset
    from inon.trials.summary import summarize

    try:
        summary = summarize(TrialDataset.open(dataset))
    except InonError as error:
        raise failed(error) from None
    if as_json:
        typer.echo(json.dumps(dataclasses.asdict(summary), indent=2))
    else:
        typer.echo("\n".join(summary.lines()))


@app.command("verify")
def verify(dataset: Annotated[Path, typer.Argument(help=_DATASET_HELP)]) -> None:
    """Read every trial file in full and list the bad ones (missing, truncated, unreadable, or
    disagreeing with the index), one line each; exit 1 if any. Changes nothing."""
    from inon.trials.dataset import TrialDataset

    try:
        report = TrialDataset.open(dataset).verify()
    except InonError as error:
        raise failed(error) from None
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
    dataset: Annotated[Path, typer.Argument(help="Trial dataset directory (its trials/ folder).")],
    resolution: Annotated[
        Resolution | None,
        typer.Option(
            parser=parser(RESOLUTIONS),
            help="'full' or 'pooled' (default: the old index's, else pooled when every trial "
            "is 64x48).",
        ),
    ] = None,
) -> None:
    """Rebuild index.json from the trial files (after it or some files were deleted or
    damaged). Unreadable files are moved to broken/, never deleted."""
    from inon.trials.dataset import TrialDataset

    try:
        _, report = TrialDataset.repair(dataset, resolution)
    except InonError as error:
        raise failed(error) from None
    lines = report.lines()
    for line in lines[:-1]:
        typer.echo(line, err=True)
    typer.echo(lines[-1])


@app.command("label")
@reports_errors
def label(
    dataset: Annotated[Path, typer.Argument(help="Trial dataset directory.")],
    labels: Annotated[
        Path,
        typer.Option(
            "--labels",
            help="CSV with header grasped,target,in,on (per pair) or grasped,target,trial,in,on "
            "(per trial); labels 1/0/y/n, empty = unknown.",
        ),
    ],
) -> None:
    """Set the IN / ON labels of ingested trials from a CSV (a per-trial row wins over its
    pair's row)."""
    from inon.trials.dataset import TrialDataset
    from inon.trials.folds import label_trials

    done = label_trials(TrialDataset.open(dataset), labels)
    typer.echo(f"labelled {done['trials']} trials of {done['pairs']} pairs")


@app.command("split")
@reports_errors
def split(
    dataset: Annotated[Path, typer.Argument(help="Labelled trial dataset directory.")],
    out: Annotated[Path, typer.Option("--out", help="Folds file to write (JSON).")],
    shares: Annotated[
        str, typer.Option("--shares", help="Shares of the objects in train,dev,test.")
    ] = "0.6,0.2,0.2",
    seed: Annotated[int, typer.Option("--seed", help="Seed of the random partitions.")] = 1,
    tries: Annotated[int, typer.Option("--tries", min=1, help="Random partitions tried.")] = 500,
) -> None:
    """Object-disjoint train/dev/test folds of a dataset's labelled pairs (no object in two
    folds, as the paper's), written as a file that experiments take with --folds."""
    from inon.trials.dataset import TrialDataset
    from inon.trials.folds import split_objects, write_folds

    try:
        parts = tuple(float(v) for v in shares.split(","))
    except ValueError:
        raise TrialsError(f"--shares {shares!r}: expected three numbers like 0.6,0.2,0.2") from None
    folds = split_objects(TrialDataset.open(dataset), shares=parts, seed=seed, tries=tries)
    write_folds(out, folds)
    counts = folds.counts()
    summary = ", ".join(
        f"{fold} {c['objects']} objects / {c['pairs']} pairs" for fold, c in counts.items()
    )
    typer.echo(f"{out}: {summary}; {len(folds.dropped)} pairs span two folds and are dropped")


@app.command("from-kept")
@reports_errors
def from_kept(
    kept: Annotated[
        Path,
        typer.Argument(
            help="The kept answers' folder (inon serve --keep; default kept/ under "
            "inon's data folder)."
        ),
    ],
    out: Annotated[Path, typer.Option("--out", help="The trial dataset to write (new).")],
    root: DataRoot = None,
    registry: Registry = None,
) -> None:
    """The kept answers marked on /review as a trial dataset (source "kept"; names resolved
    through the object registry; where each came from, its target location included, in
    kept.json beside the index): `inon trials split` it, then train on it."""
    # The objects' stages load here only, so that `inon trials info` imports no other stage.
    from inon.data import load_objects
    from inon.objects import ObjectRegistry
    from inon.serve.kept_trials import trials_from_kept

    objects = ObjectRegistry.open(registry).object_table(load_objects(root))
    done = trials_from_kept(kept, out, objects)
    typer.echo(
        f"{done.dataset}: {done.trials} trials of {done.pairs} pairs ({done.resolution}), "
        f"{done.label_in} with an IN label, {done.label_on} with an ON label"
    )
