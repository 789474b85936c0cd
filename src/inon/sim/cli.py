"""CLI commands of inon.sim (registered by inon.cli): thin wrappers over the runner."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from inon._cli_util import executor_config, failed, transient_bar
from inon._io import write_json
from inon.cli_options import DataRoot, Executor, RayAddress, Registry
from inon.data import load_robot_pairs
from inon.errors import InonError
from inon.objects import ObjectRegistry
from inon.sim.errors import no_geometry

# Commands import the simulator inside, so `--help` loads no pybullet or numpy
# (tests/test_cli.py).
app = typer.Typer(help="Simulate drop trials in PyBullet.", no_args_is_help=True)

_CATALOG_HELP = (
    "Extra catalog file(s) of the built-in form; their objects add to or replace the built-in ones."
)
# --root as every other command names it; --data-root, its older name, still works.


SimWorkers = Annotated[
    int, typer.Option(help="Worker processes (with --executor ray: the private cluster's CPUs).")
]
TrialsPerPair = Annotated[int, typer.Option(help="Trials per pair.")]


def _parse_size(text: str | None) -> tuple[int | None, int | None]:
    if text is None:
        return None, None
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(part.strip().isdigit() for part in parts):
        raise typer.BadParameter(f"expected WIDTHxHEIGHT such as 320x240, got {text!r}")
    return int(parts[0]), int(parts[1])


def _registry_catalog(registry: Path | None, pairs: list[tuple[str, str]]) -> list[str]:
    """The registry's objects with geometry as a catalog file (first, so --catalog files
    win); a pair naming a registered object without geometry is an error that says so."""

    objects = ObjectRegistry.open(registry)
    if not len(objects):
        return []
    entries = {entry.name: entry for entry in objects}
    for name in dict.fromkeys(n for pair in pairs for n in pair):
        entry = entries.get(name)
        if entry is not None and entry.geometry is None and not entry.extends_paper_object:
            raise no_geometry(name)
    path = objects.write_sim_catalog()
    return [] if path is None else [str(path)]


def _surveys(poses: list[str], scales: list[float]) -> tuple[str, tuple]:
    """--survey (each a named pose or an eye X,Y,Z) and --noise-scale as SimConfig's survey
    pose and camera domains (`inon.sim.runner.survey_domains`); a bad pose is one line."""
    from inon.sim.runner import parse_survey, survey_domains

    return survey_domains([parse_survey(pose) for pose in poses], scales)


_SURVEY_HELP = (
    "The wrist camera's survey pose: 'overhead' (the default: ~70 degrees down, sees into "
    "containers), 'side' (the earlier ~47 degree pose) or an eye X,Y,Z in metres looking at "
    "the overhead pose's point (above it, 0.1 m away at least)."
)


_DOMAIN_HELP = (
    "The world's domains, repeatable, later ones changing earlier ones: a preset (default, "
    "randomised: a training set's ranges, hard: randomised with hard outcomes) or AXIS=VALUES, "
    "a level, a range or a list: clutter=0-4, camera=0-3, sensor=d415,d435,l515,azure_kinect, "
    "appearance=0-3, material=0-3, outcome=0-1 ('all': every value). Default: today's world."
)


@app.command()
def run(
    out: Annotated[Path, typer.Option("--out", help="Trial dataset folder to create or resume.")],
    pairs: Annotated[
        str,
        typer.Option(
            help="'robot' (the paper's Robot Pairs, every fold), "
            "'all' (every pair within a fold) or a CSV of grasped,target."
        ),
    ] = "robot",
    trials: TrialsPerPair = 5,
    seed: Annotated[
        int, typer.Option(help="Run seed; each trial is seeded from it and its key.")
    ] = 0,
    workers: SimWorkers = 1,
    executor: Executor = "local",
    ray_address: RayAddress = None,
    full_res: Annotated[
        bool,
        typer.Option(
            "--full-res",
            help="Keep the frames as rendered, 640x480 (default: pooled 64x48 as the paper's "
            "downsampled trials).",
        ),
    ] = False,
    render_size: Annotated[
        str | None,
        typer.Option(
            "--render-size",
            metavar="WxH",
            help="Rendered frame size (default: 320x240 pooled 5x5 to 64x48, which gives the "
            "robot's 64x48 cells in half the time; 640x480 with --full-res).",
        ),
    ] = None,
    survey: Annotated[
        list[str],
        typer.Option(
            "--survey",
            metavar="POSE",
            help=_SURVEY_HELP + " Repeatable: each pose is a camera domain, crossed with each "
            "--noise-scale.",
        ),
    ] = [],  # noqa: B006
    noise_scale: Annotated[
        list[float],
        typer.Option(
            "--noise-scale",
            help="A factor on every sensor-noise magnitude (repeatable; default 1).",
        ),
    ] = [],  # noqa: B006
    domain: Annotated[
        list[str],
        typer.Option(
            "--domain",
            "--domains",
            metavar="PRESET|AXIS=VALUES",
            help=_DOMAIN_HELP,
        ),
    ] = [],  # noqa: B006
    catalog: Annotated[list[Path], typer.Option("--catalog", help=_CATALOG_HELP)] = [],  # noqa: B006
    data_root: DataRoot = None,
    registry: Registry = None,
) -> None:
    """Simulate drop trials and write them as a trial dataset (resumable, deterministic).
    A pairs CSV may name the paper's objects and registered ones with geometry.

    With several --survey poses, an eye X,Y,Z, or --noise-scale, every pair gets --trials trials
    in each domain (each pose x each scale), numbered domain by domain; the trial's source
    names its domain. One named pose alone is the default set's camera, bit for bit.

    With --domain, each trial draws its world's values (clutter, camera, sensor, appearance,
    material, outcome) from the ranges given; the set records them, and each trial its own."""
    from inon.sim.domains import parse_domains
    from inon.sim.runner import SimConfig, check_pairs, run_simulation, select_pairs

    try:
        where = executor_config(executor, workers, ray_address)
        width, height = _parse_size(render_size)
        pose, domains = _surveys(survey, noise_scale)
        chosen = select_pairs(pairs, data_root)
        files = _registry_catalog(registry, chosen) + [str(p) for p in catalog]
        config = SimConfig(
            trials=trials,
            seed=seed,
            full_res=full_res,
            width=width,
            height=height,
            survey=pose,
            catalog_files=tuple(files),
            domains=domains,
            world=parse_domains(domain),
        )
        check_pairs(chosen, config)  # before the progress bar: a bad name is one clean line
        with transient_bar("simulating") as bar:
            summary = run_simulation(
                chosen,
                out,
                config,
                progress=bar.advance,
                on_total=bar.set_total,
                executor=where,
            )
    except InonError as error:
        raise failed(error) from None
    simulated = summary.added + summary.added_elsewhere
    rate = simulated / summary.seconds if summary.seconds else 0.0
    extra = ""
    if summary.rewritten:
        extra += f", {summary.rewritten} re-created (file missing or broken)"
    if summary.added_elsewhere:
        extra += f", {summary.added_elsewhere} indexed first by another process"
    typer.echo(
        f"{out}: {summary.added} trials simulated ({summary.already_present} already "
        f"there{extra}) in {summary.seconds:.1f} s ({rate:.2f} trials/s; {summary.executor})"
    )
    if summary.retried:
        typer.echo(f"{len(summary.retried)} trial(s) retried after their worker died:", err=True)
        for line in summary.retried:
            typer.echo(f"  retried {line}", err=True)


@app.command()
def agreement(
    dataset: Annotated[
        Path | None,
        typer.Argument(
            help="A simulated trial dataset; without one, "
            "the Robot Pairs are simulated now (physics only)."
        ),
    ] = None,
    json_out: Annotated[
        str | None,
        typer.Option(
            "--json", help="Write the report as JSON to this file ('-' for standard output)."
        ),
    ] = None,
    trials: Annotated[int, typer.Option(help="Trials per pair (without DATASET).")] = 5,
    seed: Annotated[int, typer.Option(help="Run seed (without DATASET).")] = 0,
    workers: Annotated[int, typer.Option(help="Worker processes (without DATASET).")] = 1,
    executor: Executor = "local",
    ray_address: RayAddress = None,
    catalog: Annotated[list[Path], typer.Option("--catalog", help=_CATALOG_HELP)] = [],  # noqa: B006
    data_root: DataRoot = None,
) -> None:
    """Compare the simulator's 5-trial outcomes with the real robot's Robot Pair labels."""
    from inon.sim.agreement import compare, labels_from_index, outcome_labels
    from inon.sim.runner import SimConfig, simulate_outcomes
    from inon.trials import TrialDataset

    try:
        robot = load_robot_pairs(data_root)
        if dataset is not None:
            opened = TrialDataset.open(dataset)
            labels = labels_from_index(opened.index)
            producer = opened.producer  # the simulator's settings, where the set records them
        else:
            pairs = list(dict.fromkeys((p.grasped, p.target) for p in robot.pairs))
            config = SimConfig(
                trials=trials, seed=seed, catalog_files=tuple(str(p) for p in catalog)
            )
            with transient_bar("simulating (physics only)", total=len(pairs) * trials) as bar:
                outcomes = simulate_outcomes(
                    pairs,
                    config,
                    progress=bar.advance,
                    executor=executor_config(executor, workers, ray_address),
                )
            labels = {pair: outcome_labels(found) for pair, found in outcomes.items()}
            producer = {**config.record(), "render": False}
        report = compare(robot.pairs, labels)
        document = {"producer": producer} | report.to_dict()
        if json_out == "-":
            typer.echo(json.dumps(document, indent=2))
            return
        if json_out is not None:
            write_json(json_out, document)
    except InonError as error:
        raise failed(error) from None
    for line in report.lines():
        typer.echo(line)


@app.command("tune")
def tune_command(
    out: Annotated[Path, typer.Option("--out", help="JSON to write.")] = Path(
        "results/sim_tuning.json"
    ),
    trials: Annotated[int, typer.Option(min=1, help="Physics-only drops per Robot Pair.")] = 3,
    workers: Annotated[int, typer.Option(min=1, help="Worker processes.")] = 2,
    data_root: DataRoot = None,
    candidate: Annotated[
        list[str],
        typer.Option("--candidate", help="Score only these candidates (repeat; default: all)."),
    ] = [],  # noqa: B006
    test: Annotated[
        bool,
        typer.Option(
            "--test/--no-test",
            help="Score the chosen one on test (--no-test: a look at "
            "train+dev only, e.g. before the final run; the README table needs the test line).",
        ),
    ] = True,
) -> None:
    """Choose the drop settings on the train and dev Robot Pairs' agreement with the robot
    (ON read as the paper defines it); the test fold is scored for the chosen one only."""
    from inon.sim.tuning import candidates_named, tune

    try:
        candidates = candidates_named(candidate)
        robot = load_robot_pairs(data_root)
        with transient_bar("candidate settings (train+dev)", total=len(candidates)) as bar:
            result = tune(
                robot.pairs,
                candidates,
                trials=trials,
                workers=workers,
                on_candidate=lambda _: bar.advance(),
                test=test,
            )
        write_json(out, result)
    except InonError as error:
        raise failed(error) from None
    for scored in result["candidates"]:
        rates = ", ".join(f"{k} {v['agreement']:.3f}" for k, v in scored["train_dev"].items())
        typer.echo(f"{scored['name']:<38} train+dev: {rates}; score {scored['score']:.3f}")
    found = result["test_of_chosen"]
    if found is None:
        typer.echo(f"chosen on train+dev: {result['chosen']} (test not scored)")
    else:
        test_line = ", ".join(f"{k} {v['agreement']:.3f}" for k, v in found.items())
        typer.echo(f"chosen on train+dev: {result['chosen']}; its test agreement: {test_line}")
    typer.echo(f"wrote {out}")


@app.command("catalog")
def show_catalog(
    catalog: Annotated[list[Path], typer.Option("--catalog", help=_CATALOG_HELP)] = [],  # noqa: B006
) -> None:
    """List the simulator's objects (checks a user catalog file too)."""
    from inon.objects.catalog import catalog_summary, load_catalog

    try:
        rows = catalog_summary(load_catalog(catalog))
    except InonError as error:
        raise failed(error) from None
    for row in rows:
        size = " x ".join(f"{v * 1000:.0f}" for v in row["size_m"])
        kind = "container" if row["container"] else ""
        typer.echo(
            f"{row['name']:<28}{size + ' mm':<22}{row['mass_kg'] * 1000:>8.1f} g  "
            f"{row['material']:<12}{kind:<10}{row['source']}"
        )


@app.command()
def visibility(
    out: Annotated[Path, typer.Option(help="JSON file to write: one record per trial.")],
    pairs: Annotated[
        str, typer.Option(help="'robot' (the Robot Pairs), 'all' or a CSV of grasped,target.")
    ] = "robot",
    trials: TrialsPerPair = 5,
    seed: Annotated[int, typer.Option(help="Run seed (as `inon sim run`: the same trials).")] = 0,
    workers: SimWorkers = 1,
    executor: Executor = "local",
    ray_address: RayAddress = None,
    render_size: Annotated[
        str | None,
        typer.Option("--render-size", metavar="WxH", help="Rendered size (default 320x240)."),
    ] = None,
    survey: Annotated[
        list[str],
        typer.Option(
            "--survey", metavar="POSE", help=_SURVEY_HELP + " Repeatable, as for `sim run`."
        ),
    ] = [],  # noqa: B006
    noise_scale: Annotated[
        list[float],
        typer.Option(
            "--noise-scale", help="A factor on every sensor-noise magnitude (as `sim run`)."
        ),
    ] = [],  # noqa: B006
    data_root: DataRoot = None,
) -> None:
    """How much of O_G each trial's post scan shows, inside and outside O_T's outline (from
    the segmentation masks; the trials are those `inon sim run` makes with the same options)."""
    from inon.sim.runner import SimConfig, check_pairs, select_pairs
    from inon.sim.visibility import measure_visibility

    try:
        where = executor_config(executor, workers, ray_address)
        width, height = _parse_size(render_size)
        pose, domains = _surveys(survey, noise_scale)
        chosen = select_pairs(pairs, data_root)
        config = SimConfig(
            trials=trials, seed=seed, width=width, height=height, survey=pose, domains=domains
        )
        check_pairs(chosen, config)
        with transient_bar("measuring", total=len(chosen) * config.trials_per_pair) as bar:
            records = measure_visibility(chosen, config, progress=bar.advance, executor=where)
        write_json(
            out,
            {
                "experiment": "visibility",
                "config": repr(config),
                "trials": [record.to_json() for record in records],
            },
        )
    except InonError as error:
        raise failed(error) from None
    seen = sum(1 for r in records if r.grasped_pixels > 0)
    typer.echo(f"{out}: {len(records)} trials, O_G visible in {seen}")
