"""`inon experiment adaptation`: a detector adapted to a held-out domain with n labelled trials.

Heavy modules (torch, the experiment) are imported inside the command, so that `--help`
stays quick.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from inon._cli_util import err_console, progress_bar, reports_errors
from inon.cli_options import DataRoot, ResultsOut
from inon.experiments.engine.options import Labels, experiment_context, write_study

DEFAULT_SIZES = "0,5,10,20,50,100"


def _sizes(text: str) -> list[int]:
    try:
        sizes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        sizes = []
    if not sizes or min(sizes) < 0:
        err_console.print(f"error: --sizes takes comma-separated trial counts >= 0, not {text!r}")
        raise typer.Exit(code=2)
    return sizes


@reports_errors
def adaptation_command(
    trials: Annotated[
        Path,
        typer.Option(
            "--trials",
            help="Trial dataset of the domain adapted to (e.g. `inon sim run` with --domain "
            "options held out of the detector's training): n trials drawn from its train "
            "fold, its dev fold chooses each epoch, its test fold is scored.",
        ),
    ],
    model: Annotated[
        str,
        typer.Option(
            "--model", help="The detector adapted: a model folder, or 'shipped' (inon's own)."
        ),
    ] = "shipped",
    sizes: Annotated[
        str, typer.Option("--sizes", help="Numbers of labelled trials, comma-separated.")
    ] = DEFAULT_SIZES,
    in_domain: Annotated[
        int,
        typer.Option(
            "--in-domain",
            min=1,
            help="Train trials of the in-domain detector, trained from scratch (all the "
            "train fold holds when fewer).",
        ),
    ] = 1000,
    labels: Labels = "trials",
    folds: Annotated[
        Path | None,
        typer.Option("--folds", help="Your folds file (`inon trials split`) for the dataset."),
    ] = None,
    out: ResultsOut = Path("results"),
    seeds: Annotated[int, typer.Option("--seeds", min=1, help="Seeds 1..N.")] = 5,
    epochs: Annotated[int, typer.Option("--epochs", min=1, help="Epochs per model.")] = 30,
    root: DataRoot = None,
) -> None:
    """A detector fine-tuned on n labelled trials of a held-out domain, against training
    from scratch on the same n and a detector trained in that domain (honest protocol,
    test-fold pairs, mean over seeds): OUT/adaptation.json, .md and .png."""
    from inon.experiments.engine.config import TrainConfig
    from inon.experiments.studies.adaptation import (
        RESULTS_NAME,
        goal_lines,
        render_markdown,
        run_adaptation,
    )
    from inon.experiments.training.finetune import start_from
    from inon.report.adaptation import adaptation_chart

    counts = _sizes(sizes)
    start = start_from(model)
    ctx = experiment_context(root, trials=trials if folds is not None else None, folds=folds)
    with progress_bar() as progress:
        task = progress.add_task("adaptation", total=2 * (1 + len([n for n in counts if n])))
        results = run_adaptation(
            trials,
            start,
            ctx=ctx,
            config=TrainConfig.first_seeds(seeds, epochs),
            sizes=counts,
            in_domain_trials=in_domain,
            labels=labels,
            on_step=lambda _: progress.advance(task),
        )
    command = (
        f"inon experiment adaptation --trials {trials} --model {model} --sizes "
        f"{','.join(map(str, sorted(set(counts))))} --in-domain {in_domain} --labels {labels} "
        f"--seeds {seeds} --epochs {epochs}" + ("" if folds is None else f" --folds {folds}")
    )
    results = type(results)(results.meta | {"command": command}, results.curves)
    markdown = render_markdown(results)
    chart = adaptation_chart(results, "Adaptation")
    write_study(out, RESULTS_NAME, results.to_json(), command, markdown, chart, goal_lines(results))
