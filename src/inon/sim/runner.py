"""Run many drop trials (on an `inon.parallel` executor) and write them as a trial dataset.

Each trial is seeded from (seed, grasped, target, trial) alone, so the same seed gives the same
trials bit for bit whatever the number of workers, the order, or how often a run was resumed.
"""

from __future__ import annotations

import csv
import hashlib
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import ClassVar, TypeVar

import numpy as np

from inon import __version__
from inon.choices import FOLDS
from inon.data import load_objects, load_robot_pairs
from inon.objects.catalog import Catalog, builtin_catalog_path, load_catalog
from inon.objects.errors import CatalogError
from inon.objects.shapes import ObjectModel
from inon.parallel import ExecutorConfig, TaskRun, run_tasks
from inon.sim.camera import (
    DEFAULT_SURVEY,
    HEIGHT,
    SURVEY_POSES,
    WIDTH,
    Camera,
    CameraPose,
    Frame,
    Lighting,
    SensorNoise,
)
from inon.sim.domains import Domains, TrialDomains, domain_seed, trial_domains
from inon.sim.errors import SimError
from inon.sim.keys import check_key_fields, key_text, later_field
from inon.sim.locate import target_location
from inon.sim.scene import DropScene, DropSettings, Outcome
from inon.sim.sensors import DEFAULT_SENSOR, sensor_camera
from inon.sim.survey import MIN_EYE_DISTANCE_M as MIN_EYE_DISTANCE_M
from inon.sim.survey import MIN_EYE_OFFSET_M as MIN_EYE_OFFSET_M
from inon.sim.survey import SimDomain as SimDomain
from inon.sim.survey import check_eye as check_eye
from inon.sim.survey import parse_survey as parse_survey
from inon.sim.survey import scaled_noise as scaled_noise
from inon.sim.survey import survey_domains as survey_domains
from inon.trials import (
    POOLED_HEIGHT,
    POOLED_WIDTH,
    TargetLocation,
    Trial,
    TrialDataset,
    TrialsError,
    make_key,
    pool,
)
from inon.trials.index import EncodedTrial, IndexRow, encoded_trial

R = TypeVar("R")  # what a trial job returns

Pair = tuple[str, str]
Progress = Callable[[int], None]  # called with the number of trials just finished


def trial_seed(seed: int, grasped: str, target: str, trial: int) -> int:
    """A 64-bit seed that depends on nothing but the run seed and the trial's identity."""
    digest = hashlib.sha256(f"inon-sim|{seed}|{grasped}|{target}|{trial}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def read_pairs_csv(path: Path) -> list[Pair]:
    """Pairs from a CSV of `grasped,target` rows (a header row naming them is skipped)."""
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise SimError(f"cannot read pair list: {error}", path) from error
    pairs: list[Pair] = []
    for line, row in enumerate(rows, start=1):
        cells = [cell.strip() for cell in row]
        if not any(cells):
            continue
        if len(cells) < 2 or not cells[0] or not cells[1]:
            raise SimError(f"line {line}: expected 'grasped,target', got {row!r}", path)
        if line == 1 and cells[0].lower() in ("grasped", "o_g", "ob1"):
            continue
        pairs.append((cells[0], cells[1]))
    if not pairs:
        raise SimError("the pair list is empty", path)
    return pairs


def select_pairs(spec: str, data_root: Path | None = None) -> list[Pair]:
    """`robot`: the paper's Robot Pairs of every fold; `all`: every ordered pair of objects
    within a fold (All Pairs, ON); otherwise a CSV file of pairs."""
    if spec == "robot":
        robot = load_robot_pairs(data_root)
        return list(dict.fromkeys((p.grasped, p.target) for p in robot.pairs))
    if spec == "all":
        table = load_objects(data_root)
        pairs: list[Pair] = []
        for fold in FOLDS:
            names = [info.name for info in table.in_fold(fold)]
            pairs += [(g, t) for g in names for t in names]
        return pairs
    path = Path(spec)
    if not path.exists():
        raise SimError(f"--pairs must be 'robot', 'all' or a CSV file; no file {spec!r}")
    return read_pairs_csv(path)


# A pooled set is rendered at half the D415's stream and pooled 5x5: the same 64x48 cells as
# the robot's 640x480 pooled 10x10, in half the time (rendering is most of a trial's cost);
# the sensor noise is scaled to keep its physical size (`inon.sim.camera.Camera`).
POOLED_RENDER_SIZE = (WIDTH // 2, HEIGHT // 2)


@dataclass(frozen=True)
class SimConfig:
    """Everything that decides what a trial looks like: equal configs give equal trials.

    full_res: store the frames as rendered, at width x height (default 640x480, the D415's
    stream); otherwise store them pooled to 64x48, rendered at width x height (default
    320x240), which must be a whole multiple of 64x48.
    """

    trials: int = 5  # per pair and domain
    seed: int = 0
    full_res: bool = False
    render: bool = True
    width: int | None = None  # None: 640 with full_res, else 320
    height: int | None = None  # None: 480 with full_res, else 240
    noise: SensorNoise = field(default_factory=SensorNoise)
    survey: str = DEFAULT_SURVEY  # the camera's survey pose, a key of SURVEY_POSES
    settings: DropSettings = field(default_factory=DropSettings)
    catalog_files: tuple[str, ...] = ()
    # Camera set-ups; each pair gets `trials` trials in each, numbered domain by domain
    # (domain d holds trials d*trials .. d*trials + trials - 1). Empty: the default one.
    domains: tuple[SimDomain, ...] = ()
    # The world's domains (`inon.sim.domains`): each trial draws its values from them. The
    # default is today's world. Joined after the first key layout: keys when not the default.
    world: Domains = later_field(default_factory=Domains)

    LATER_KEYS: ClassVar[tuple[str, ...]] = ("world",)

    def __post_init__(self) -> None:
        self.pool_factor  # noqa: B018 (a size that cannot be pooled is refused here)
        if self.survey not in SURVEY_POSES:
            raise SimError(
                f"unknown survey pose {self.survey!r}; expected one of {', '.join(SURVEY_POSES)}"
            )
        if len(set(self.domains)) != len(self.domains):
            raise SimError("the same camera domain is given twice")

    def key_text(self) -> str:
        """What names a cache after this config (`inon.sim.keys.key_text`): every setting
        that shapes a trial, the drop settings' included."""
        return key_text(self)

    def record(self) -> dict[str, object]:
        """What a simulated dataset records in its index (`TrialDataset.producer`): every
        setting that changes a trial's outcome or pixels (the drop settings, the seed, the
        camera and sensor, the built-in catalog's digest) under SIM_RECORD_COMPARED, which a
        resumed run must match (`run_simulation` refuses otherwise); the inon version and the
        extra catalog files' digests are recorded for reference only (a registry's catalog
        grows as objects are registered, which changes no earlier object's physics)."""

        return {
            "kind": SIM_RECORD_KIND,
            "seed": self.seed,
            "settings": asdict(self.settings),
            "camera": {
                "full_res": self.full_res,
                "render_size": list(self.render_size),
                "survey": self.survey,
                "noise": asdict(self.noise),
                "domains": [domain.name for domain in self.domains],
            },
            # Trial numbers are domain by domain, so with domains the count per domain is part
            # of what a trial number means; without, more trials per pair extend a set.
            "domain_trials": self.trials if self.domains else None,
            **({} if self.world.is_default else {"world": self.world.record()}),
            "catalog_sha256": _digest(builtin_catalog_path()),
            "extra_catalogs_sha256": [_digest(Path(path)) for path in self.catalog_files],
            "inon_version": __version__,
        }

    @property
    def trials_per_pair(self) -> int:
        return self.trials * max(1, len(self.domains))

    def domain_of(self, trial: int) -> SimDomain | None:
        """The domain trial number `trial` is simulated in (None: the default set-up)."""
        return self.domains[trial // self.trials] if self.domains else None

    @property
    def render_size(self) -> tuple[int, int]:
        """(width, height) of the rendered frames."""
        default = (WIDTH, HEIGHT) if self.full_res else POOLED_RENDER_SIZE
        return (self.width or default[0], self.height or default[1])

    @property
    def pool_factor(self) -> int:
        """How many rendered pixels a side of a 64x48 cell covers (1 with full_res)."""
        if self.full_res:
            return 1
        width, height = self.render_size
        factor = width // POOLED_WIDTH
        if factor < 1 or width != factor * POOLED_WIDTH or height != factor * POOLED_HEIGHT:
            raise SimError(
                f"a pooled set is rendered at a whole multiple of {POOLED_WIDTH}x"
                f"{POOLED_HEIGHT}; got {width}x{height}"
            )
        return factor


check_key_fields(SimConfig)

SIM_RECORD_KIND = "inon.sim"
# The fields of `SimConfig.record` a resumed simulation must match.
SIM_RECORD_COMPARED = (
    "kind",
    "seed",
    "settings",
    "camera",
    "domain_trials",
    "catalog_sha256",
    "world",
)


def _digest(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as error:
        raise SimError(f"cannot read catalog file: {error}", path) from error


@dataclass(frozen=True)
class SimulatedFrames:
    """One trial's two scans as rendered (before pooling), where the camera took them, and
    the trial's lighting."""

    pre: Frame
    post: Frame
    pre_pose: CameraPose
    post_pose: CameraPose
    lighting: Lighting


class TrialSimulator:
    """A scene, a camera and the catalog: simulates one trial at a time in this process."""

    def __init__(self, config: SimConfig, catalog: Catalog | None = None) -> None:
        self.config = config
        self.catalog = catalog or load_catalog(config.catalog_files)
        self.scene = DropScene(config.settings, render=config.render)
        survey = SURVEY_POSES[config.survey]
        self.camera = Camera(*config.render_size, config.noise, survey)
        self._cameras = {
            domain: Camera(
                *config.render_size,
                scaled_noise(config.noise, domain.noise_scale),
                domain.pose(survey),
            )
            for domain in config.domains
        }
        self._sensor_cameras: dict[tuple[SimDomain | None, str], Camera] = {}

    def close(self) -> None:
        self.scene.close()

    def camera_of(self, trial: int, sensor: str = DEFAULT_SENSOR) -> Camera:
        """The camera trial number `trial` is taken with (its domain's, or the run's), with the
        depth sensor `sensor`."""
        domain = self.config.domain_of(trial)
        camera = self.camera if domain is None else self._cameras[domain]
        if sensor == DEFAULT_SENSOR:
            return camera
        key = (domain, sensor)
        if key not in self._sensor_cameras:
            self._sensor_cameras[key] = sensor_camera(
                sensor, camera.width, camera.height, camera.noise, camera.survey
            )
        return self._sensor_cameras[key]

    def trial_domains(self, grasped: str, target: str, trial: int) -> TrialDomains | None:
        """The trial's domain values and what they put into it (None: today's world)."""
        if self.config.world.is_default:
            return None
        seed = domain_seed(self.config.seed, grasped, target, trial)
        return trial_domains(self.config.world, seed, self.catalog, grasped, target)

    def _models(
        self, grasped: str, target: str, found: TrialDomains | None
    ) -> tuple[ObjectModel, ObjectModel]:
        if found is None:
            return self.catalog.resolve(grasped), self.catalog.resolve(target)
        return found.grasped, found.target

    def __enter__(self) -> TrialSimulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def outcome(self, grasped: str, target: str, trial: int) -> Outcome:
        """Physics only: the end state of the trial (the same physics as `simulate`)."""
        rng = np.random.default_rng(trial_seed(self.config.seed, grasped, target, trial))
        _ = rng.integers(0, 2**63)  # the camera's stream, drawn first in `simulate` too
        found = self.trial_domains(grasped, target, trial)
        outcome, _, _ = self.scene.run(
            *self._models(grasped, target, found),
            rng,
            world=None if found is None else found.world,
        )
        return outcome

    def simulate(self, grasped: str, target: str, trial: int) -> tuple[Trial, Outcome]:
        trial_, outcome, _ = self.simulate_frames(grasped, target, trial)
        return trial_, outcome

    def simulate_frames(
        self, grasped: str, target: str, trial: int
    ) -> tuple[Trial, Outcome, SimulatedFrames]:
        """`simulate`, also returning both scans as rendered (with their segmentation masks)
        and the camera poses; `self.scene` stays in the trial's end state until the next one."""
        config = self.config
        rng = np.random.default_rng(trial_seed(config.seed, grasped, target, trial))
        # The camera draws from its own stream so that rendering never changes the physics.
        camera_rng = np.random.default_rng(rng.integers(0, 2**63))
        found = self.trial_domains(grasped, target, trial)
        camera = self.camera_of(trial, DEFAULT_SENSOR if found is None else found.sensor)
        domain = config.domain_of(trial)
        base = None if found is None else found.camera_pose(camera.survey)
        survey = camera.survey_pose(camera_rng, base=base)
        lighting = camera.lighting(camera_rng)
        if found is not None:
            lighting = found.lighting(lighting)
        paint = None if found is None else found.paint
        poses: list[CameraPose] = []
        located: list[TargetLocation | None] = []

        def capture(scene: DropScene) -> object:
            pose = camera.survey_pose(
                camera_rng, jitter_m=camera.noise.rescan_jitter_m, base=survey
            )
            poses.append(pose)
            frame = camera.capture(scene, pose, lighting, camera_rng, paint=paint)
            if not located:  # the pre scan: where O_T is before the drop
                full = config.render_size if config.full_res else (WIDTH, HEIGHT)
                located.append(target_location(scene, camera, pose, frame.segmentation, full))
            return frame

        outcome, pre, post = self.scene.run(
            *self._models(grasped, target, found),
            rng,
            capture_pre=capture,
            capture_post=capture,
            world=None if found is None else found.world,
        )
        if not (isinstance(pre, Frame) and isinstance(post, Frame)):
            raise SimError(f"the scene of {grasped} + {target} returned no scans")
        result = Trial.of_scans(
            grasped=grasped,
            target=target,
            trial=trial,
            pre=pre,
            post=post,
            intrinsics=camera.intrinsics,
            label_in=outcome.label_in,
            label_on=outcome.label_on,
            source=f"sim:seed={config.seed}"
            + ("" if domain is None else f";domain={config.domains.index(domain)};{domain.name}"),
            target_location=located[0],
            domains=None if found is None else found.values,
        )
        if not config.full_res:
            result = pool(result, config.pool_factor)
        frames = SimulatedFrames(pre, post, poses[0], poses[1], lighting)  # type: ignore[arg-type]
        return result, outcome, frames


# --- tasks of the executor (inon.parallel): one simulator per worker, built once
def make_simulator(config: SimConfig) -> TrialSimulator:
    return TrialSimulator(config)


def _encoded_trial_task(simulator: TrialSimulator, job: tuple[str, str, int]) -> EncodedTrial:
    """Simulate one trial and encode its file; the driver writes it (workers write nothing)."""
    trial, _ = simulator.simulate(*job)
    return encoded_trial(trial)


def _outcome_task(simulator: TrialSimulator, job: tuple[str, str, int]) -> Outcome:
    return simulator.outcome(*job)


def _check_names(catalog: Catalog, pairs: Iterable[Pair]) -> None:
    try:
        for grasped, target in pairs:
            catalog.resolve(grasped)
            catalog.resolve(target)
    except CatalogError as error:  # the simulator's input check, as its other ones
        raise SimError(error.reason, error.path) from None


def check_pairs(pairs: Iterable[Pair], config: SimConfig) -> None:
    """Fail now, with the closest names, if a pair names an object the catalog lacks."""
    _check_names(load_catalog(config.catalog_files), pairs)


def _jobs(pairs: Sequence[Pair], trials: int, per_pair: int) -> list[tuple[str, str, int]]:
    if trials < 1:
        raise SimError(f"--trials must be at least 1, got {trials}")
    return [(g, t, i) for g, t in dict.fromkeys(pairs) for i in range(per_pair)]


@dataclass(frozen=True)
class RunSummary:
    added: int  # trials this run simulated and indexed (re-created ones included)
    already_present: int
    seconds: float
    rewritten: int = 0  # indexed trials whose file was missing or broken, simulated again
    added_elsewhere: int = 0  # simulated here but indexed first by another process
    executor: str = "local, 1 worker process"
    retried: tuple[str, ...] = ()  # "key: why" of each task run again after its worker died


def _executor(workers: int, executor: ExecutorConfig | None) -> ExecutorConfig:
    if executor is not None:
        return executor
    if workers < 1:
        raise SimError(f"--workers must be at least 1, got {workers}")
    return ExecutorConfig("local", workers)


def run_simulation(
    pairs: Sequence[Pair],
    out: str | Path,
    config: SimConfig,
    workers: int = 1,
    progress: Progress | None = None,
    on_total: Callable[[int], None] | None = None,
    flush_every: int = 1,
    executor: ExecutorConfig | None = None,
) -> RunSummary:
    """Simulate `config.trials` trials of each pair into the dataset at `out`, resumably:
    trials already in the dataset are skipped; each finished trial is indexed as it comes
    in (`flush_every` 1: one line appended to the index's journal), so a kill loses at most
    the trials in flight.

    The trials run where `executor` says (default: `workers` local processes). Workers
    return each trial's encoded file and this process alone writes the dataset, so a
    task retried after its worker died writes its trial once, and no worker needs to
    reach the dataset's folder (a multi-machine cluster needs no shared storage).
    """
    executor = _executor(workers, executor)
    if not config.render:
        raise SimError("a dataset needs rendered scans; use simulate_outcomes for physics only")
    started = time.perf_counter()
    catalog = load_catalog(config.catalog_files)
    _check_names(catalog, pairs)
    dataset = TrialDataset.create(out, "full" if config.full_res else "pooled", exist_ok=True)
    all_jobs = _jobs(pairs, config.trials, config.trials_per_pair)
    # A trial whose file was deleted or damaged is simulated again (the same, bit for bit).
    todo = [job for job in all_jobs if dataset.needs_write(make_key(*job))]
    if todo or dataset.producer is not None:
        # The set records the settings that made it; a resumed run with others is refused
        # (a set already complete that records none has nothing to mix and is left alone).
        try:
            dataset.claim_producer(config.record(), SIM_RECORD_COMPARED)
        except TrialsError as error:
            raise SimError(f"simulated trial set: {error.reason}", error.path) from None
    rewrite = {make_key(*job) for job in todo if make_key(*job) in dataset}
    if on_total is not None:
        on_total(len(todo))
    pending: list[IndexRow] = []
    counts = {"added": 0, "elsewhere": 0}

    def flush() -> None:
        new = set(dataset.register(pending)) | rewrite
        added = sum(row["key"] in new for row in pending)
        counts["added"] += added
        counts["elsewhere"] += len(pending) - added
        pending.clear()

    run = _simulator_run(_encoded_trial_task, todo, config, executor)
    try:
        with run:
            for result in run:
                if result.value is None:
                    continue  # lost: reported below, simulated by the next run
                row, payload = result.value
                pending.append(dataset.store_encoded(row, payload))
                if len(pending) >= flush_every:
                    flush()
                if progress is not None:
                    progress(1)
    finally:
        # Whatever finished is indexed, even when interrupted: the next run resumes from it.
        if pending:
            flush()
        dataset.compact()  # the index whole in index.json again (appends went to its journal)
    if run.lost:
        raise SimError(
            f"{len(run.lost)} trial(s) were lost with their workers, e.g. {run.lost[0].label} "
            f"({run.lost[0].reason}); rerun the same command to simulate them",
            dataset.path,
        )
    return RunSummary(
        counts["added"],
        len(all_jobs) - len(todo),
        time.perf_counter() - started,
        rewritten=len(rewrite),
        added_elsewhere=counts["elsewhere"],
        executor=executor.describe(),
        retried=tuple(f"{task.label}: {task.reason}" for task in run.retried),
    )


def simulate_outcomes(
    pairs: Sequence[Pair],
    config: SimConfig,
    workers: int = 1,
    progress: Progress | None = None,
    executor: ExecutorConfig | None = None,
) -> dict[Pair, list[Outcome]]:
    """Physics only (no rendering): the outcomes of every trial of every pair, trial order."""
    executor = _executor(workers, executor)
    config = SimConfig(**{**config.__dict__, "render": False})
    catalog = load_catalog(config.catalog_files)
    _check_names(catalog, pairs)
    jobs = _jobs(pairs, config.trials, config.trials_per_pair)
    outcomes = run_trial_jobs(_outcome_task, jobs, config, executor, progress)
    result: dict[Pair, list[Outcome]] = {}
    for (grasped, target, _), outcome in zip(jobs, outcomes, strict=True):
        result.setdefault((grasped, target), []).append(outcome)
    return result


def _simulator_run(
    task: Callable[[TrialSimulator, tuple[str, str, int]], R],
    jobs: Sequence[tuple[str, str, int]],
    config: SimConfig,
    executor: ExecutorConfig,
) -> TaskRun[R]:
    """`task` of every (grasped, target, trial) job on the executor, each worker with its own
    simulator (`make_simulator(config)`), a job named by its trial key."""
    return run_tasks(
        task,
        jobs,
        executor,
        setup=make_simulator,
        setup_args=(config,),
        label=lambda job: make_key(*job),
    )


def run_trial_jobs(
    task: Callable[[TrialSimulator, tuple[str, str, int]], R],
    jobs: Sequence[tuple[str, str, int]],
    config: SimConfig,
    executor: ExecutorConfig,
    progress: Callable[[int], None] | None = None,
) -> list[R]:
    """`task` of every (grasped, target, trial) job on the executor, each worker with its own
    simulator; the results in the jobs' order. A trial lost past its retries is an error."""
    found: dict[int, R] = {}
    run = _simulator_run(task, jobs, config, executor)
    with run:
        for done in run:
            if done.value is None:
                raise SimError(f"trial {make_key(*jobs[done.index])} was lost: {done.lost}")
            found[done.index] = done.value
            if progress is not None:
                progress(1)
    return [found[index] for index in range(len(jobs))]
