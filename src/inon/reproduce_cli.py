"""`inon reproduce`: thin wrapper over inon.reproduce."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from inon._cli_util import (
    err_console,
    progress_bar,
    reports_errors,
)
from inon.cli_options import Executor, RayAddress, Registry, ResultsOut, Workers


@reports_errors
def reproduce_command(
    out: ResultsOut = Path("results"),
    quick: Annotated[
        bool,
        typer.Option(
            "--quick",
            help="A smoke run of every stage: 2 seeds, 5 epochs, 1 simulated trial per pair.",
        ),
    ] = False,
    trials: Annotated[
        Path | None,
        typer.Option("--trials", help="Your own ingested trial dataset instead of simulated."),
    ] = None,
    mirror: Annotated[
        Path | None, typer.Option("--mirror", help="Local mirror of the paper's data.")
    ] = None,
    workers: Workers = 2,
    executor: Executor = "local",
    ray_address: RayAddress = None,
    seeds: Annotated[int | None, typer.Option("--seeds", min=1, help="Override seeds.")] = None,
    epochs: Annotated[int | None, typer.Option("--epochs", min=1, help="Override epochs.")] = None,
    full: Annotated[
        bool,
        typer.Option(
            "--full",
            help="Also Table A2's egocentric rows that are not in Table II (Ego+L, Ego+V, "
            "Ego+L pre, Ego+V pre) and Tables A1/A2's learned rows on geometry, the physics "
            "prior or soft votes (G, L+V+G, L+V+G+P, soft; the untrained physics rows run "
            "anyway): about as long again as the default run.",
        ),
    ] = False,
    learning_curve: Annotated[
        bool,
        typer.Option(
            "--learning-curve/--no-learning-curve",
            help="With --trials: pretrain on the simulated set, fine-tune on yours.",
        ),
    ] = True,
    folds: Annotated[
        Path | None,
        typer.Option(
            "--folds",
            help="With --trials: your folds file (`inon trials split`) in place of the paper's.",
        ),
    ] = None,
    registry: Registry = None,
    sim_trials: Annotated[
        int | None,
        typer.Option("--sim-trials", min=1, help="Simulated trials per Robot Pair (5; 1 quick)."),
    ] = None,
    prior_drops: Annotated[
        int | None,
        typer.Option(
            "--prior-drops",
            min=0,
            help="Physics prior: simulated drops per All Pairs pair, 3 per Robot Pair, physics "
            "only, cached (1; 0 with --quick: no prior rows).",
        ),
    ] = None,
) -> None:
    """Verify or fetch the data, encode the objects, run every experiment of the paper and
    write results/ (JSON, markdown, report). An interrupted run picks up where it stopped."""
    import time

    from inon.reproduce import ReproduceConfig, reproduce, summary_lines  # torch, when run

    start = time.perf_counter()

    config = ReproduceConfig(
        out=out,
        quick=quick,
        trials=trials,
        mirror=mirror,
        workers=workers,
        executor=executor,
        ray_address=ray_address,
        seeds=seeds,
        epochs=epochs,
        sim_trials=sim_trials,
        learning_curve=learning_curve,
        full=full,
        prior_drops=prior_drops,
        folds=folds,
        registry=registry,
    )
    with progress_bar() as progress:
        objects = progress.add_task("encoding objects", total=90)
        rows = progress.add_task("experiment rows", total=0, visible=False)
        row_total = [0]

        def expect_rows(count: int) -> None:  # each stage adds its rows as it starts
            row_total[0] += count
            progress.update(rows, total=row_total[0], visible=True)

        simulated = progress.add_task("simulated trials", total=None, visible=False)
        reproduce(
            config,
            say=lambda text: progress.console.print(text, highlight=False),
            on_object=lambda _: progress.advance(objects),
            on_row=lambda _: progress.advance(rows),
            on_simulated=lambda n: progress.advance(simulated, n),
            on_simulation_total=lambda n: progress.reset(simulated, total=n, visible=True),
            on_row_total=expect_rows,
        )
    for line in summary_lines(out, time.perf_counter() - start):
        err_console.print(line, highlight=False)
