"""`inon reproduce`: the paper's tables from one command, resumable.

Stages, in order, each skipped when its output is already there for the same settings:
data (verify, else fetch), object encodings (cached by inon.features), Table A1 (All Pairs,
which also saves the pretraining), Table A2 without egocentric input, the trial dataset (a
user's own with --trials, else the simulator's default set of every Robot Pair, simulated
once into the cache and resumed if interrupted) with the simulator's agreement with the
robot, Table II and Table A2 from the RGB-D trials (Table A2's egocentric rows that are not
in Table II only with --full), a calibrated model for `inon predict`, with --trials the
sim-to-real learning curve (pretrained on the simulated set, fine-tuned on yours), and the
report. One loop runs them (`inon.experiments.engine.stages.run_stages`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, replace
from functools import cache, partial
from pathlib import Path

from inon import __version__
from inon._io import write_json
from inon.choices import ExecutorKind, LabelSource
from inon.data.cache import cache_dir, default_data_root
from inon.data.errors import DataError
from inon.data.fetch import fetch, verify
from inon.data.pairs import load_robot_pairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext, ensure_prior, prepare, with_folds
from inon.experiments.engine.keys import stage_key
from inon.experiments.engine.physics_prior import PriorConfig
from inon.experiments.engine.runner import RowProgress
from inon.experiments.engine.stages import Say, Setting, Stage, StageLog, run_stages
from inon.experiments.studies.stages import learning_curve_stage
from inon.experiments.tables.egocentric.tables import DEFAULT_EGO_TABLE_ROWS, EGO_TABLE_ROWS
from inon.experiments.tables.stages import allpairs_stage, robot_ego_stage, robot_no_ego_stage
from inon.experiments.training.stages import calibration_stage
from inon.objects import ObjectRegistry
from inon.objects.catalog import builtin_catalog_path
from inon.parallel import ExecutorConfig
from inon.report import build_report
from inon.trials import TrialDataset
from inon.trials.folds import read_folds

# The row whose model `inon predict` serves: M_att, the best egocentric row on the simulated
# trials' dev fold (IN .85, ON .91 against M_ego's .71, .85; 10 seeds, `inon experiment
# robotpairs --trials SIM --labels trials --row Ego --row "Ego att"`).
PREDICT_ROW = "Ego att"


@dataclass(frozen=True)
class ReproduceConfig:
    out: Path = Path("results")
    quick: bool = False
    trials: Path | None = None  # a user's own trial dataset instead of the simulated one
    mirror: Path | None = None
    workers: int = 2
    executor: ExecutorKind = "local"  # or "ray": the parallel stages on Ray (inon.parallel)
    ray_address: str | None = None
    # --quick is a smoke run of every stage: 2 seeds, 5 epochs, 1 simulated trial per pair.
    seeds: int | None = None  # default: 10 (the paper's)
    epochs: int | None = None  # default: 30 (the paper's)
    sim_trials: int | None = None  # simulated trials per Robot Pair: 5 (the paper's)
    learning_curve: bool = True  # with --trials: also simulate, pretrain and fine-tune
    # Also Table A2's egocentric rows that are not in Table II (Ego+L, Ego+V and their "pre"),
    # and Tables A1 and A2's learned rows on geometry, the prior or soft votes (G, L+V+G, ...):
    # together about as dear as the rest of the run, so `make demo` leaves them out.
    full: bool = False
    # Physics prior P: simulated drops per All Pairs pair (3 per Robot Pair; physics only,
    # cached); 0 leaves the prior rows out. Default 1 (0 with --quick).
    prior_drops: int | None = None

    def prior_drops_per_pair(self) -> int:
        if self.prior_drops is not None:
            return self.prior_drops
        return 0 if self.quick else 1

    folds: Path | None = None  # with trials: the user's folds file in place of the paper's
    registry: Path | None = None  # the user's object registry (default: the per-user one)

    def executor_config(self) -> ExecutorConfig:
        return ExecutorConfig(self.executor, self.workers, self.ray_address)

    def sim_trials_per_pair(self) -> int:
        return self.sim_trials or (1 if self.quick else 5)

    def train_config(self) -> TrainConfig:
        seeds = self.seeds or (2 if self.quick else 10)
        epochs = self.epochs or (5 if self.quick else 30)
        return TrainConfig.first_seeds(seeds, epochs)


@dataclass(frozen=True)
class Progress:
    """Callbacks that report progress: each object encoded, each experiment row done, trials
    simulated (a count) and, once known, the total trials to simulate."""

    on_object: Callable[[str], None] | None = None
    on_row: Callable[[str], None] | None = None
    on_simulated: Callable[[int], None] | None = None
    on_simulation_total: Callable[[int], None] | None = None


def ensure_data(root: Path, mirror: Path | None, say: Say) -> None:
    problems = verify(root)
    if not problems:
        say(f"data verified in {root}")
        return
    say(f"fetching data into {root} from {mirror or 'upstream'}")
    report = fetch(root, mirror=mirror)
    if not report.ok:
        names = ", ".join(p for p, _ in report.failed)
        raise DataError(f"{len(report.failed)} data file(s) failed verification: {names}", root)


def reproduce(
    config: ReproduceConfig,
    *,
    say: Say = print,
    on_object: Callable[[str], None] | None = None,
    on_row: Callable[[str], None] | None = None,
    on_simulated: Callable[[int], None] | None = None,
    on_simulation_total: Callable[[int], None] | None = None,
    on_row_total: Callable[[int], None] | None = None,
) -> StageLog:
    """Run every stage (see the module doc). The callbacks report progress (see `Progress`)."""
    config.executor_config()  # a bad --executor is a clear error now
    if config.trials is not None:
        TrialDataset.open(config.trials)  # a clear error now, not after the first stages
    if config.folds is not None:
        if config.trials is None:
            raise DataError("--folds needs --trials: the folds' pairs take their trials' labels")
        read_folds(config.folds)
    config.out.mkdir(parents=True, exist_ok=True)
    if on_row is not None and on_row_total is not None:
        on_row = RowProgress(on_row, on_row_total)  # each stage says how many rows it runs
    progress = Progress(on_object, on_row, on_simulated, on_simulation_total)
    log = run_stages(_stages(config, progress, say), say)
    settings = {k: str(v) if isinstance(v, Path) else v for k, v in asdict(config).items()}
    write_json(config.out / "reproduce.json", {"config": settings, "log": asdict(log)})
    return log


def _stages(config: ReproduceConfig, progress: Progress, say: Say) -> Iterator[Stage]:
    """The stages in order; each is made when the one before has run, so that it can be keyed
    on what that one made (the object embeddings, the simulated trials)."""
    root, out, train = default_data_root(), config.out, config.train_config()
    where = config.executor_config()
    registry = ObjectRegistry.open(config.registry)
    yield Stage("data", lambda _: ensure_data(root, config.mirror, say))
    encoded = cache(partial(prepare, root, on_object=progress.on_object, registry=registry))
    yield Stage("encode", lambda _: encoded())
    ctx = encoded()  # what the encode stage made
    if config.folds is not None and config.trials is not None:
        # Before the prior: it covers the pairs of the folds (registered objects included).
        ctx = with_folds(ctx, config.trials, config.folds)
        say(f"your folds {config.folds} replace the paper's Robot Pairs (labels from the trials)")
    drops = config.prior_drops_per_pair()
    if drops:
        with_prior = cache(partial(_physics_prior, ctx, drops, where, progress))
        yield Stage(
            "physics_prior",
            lambda _: with_prior(),
            title=f"physics prior: {drops} drop(s) per pair, 3 per Robot Pair (physics only, "
            "cached)",
        )
        ctx = with_prior()
    # Without --full, Tables A1 and A2 train only the paper's object-data rows; the physics
    # prior's rows that need no training ("physics, no training", "G+P linear") stay.
    ctx = replace(ctx, physical_rows=config.full)
    setting = Setting(ctx, train, out, where)
    yield allpairs_stage(setting, progress.on_row)
    yield robot_no_ego_stage(setting, progress.on_row)
    labels: LabelSource
    if config.trials is None:
        trials, simulation = _simulation(config, progress, say)
        yield from simulation
        labels = "trials"  # the simulator's physics labels its trials
    else:
        trials, labels = config.trials, "robot"  # a user's own recordings: the robot's labels
    rows = EGO_TABLE_ROWS if config.full else DEFAULT_EGO_TABLE_ROWS
    yield robot_ego_stage(setting, trials, labels, rows=rows, on_row=progress.on_row)
    yield calibration_stage(setting, trials, labels, PREDICT_ROW)
    if config.folds is not None:
        say("learning curve (sim to real): skipped (the simulated set's pairs are not your folds')")
    elif config.trials is None:
        say("learning curve (sim to real): skipped (it needs your own trials, --trials)")
    elif not config.learning_curve:
        say("learning curve (sim to real): skipped (--no-learning-curve)")
    else:
        simulated, simulation = _simulation(config, progress, say)
        yield learning_curve_stage(
            setting, simulated, trials, needs=simulation, on_step=progress.on_row
        )
    yield Stage("report", lambda _: build_report(out, trials=trials), title="building the report")


def _physics_prior(
    ctx: ExperimentContext, drops: int, where: ExecutorConfig, progress: Progress
) -> ExperimentContext:
    """The context with the physics prior P of every pair (simulated once, cached)."""

    return ensure_prior(
        ctx,
        PriorConfig(drops=drops),
        where,
        progress=progress.on_simulated,
        on_total=progress.on_simulation_total,
    )


def _simulation(
    config: ReproduceConfig, progress: Progress, say: Say
) -> tuple[Path, tuple[Stage, Stage]]:
    """The simulated default set (every Robot Pair) and the two stages that make it: simulate
    (the simulator resumes a set that is not complete yet) and its agreement with the robot's
    labels."""
    # The simulator (and pybullet) load only when the simulated set is needed.
    from inon.sim.runner import SimConfig

    sim = SimConfig(trials=config.sim_trials_per_pair(), seed=0)
    # The folder is named after everything that shapes a trial (settings, catalog, simulator
    # version), so a changed simulator never resumes into trials made by an older one.
    shape = stage_key(sim.key_text(), builtin_catalog_path().read_text(), __version__)
    path = cache_dir() / "sim" / f"robot-pairs-seed{sim.seed}-{sim.trials}-trials-{shape[:10]}"

    def simulate(_: str) -> None:
        from inon.sim.runner import run_simulation, select_pairs

        pairs = select_pairs("robot")
        say(f"simulating {len(pairs)} Robot Pairs x {sim.trials} trials into {path}")
        summary = run_simulation(
            pairs,
            path,
            sim,
            progress=progress.on_simulated,
            on_total=progress.on_simulation_total,
            executor=config.executor_config(),
        )
        say(f"{summary.added} trials simulated ({summary.already_present} already there)")

    def agreement(_: str) -> None:
        from inon.sim.agreement import compare, labels_from_index

        dataset = TrialDataset.open(path)
        report = compare(load_robot_pairs().pairs, labels_from_index(dataset.index))
        write_json(
            config.out / "sim_agreement.json",
            {"experiment": "sim_agreement", "dataset": str(path), "producer": dataset.producer}
            | report.to_dict(),
        )

    return path, (Stage("simulate", simulate), Stage("sim_agreement", agreement))


# The rows of Table II the closing summary names, in order.
SUMMARY_ROWS = ("Ego", "Ego att", "Ego+L+V pre")


def summary_lines(out: Path, seconds: float) -> list[str]:
    """The closing lines of a run: where the report is, Table II's headline (test fold,
    honest protocol, IN / ON) beside the paper's figures, and the wall time."""
    lines = [f"report: {out / 'report.html'} (and {out / 'report.md'})"]
    path = out / "robotpairs_ego.json"
    cells: dict[tuple[str, str], tuple[float | None, float | None]] = {}
    if path.exists():
        import json

        for record in json.loads(path.read_text(encoding="utf-8")).get("records", []):
            if record.get("fold") != "test" or record.get("row") not in SUMMARY_ROWS:
                continue
            if record.get("relation") == "on" and record.get("on_reading") == "paper":
                continue  # the headline reads ON as the trials label it
            honest = (record.get("honest") or {}).get("mean")
            paper = record.get("paper")
            cells[(record["row"], record["relation"])] = (
                honest,
                paper[0] if isinstance(paper, list | tuple) and paper else None,
            )

    def fmt(value: float | None) -> str:
        return "—" if value is None else f"{value:.2f}".removeprefix("0")

    rows = [row for row in SUMMARY_ROWS if (row, "in") in cells or (row, "on") in cells]
    if rows:
        lines.append("Table II, test, IN / ON: ours (honest protocol) vs the paper's")
        for row in rows:
            ours_in, paper_in = cells.get((row, "in"), (None, None))
            ours_on, paper_on = cells.get((row, "on"), (None, None))
            lines.append(
                f"  {row:<12} {fmt(ours_in)} / {fmt(ours_on)}   paper {fmt(paper_in)} / "
                f"{fmt(paper_on)}"
            )
    minutes, rest = divmod(round(seconds), 60)
    lines.append(f"wall time: {minutes} min {rest} s")
    return lines
