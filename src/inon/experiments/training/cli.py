"""`inon experiment train-model`: the detector `inon predict`, `serve` and `ros` answer with.

The training (and with it torch) is imported inside the command, so that `--help` stays
quick (`tests/test_cli.py`).
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from inon._cli_util import (
    err_console,
    progress_bar,
    reports_errors,
)
from inon.choices import Locations, locations_source
from inon.cli_options import (
    DataRoot,
    Registry,
)
from inon.experiments.engine.options import (
    Augment,
    Epochs,
    Folds,
    JointWith,
    Labels,
    OnReadingOne,
    augmentation_option,
    experiment_context,
)
from inon.experiments.engine.spec import ATTENTION_ROW
from inon.experiments.tables.cli import ensure_pretrained

if TYPE_CHECKING:
    pass


@reports_errors
def train_model_command(
    trials: Annotated[Path, typer.Option("--trials", help="Trial dataset to train on.")],
    model: Annotated[Path, typer.Option("--model", help="Folder to save the model in.")],
    row: Annotated[
        str | None,
        typer.Option(
            "--row",
            help="Which model: Ego att, Ego att wide, Ego, Ego+L+V, Ego+L+V pre, ... (default: "
            "Ego att; with --finetune-from, MODEL's own row).",
        ),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Training seed.")] = 1,
    labels: Labels = "robot",
    on_reading: OnReadingOne = "labelled",
    out: Annotated[
        Path, typer.Option("--out", help="Results folder holding pretrained/ (for pre rows).")
    ] = Path("results"),
    epochs: Epochs = 30,
    root: DataRoot = None,
    folds: Folds = None,
    registry: Registry = None,
    joint_with: JointWith = None,
    locations: Annotated[
        Locations,
        typer.Option(
            "--locations",
            parser=locations_source,
            help="Where M_att looks in the trials it trains on: 'found' (O_T found in the pre "
            "scan) or 'given' (at each trial's recorded target location, its centre as a "
            "pixel: as `inon predict` reads a scan given the place the robot aimed at).",
        ),
    ] = "found",
    finetune_from: Annotated[
        str | None,
        typer.Option(
            "--finetune-from",
            metavar="MODEL",
            help="Start the egocentric models from MODEL's weights (a model folder, or "
            "'shipped': the detector shipped with inon) and print MODEL's figures on "
            "the dataset's dev and test folds before and the fine-tuned ones after.",
        ),
    ] = None,
    augment: Augment = "none",
) -> None:
    """Train the IN and ON models of one row on the train Robot Pairs of a trial dataset and
    save them (weights from the epoch with the best dev accuracy) for `inon predict`, with
    the object-data prior that answers with no scan. --folds: your folds' train pairs."""
    from inon.experiments.engine.config import TrainConfig
    from inon.experiments.engine.pretraining import pretrained_ready
    from inon.experiments.training.finetune import figure_lines, start_from
    from inon.experiments.training.predictor import train_predictor

    augmentation = augmentation_option(augment)
    start = None if finetune_from is None else start_from(finetune_from)
    if row is None:  # a fine-tune trains the row of the model it starts from
        saved_row = None if start is None else start.folder.manifest.row
        row = saved_row or ATTENTION_ROW.label
    ctx = experiment_context(root, registry=registry, trials=trials, folds=folds)
    config = TrainConfig(seeds=(seed,), epochs=epochs, augmentation=augmentation)
    # A fine-tune starts a "pre" row's object layers from MODEL, not from All Pairs.
    pre = start is None and "pre" in row.split()
    if pre and not pretrained_ready(ctx, config, out / "pretrained"):
        ensure_pretrained(ctx, config, out, 2)
    with progress_bar() as progress:
        task = progress.add_task(f"training {row}", total=None)
        summary = train_predictor(
            trials,
            model,
            ctx=ctx,
            row_label=row,
            seed=seed,
            config=config,
            pretrained_dir=out / "pretrained",
            labels=labels,
            on_reading=on_reading,
            on_epoch=lambda _: progress.advance(task),
            joint_with=joint_with,
            locations=locations,
            command=_train_model_command_line(
                trials,
                model,
                row,
                seed,
                labels,
                on_reading,
                out,
                epochs,
                root,
                folds,
                registry,
                joint_with,
                locations,
                "none" if augmentation is None else augment,
            )
            + ("" if start is None else f" --finetune-from {shlex.quote(start.source)}"),
            finetune_from=start,
        )
    # The full summary lists every Robot Pair the dataset lacks (hundreds for a small one) and
    # each calibration's abstention table: it goes to a file in the model folder (written
    # with it, `inon.modelfolder`); the printed one is the gist.
    saved = summary.to_json()
    print(_compact_json(_printed(saved)))
    err_console.print(
        f"full summary (every missing pair, abstention tables): {model / 'training_summary.json'}"
    )
    if summary.finetune is not None:
        for line in figure_lines(summary.finetune):
            err_console.print(line, highlight=False, markup=False)


def _train_model_command_line(
    trials: Path,
    model: Path,
    row: str,
    seed: int,
    labels: str,
    on_reading: str,
    out: Path,
    epochs: int,
    root: Path | None,
    folds: Path | None,
    registry: Path | None,
    joint_with: Path | None,
    locations: str = "found",
    augment: str = "none",
) -> str:
    """The `inon experiment train-model` command that trains this model again (for its
    card), every setting spelled out."""
    words = ["inon", "experiment", "train-model", "--trials", str(trials), "--model", str(model)]
    words += ["--row", row, "--seed", str(seed), "--labels", labels, "--epochs", str(epochs)]
    words += ["--on-reading", on_reading]
    if "pre" in row.split():
        words += ["--out", str(out)]
    if locations != "found":
        words += ["--locations", locations]
    if augment != "none":
        words += ["--augment", augment]
    for option, value in (
        ("--root", root),
        ("--folds", folds),
        ("--registry", registry),
        ("--joint-with", joint_with),
    ):
        if value is not None:
            words += [option, str(value)]
    return shlex.join(words)


# Left out of the printed summary (they stay in training_summary.json).
_FILE_ONLY_KEYS = frozenset({"abstention_test", "train_config"})


def _compact_json(value: object, indent: int = 0) -> str:
    """JSON with one line per innermost object or list (a coverage row, a temperature pair)."""
    pad = "  " * (indent + 1)
    if isinstance(value, dict) and any(isinstance(v, dict | list) for v in value.values()):
        items = [f"{pad}{json.dumps(k)}: {_compact_json(v, indent + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + "  " * indent + "}"
    if isinstance(value, list) and any(isinstance(v, dict | list) for v in value):
        items = [f"{pad}{_compact_json(v, indent + 1)}" for v in value]
        return "[\n" + ",\n".join(items) + "\n" + "  " * indent + "]"
    return json.dumps(value)


def _printed(value: object) -> object:
    """The summary with each "missing" list replaced by its length and the long tables
    (`_FILE_ONLY_KEYS`) left out."""
    if isinstance(value, dict):
        kept = {key: item for key, item in value.items() if key not in _FILE_ONLY_KEYS}
        return {
            key: len(item) if key == "missing" and isinstance(item, list) else _printed(item)
            for key, item in kept.items()
        }
    if isinstance(value, list):
        return [_printed(item) for item in value]
    return value


def register(app: typer.Typer) -> None:
    """The training commands on the `inon experiment` group."""
    app.command("train-model")(train_model_command)
