"""`inon experiment robustness`: detectors against held-out shifted trial sets.

Heavy modules (torch, the experiment) are imported inside the command, so that `--help`
stays quick.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from inon._cli_util import err_console, progress_bar, reports_errors
from inon.choices import (
    EVAL_FOLDS,
    EvalFold,
    Locations,
    locations_source,
    parser,
)
from inon.cli_options import DataRoot, ResultsOut
from inon.experiments.engine.options import (
    Augment,
    Labels,
    augmentation_option,
    experiment_context,
    write_study,
)

RESULTS_NAME = "robustness"


def _named(values: list[str], option: str) -> list[tuple[str, Path]]:
    """NAME=PATH values of a repeatable option, or a usage error."""
    out = []
    for value in values:
        name, sep, path = value.partition("=")
        if not sep or not name.strip() or not path.strip():
            err_console.print(f"error: {option} takes NAME=PATH, not {value!r}")
            raise typer.Exit(code=2)
        out.append((name.strip(), Path(path.strip())))
    return out


@reports_errors
def robustness_command(
    train: Annotated[
        list[str],
        typer.Option(
            "--train",
            help="NAME=DATASET (repeatable): a detector of --row trained here on DATASET's "
            "train Robot Pairs, each seed's epoch chosen on its dev pairs; its in-domain "
            "figure is DATASET's test fold.",
        ),
    ] = [],  # noqa: B006
    model: Annotated[
        list[str],
        typer.Option(
            "--model",
            help="NAME=DIR (repeatable): a saved model folder (`inon experiment train-model`), "
            "answering as `inon predict`; in-domain: the test fold of the set it names.",
        ),
    ] = [],  # noqa: B006
    shift: Annotated[
        list[str],
        typer.Option(
            "--shift",
            help="NAME=DATASET (repeatable): a held-out shifted trial set (e.g. `inon sim run "
            "--pairs docs/robustness/test_pairs.csv` with domain options); its test-fold "
            "Robot Pairs are tested.",
        ),
    ] = [],  # noqa: B006
    evaluation: Annotated[
        list[str],
        typer.Option(
            "--eval",
            help="NAME=DATASET (repeatable): another set of the training domains (e.g. a hard "
            "set, `inon sim run --domain hard`), its test fold scored beside the rest.",
        ),
    ] = [],  # noqa: B006
    row: Annotated[
        str,
        typer.Option(
            "--row", help="The model --train trains (e.g. 'Ego att', 'Ego att wide', 'Ego')."
        ),
    ] = "Ego att",
    labels: Labels = "trials",
    locations: Annotated[
        Locations,
        typer.Option(
            "--locations",
            parser=locations_source,
            help="Where M_att looks in every trial, trained and tested alike: 'found' (O_T "
            "found in the pre scan) or 'given' (at each trial's recorded target location, its "
            "centre as a pixel, as a robot gives `inon predict` the place it aimed at).",
        ),
    ] = "found",
    fold: Annotated[
        EvalFold,
        typer.Option(
            "--fold",
            parser=parser(EVAL_FOLDS),
            help="Which Robot Pairs of every set are scored: 'test' (the figures to report) or "
            "'dev' (to choose settings on: the shifted sets made for the dev-fold pairs; the "
            "in-domain figure is then the dev fold that chose each seed's epoch).",
        ),
    ] = "test",
    augment: Augment = "none",
    hardest: Annotated[
        int,
        typer.Option("--hardest", min=0, help="Hardest trials kept per detector and shift."),
    ] = 3,
    out: ResultsOut = Path("results"),
    seeds: Annotated[int, typer.Option("--seeds", min=1, help="Seeds 1..N of --train.")] = 5,
    epochs: Annotated[int, typer.Option("--epochs", min=1, help="Epochs of --train.")] = 30,
    root: DataRoot = None,
) -> None:
    """Accuracy of each detector per held-out shift beside its in-domain figure and each
    set's majority class (test-fold Robot Pairs only, honest protocol), with the hardest
    shifted trials and where the detector looked: OUT/robustness.json, .md and .png."""
    from inon.experiments.engine.config import TrainConfig
    from inon.experiments.studies.robustness import DetectorSpec, render_markdown, run_robustness
    from inon.report.robustness import accuracy_chart

    augmentation = augmentation_option(augment)
    detectors = [DetectorSpec(name, trials=path) for name, path in _named(train, "--train")]
    detectors += [DetectorSpec(name, model=path) for name, path in _named(model, "--model")]
    if not detectors:
        err_console.print("error: name a detector: --train NAME=DATASET or --model NAME=DIR")
        raise typer.Exit(code=2)
    shifts = _named(shift, "--shift")
    _named(evaluation, "--eval")  # a usage error before any work
    ctx = experiment_context(root)
    with progress_bar() as progress:
        task = progress.add_task(
            "robustness", total=2 * len(detectors) + len(shifts) + len(evaluation)
        )
        results = run_robustness(
            detectors,
            shifts,
            ctx=ctx,
            config=replace(TrainConfig.first_seeds(seeds, epochs), augmentation=augmentation),
            row_label=row,
            labels=labels,
            hardest=hardest,
            on_step=lambda _: progress.advance(task),
            data_root=root,
            evaluations=_named(evaluation, "--eval"),
            locations=locations,
            fold=fold,
        )
    command = "inon experiment robustness" + "".join(
        [f" --train {v}" for v in train]
        + [f" --model {v}" for v in model]
        + [f" --eval {v}" for v in evaluation]
        + [f" --shift {v}" for v in shift]
        + [f" --row '{row}' --labels {labels} --seeds {seeds} --epochs {epochs}"]
        + ([f" --locations {locations}"] if locations != "found" else [])
        + ([f" --fold {fold}"] if fold != "test" else [])
        + ([f" --augment {augment}"] if augmentation is not None else [])
    )
    results = type(results)(
        results.meta | {"command": command},
        results.sets,
        results.detectors,
        results.cells,
        results.hardest,
    )
    chart = accuracy_chart(results, "Robustness")
    write_study(out, RESULTS_NAME, results.to_json(), command, render_markdown(results), chart)
