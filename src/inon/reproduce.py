"""`inon reproduce`: the paper's tables from one command, resumable.

Stages, in order, each skipped when its output is already there for the same settings:
data (verify, else fetch), object encodings (cached by inon.features), Table A1 (All Pairs,
which also saves the pretraining), Table A2 without egocentric input, the trial dataset (a
user's own with --trials, else the simulator's default set of every Robot Pair, simulated
once into the cache and resumed if interrupted) with the simulator's agreement with the
robot, Table II and Table A2 from the RGB-D trials, a calibrated model for `inon predict`,
with --trials the sim-to-real learning curve (pretrained on the simulated set, fine-tuned on
yours), and the report.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from inon import __version__
from inon._io import write_json
from inon.data.cache import cache_dir, default_data_root
from inon.data.errors import DataError
from inon.data.fetch import fetch, verify
from inon.data.pairs import load_robot_pairs
from inon.data.readings import ON_READINGS
from inon.experiments.config import TrainConfig
from inon.experiments.context import ExperimentContext, prepare, with_folds
from inon.experiments.egocentric import (
    run_egocentric_experiment,
    train_predictor,
    write_egocentric_results,
)
from inon.experiments.learning_curve import run_learning_curve
from inon.experiments.objectdata_jobs import (
    ensure_prior,
    run_allpairs_table,
    run_robot_no_ego_table,
)
from inon.experiments.pretraining import pretrained_ready
from inon.experiments.results import TITLES, write_results
from inon.objects import ObjectRegistry
from inon.parallel import ExecutorConfig
from inon.report import build_report
from inon.trials import TrialDataset
from inon.trials.folds import read_folds

Say = Callable[[str], None]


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
    executor: str = "local"  # or "ray": the parallel stages on a Ray cluster (inon.parallel)
    ray_address: str | None = None
    # --quick is a smoke run of every stage: 2 seeds, 5 epochs, 1 simulated trial per pair.
    seeds: int | None = None  # default: 10 (the paper's)
    epochs: int | None = None  # default: 30 (the paper's)
    sim_trials: int | None = None  # simulated trials per Robot Pair: 5 (the paper's)
    learning_curve: bool = True  # with --trials: also simulate, pretrain and fine-tune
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
        return ExecutorConfig(self.executor, self.workers, self.ray_address)  # type: ignore[arg-type]

    def sim_trials_per_pair(self) -> int:
        return self.sim_trials or (1 if self.quick else 5)

    def train_config(self) -> TrainConfig:
        seeds = self.seeds or (2 if self.quick else 10)
        epochs = self.epochs or (5 if self.quick else 30)
        return TrainConfig(seeds=tuple(range(1, seeds + 1)), epochs=epochs)


@dataclass
class StageLog:
    done: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)


def _stage_key(*parts: Any) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _finished(path: Path, key: str) -> bool:
    """True when `path` is a results file written by the same stage settings."""
    try:
        return json.loads(path.read_text())["meta"].get("stage_key") == key
    except (OSError, ValueError, KeyError, TypeError):
        return False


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
) -> StageLog:
    """Run every stage (see the module doc). The callbacks report progress: each object
    encoded, each experiment row done, trials simulated (a count) and, once known, the total
    trials to simulate."""
    where = config.executor_config()  # a bad --executor is a clear error now
    if config.trials is not None:
        TrialDataset.open(config.trials)  # a clear error now, not after the first stages
    if config.folds is not None:
        if config.trials is None:
            raise DataError("--folds needs --trials: the folds' pairs take their trials' labels")
        read_folds(config.folds)
    registry = ObjectRegistry.open(config.registry)
    log = StageLog()
    out = config.out
    out.mkdir(parents=True, exist_ok=True)
    root = default_data_root()

    def timed(name: str, fn: Callable[[], None]) -> None:
        start = time.perf_counter()
        fn()
        log.seconds[name] = time.perf_counter() - start
        log.done.append(name)

    timed("data", lambda: ensure_data(root, config.mirror, say))
    context: list[ExperimentContext] = []
    timed("encode", lambda: context.append(prepare(root, on_object=on_object, registry=registry)))
    ctx = context[0]
    drops = config.prior_drops_per_pair()
    if drops:

        def prior() -> None:
            from inon.sim.prior import PriorConfig

            say(f"physics prior: {drops} drop(s) per pair, 3 per Robot Pair (physics only, cached)")
            context[0] = ensure_prior(
                context[0],
                PriorConfig(drops=drops),
                config.workers,
                progress=on_simulated,
                on_total=on_simulation_total,
            )

        timed("physics_prior", prior)
        ctx = context[0]
    if config.folds is not None and config.trials is not None:
        ctx = with_folds(ctx, config.trials, config.folds)
        say(f"your folds {config.folds} replace the paper's Robot Pairs (labels from the trials)")
    train = config.train_config()
    base_meta = ctx.metadata() | {"train_config": train.as_dict()}
    pretrained = out / "pretrained"

    key = _stage_key("allpairs", base_meta)
    if _finished(out / "allpairs.json", key) and pretrained_ready(ctx, train, pretrained):
        log.skipped.append("allpairs")
        say("Table A1 (All Pairs): already done")
    else:

        def allpairs() -> None:
            say("Table A1 (All Pairs) and the All Pairs pretraining")
            start = time.perf_counter()
            records = run_allpairs_table(ctx, train, pretrained, where, on_row)
            meta = base_meta | {"stage_key": key, "seconds": time.perf_counter() - start}
            write_results(out, "allpairs", records, meta, TITLES["allpairs"])

        timed("allpairs", allpairs)

    key = _stage_key("robotpairs_no_ego", base_meta, ON_READINGS)
    if _finished(out / "robotpairs_no_ego.json", key):
        log.skipped.append("robotpairs_no_ego")
        say("Table A2 without egocentric input: already done")
    else:

        def robot_no_ego() -> None:
            say("Table A2 without egocentric input (Robot Pairs, robot labels)")
            start = time.perf_counter()
            records = run_robot_no_ego_table(ctx, train, pretrained, where, on_row)
            meta = base_meta | {"stage_key": key, "seconds": time.perf_counter() - start}
            write_results(
                out,
                "robotpairs_no_ego",
                records,
                meta,
                TITLES["robotpairs_no_ego"],
            )

        timed("robotpairs_no_ego", robot_no_ego)
    if config.trials is not None:
        trials, labels = config.trials, "robot"  # a user's own recordings: the robot's labels
    else:
        trials, labels = (
            _simulated_set(config, timed, say, on_simulated, on_simulation_total),
            "trials",
        )
    ego_meta = base_meta | {"trials": _dataset_stamp(trials), "labels": labels}
    key = _stage_key("robotpairs_ego", ego_meta)
    if _finished(out / "robotpairs_ego.json", key):
        log.skipped.append("robotpairs_ego")
        say("Table II and Table A2 from the RGB-D trials: already done")
    else:

        def robot_ego() -> None:
            say(f"Table II and Table A2 from the RGB-D trials of {trials} ({labels} labels)")
            result = run_egocentric_experiment(
                trials,
                ctx=ctx,
                config=train,
                pretrained_dir=pretrained,
                workers=where,
                labels=labels,
                on_done=on_row,
            )
            result["meta"]["stage_key"] = key
            write_egocentric_results(out, result)

        timed("robotpairs_ego", robot_ego)

    key = _stage_key("calibration", ego_meta)
    if _finished(out / "calibration.json", key):
        log.skipped.append("calibration")
        say("calibrated model: already done")
    else:

        def calibrated_model() -> None:
            say(f"training the calibrated {PREDICT_ROW} model for `inon predict` (seed 1)")
            summary = train_predictor(
                trials,
                out / "model",
                ctx=ctx,
                row_label=PREDICT_ROW,
                config=TrainConfig(seeds=(1,), epochs=train.epochs),
                pretrained_dir=pretrained,
                labels=labels,
            )
            write_json(
                out / "calibration.json",
                {
                    "experiment": "calibration",
                    "meta": ctx.metadata() | {"stage_key": key, "model": str(out / "model")},
                    "relations": summary["relations"],
                },
            )

        timed("calibration", calibrated_model)

    if config.folds is not None:
        say("learning curve (sim to real): skipped (the simulated set's pairs are not your folds')")
    elif config.trials is None or not config.learning_curve:
        say("learning curve (sim to real): skipped (it needs your own trials, --trials)")
    else:
        key = _stage_key("learning_curve", ego_meta)
        if _finished(out / "learning_curve.json", key):
            log.skipped.append("learning_curve")
            say("learning curve: already done")
        else:

            def curve() -> None:
                simulated = _simulated_set(config, timed, say, on_simulated, on_simulation_total)
                say(f"learning curve: M_ego pretrained on {simulated}, fine-tuned on {trials}")
                result = run_learning_curve(
                    simulated,
                    trials,
                    ctx=ctx,
                    config=train,
                    pretrain_labels="trials",
                    finetune_labels="robot",
                    on_step=on_row,
                )
                result["meta"]["stage_key"] = key
                write_json(out / "learning_curve.json", result)

            timed("learning_curve", curve)

    def report() -> None:
        say("building the report")
        build_report(out, trials=trials)

    timed("report", report)
    settings = {k: str(v) if isinstance(v, Path) else v for k, v in asdict(config).items()}
    write_json(out / "reproduce.json", {"config": settings, "log": asdict(log)})
    return log


def _dataset_stamp(path: Path) -> dict[str, Any]:
    """What identifies a trial dataset's content for resuming: its path and index hash."""
    index = path / "index.json"
    return {"path": str(path), "index_sha256": hashlib.sha256(index.read_bytes()).hexdigest()}


def _simulated_set(
    config: ReproduceConfig,
    timed: Callable[[str, Callable[[], None]], None],
    say: Say,
    on_simulated: Callable[[int], None] | None = None,
    on_total: Callable[[int], None] | None = None,
) -> Path:
    """The simulated default set (every Robot Pair), simulated now if it is not complete yet
    (the simulator resumes), and its agreement with the robot's labels."""
    # The simulator (and pybullet) load only when the simulated set is needed.
    from inon.sim.agreement import compare, labels_from_index
    from inon.sim.catalog import builtin_catalog_path
    from inon.sim.runner import SimConfig, run_simulation, select_pairs

    sim = SimConfig(trials=config.sim_trials_per_pair(), seed=0)
    # The folder is named after everything that shapes a trial (settings, catalog, simulator
    # version), so a changed simulator never resumes into trials made by an older one.
    shape = _stage_key(repr(sim), builtin_catalog_path().read_text(), __version__)
    path = cache_dir() / "sim" / f"robot-pairs-seed{sim.seed}-{sim.trials}-trials-{shape[:10]}"
    pairs = select_pairs("robot")

    def simulate() -> None:
        say(f"simulating {len(pairs)} Robot Pairs x {sim.trials} trials into {path}")
        summary = run_simulation(
            pairs,
            path,
            sim,
            progress=on_simulated,
            on_total=on_total,
            executor=config.executor_config(),
        )
        say(f"{summary.added} trials simulated ({summary.already_present} already there)")

    timed("simulate", simulate)

    def agreement() -> None:
        robot = load_robot_pairs()
        report = compare(robot.pairs, labels_from_index(TrialDataset.open(path).index))
        write_json(
            config.out / "sim_agreement.json",
            {"experiment": "sim_agreement", "dataset": str(path)} | report.to_dict(),
        )

    timed("sim_agreement", agreement)
    return path
