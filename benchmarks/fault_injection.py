"""Fault injection: kill -9 `inon ingest bags`, `inon sim run`, `inon reproduce`, `inon
experiment train-model` and a loaded `inon serve` keeping its answers at random moments, rerun,
and check that nothing was lost or corrupted.

Each command is first run once uninterrupted (the reference). Then, into a fresh folder, it is
started again and again and killed with SIGKILL (its whole process group, workers included)
at a moment drawn uniformly from the reference's run time, `--kills` times; a last run is let
finish. The result is compared with the reference: every trial present exactly once in the
index, every file readable (`TrialDataset.verify`), every array equal to the reference's; for
reproduce (a tiny config: `inject_reproduce`), every result file equal (JSON by its numbers,
the rest byte for byte). Prints "N kills, L lost, C corrupt" per command.

objects add (`inject_objects`) registers a new object (three noise photos) per kill into one
registry, kills the add, then runs the same add again: the object must then be registered
whole ("mixed": an entry whose photos or descriptions are not the ones given), and no
staging folder or temporary file may stay in the registry ("left behind"). For sim run and
ingest bags, a temporary file still beside the trials after the last run is left behind.

    python benchmarks/fault_injection.py                 # 20 kills each
    python benchmarks/fault_injection.py --skip ingest --skip sim --fresh-cache
    python benchmarks/fault_injection.py --kills 5 --skip reproduce
    python benchmarks/fault_injection.py --skip ingest --skip reproduce --skip train-model \
        --skip kept  # sim run and objects add
    python benchmarks/fault_injection.py --skip ingest --skip sim --skip reproduce --skip kept
    python benchmarks/fault_injection.py --skip ingest --skip sim --skip reproduce \
        --skip train-model  # the kept answers of inon serve

train-model (`inject_train_model`) retrains a model folder in place, each run with the other
of two seeds, and kills it: half the kills at a moment drawn from the whole run, half while
it writes the folder (once the folder written beside it holds a drawn number of parts). After
each kill `inon predict` must answer exactly as the old model or the new one ("mixed" counts
any other answer, "lost" a folder that no longer answers); after the last, a rerun must leave
the new model and nothing beside it ("litter").

For `inon serve` (kind "kept"): the service is started on one kept answers' folder, loaded by
8 clients posting 64x48 scans, and killed with SIGKILL at a random moment of its load, then
started again, `--kills` times; every answer a client was given as kept ("kept": its id) must
be in the store, and `inon kept verify` must find nothing wrong (the answers in flight at a
kill may leave a scan file without a record: counted, harmless).

Temporary files a kill leaves beside the trial files (never under a trial's name) are
counted and reported; `inon trials repair` removes them.
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

INON = Path(sys.executable).with_name("inon")
ARRAYS = ("pre_rgb", "post_rgb", "pre_depth", "post_depth")


# Commands whose result is checked whole or not at all ("mixed": an answer or an entry made
# of two writes); and those whose leftovers after the rerun count as a failure ("litter").
_WHOLE_OR_NOTHING = ("train-model", "objects add")
_NO_LITTER = ("train-model", "objects add", "sim run", "ingest bags")


@dataclass
class Outcome:
    command: str
    kills: int = 0  # runs actually killed (a run that finished before its moment is not)
    runs: int = 0  # folders written (a chain of killed runs, then one that finished)
    lost: list[str] = field(default_factory=list)
    corrupt: list[str] = field(default_factory=list)
    duplicated: list[str] = field(default_factory=list)
    mixed: list[str] = field(default_factory=list)
    temporary_files: int = 0
    seconds: float = 0.0

    def line(self) -> str:
        extra = f", {len(self.duplicated)} duplicated" if self.duplicated else ""
        extra += f", {len(self.mixed)} mixed" if self.command in _WHOLE_OR_NOTHING else ""
        litter = f", {self.temporary_files} left behind"
        named = "".join(
            f"; {what}: {', '.join(names[:5])}"
            for what, names in (
                ("lost", self.lost),
                ("corrupt", self.corrupt),
                ("mixed", self.mixed),
            )
            if names
        )
        return (
            f"{self.command}: {self.kills} kills, {len(self.lost)} lost, "
            f"{len(self.corrupt)} corrupt{extra}{litter} [{self.seconds:.0f} s]{named}"
        )


def run_inon(args: Sequence[str], env: dict[str, str] | None = None) -> float:
    """Run `inon ARGS` to the end; its wall time. Raises if it fails."""
    started = time.perf_counter()
    done = subprocess.run([str(INON), *args], capture_output=True, text=True, env=env)
    if done.returncode != 0:
        raise RuntimeError(
            f"inon {' '.join(args)} failed ({done.returncode}): {done.stderr[-800:]}"
        )
    return time.perf_counter() - started


def killed_at_random(args: Sequence[str], env: dict[str, str] | None, moment_s: float) -> bool:
    """Start `inon ARGS` in its own process group and SIGKILL the group after `moment_s`;
    False when it finished before that moment (nothing killed)."""
    process = subprocess.Popen(
        [str(INON), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        env=env,
    )
    try:
        process.wait(timeout=moment_s)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        return True
    return False


def run_with_kills(
    args: Sequence[str],
    out: Path,
    kills: int,
    window_s: float,
    rng: random.Random,
    env: dict[str, str] | None = None,
    place: Callable[[Path], tuple[list[str], dict[str, str] | None]] | None = None,
) -> tuple[int, list[Path]]:
    """Kill `inon ARGS --out FOLDER` `kills` times (SIGKILL to its process group at a moment
    drawn uniformly from [0, window_s)), each rerun resuming the same folder, and let the
    last run finish. A run that finishes before its moment ends that folder's chain and the
    next kill starts a fresh folder. `place(FOLDER)`, when given, says where a run in FOLDER
    writes instead (its extra arguments and environment). Returns the kills and the folders
    (each finished)."""

    def command(folder: Path) -> tuple[list[str], dict[str, str] | None]:
        if place is None:
            return [*args, "--out", str(folder)], env
        extra, its_env = place(folder)
        return [*args, *extra], its_env

    folders = [out.with_name(f"{out.name}-0")]
    killed = attempts = 0
    fresh = True  # the next run starts on an empty folder
    while killed < kills and attempts < 8 * kills:
        attempts += 1
        started = time.perf_counter()
        if killed_at_random(*command(folders[-1]), rng.uniform(0.0, window_s)):
            killed += 1
            fresh = False
        else:  # finished before its moment: this folder is complete; go on in a fresh one
            if fresh:
                # A whole run took this long now: a window measured on a busier machine
                # would draw most moments after the run has ended (no kill at all).
                window_s = min(window_s, time.perf_counter() - started)
            folders.append(out.with_name(f"{out.name}-{len(folders)}"))
            fresh = True
    run_inon(*command(folders[-1]))
    return killed, folders


def compare_datasets(reference: Path, dataset: Path, outcome: Outcome) -> None:
    """Add to `outcome` what `dataset` lost or holds damaged, against `reference`."""
    from inon.trials import TrialDataset

    keys = [row["key"] for row in json.loads((dataset / "index.json").read_text())["trials"]]
    outcome.duplicated += sorted({key for key in keys if keys.count(key) > 1})
    expected, found = TrialDataset.open(reference), TrialDataset.open(dataset)
    outcome.lost += sorted(set(expected.keys()) - set(found.keys()))
    report = found.verify()
    bad = {key for key, _ in report.bad}
    outcome.corrupt += sorted(bad)
    outcome.temporary_files += len(report.temporary)
    for key in sorted(set(expected.keys()) & set(found.keys()) - bad):
        a, b = expected[key], found[key]
        same = all(np.array_equal(getattr(a, n), getattr(b, n), equal_nan=True) for n in ARRAYS)
        if not same or (a.label_in, a.label_on) != (b.label_in, b.label_on):
            outcome.corrupt.append(key)


def _kill_and_compare(
    args: Sequence[str],
    out: Path,
    reference: Path,
    kills: int,
    window_s: float,
    rng: random.Random,
    outcome: Outcome,
) -> None:
    outcome.kills, folders = run_with_kills(args, out, kills, window_s, rng)
    outcome.runs = len(folders)
    for folder in folders:
        compare_datasets(reference, folder, outcome)


def make_bags(folder: Path, count: int, seed: int = 0) -> None:
    """`count` small real ROS 1 bags named GRASPED#TARGET#TRIAL."""
    from inon.ingest.bagwriter import synthetic_frames, write_bag

    folder.mkdir(parents=True, exist_ok=True)
    pairs = [("063-d_marbles", "065-h_cups"), ("062_dice", "024_bowl"), ("065-a_cups", "025_mug")]
    for number in range(count):
        grasped, target = pairs[number % len(pairs)]
        frames = list(synthetic_frames(3, height=48, width=64, seed=seed + number))
        write_bag(folder / f"{grasped}#{target}#{number}.bag", frames)


def inject_ingest(work: Path, kills: int, bags: int, rng: random.Random) -> Outcome:
    outcome = Outcome("ingest bags")
    started = time.perf_counter()
    make_bags(work / "bags", bags)
    common = ["ingest", "bags", str(work / "bags"), "--workers", "2"]
    window = run_inon([*common, "--out", str(work / "ingest-reference")])
    _kill_and_compare(
        common, work / "ingest", work / "ingest-reference", kills, window, rng, outcome
    )
    outcome.seconds = time.perf_counter() - started
    return outcome


def inject_sim(work: Path, kills: int, trials: int, rng: random.Random) -> Outcome:
    outcome = Outcome("sim run")
    started = time.perf_counter()
    pairs = work / "pairs.csv"
    pairs.write_text("063-d_marbles,065-h_cups\n062_dice,002_master_chef_can\n")
    common = ["sim", "run", "--pairs", str(pairs), "--trials", str(trials), "--workers", "2"]
    window = run_inon([*common, "--out", str(work / "sim-reference")])
    _kill_and_compare(common, work / "sim", work / "sim-reference", kills, window, rng, outcome)
    outcome.seconds = time.perf_counter() - started
    return outcome


def make_photos(folder: Path, count: int, side: int, seed: int = 0) -> list[Path]:
    """`count` noise photos of `side` x 3/4 `side` pixels (PNG: about 2.3 bytes a pixel)."""
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    photos = []
    for number in range(count):
        pixels = rng.integers(0, 256, (side * 3 // 4, side, 3), dtype=np.uint8)
        photos.append(folder / f"photo{number}.png")
        Image.fromarray(pixels).save(photos[-1])
    return photos


def registry_litter(registry: Path) -> list[str]:
    """What a writer of the registry leaves only when killed: its staging and trash folders
    (`.new-*`, `.old-*`, `.removed-*`) and temporary files (`.*.tmp`)."""
    found = [p for p in registry.rglob(".*") if p.name != ".lock"]
    return sorted(str(p.relative_to(registry)) for p in found if not p.parent.name.startswith("."))


def check_entry(registry: Path, name: str, photos: Sequence[Path], outcome: Outcome) -> None:
    """Add `name` to `outcome.lost` when the registry lacks it, to `outcome.mixed` when its
    entry is not whole (unreadable, or its photos not the given ones byte for byte)."""
    from inon.objects import ObjectRegistry, RegistryError

    try:
        entry = ObjectRegistry.open(registry).get(name)
    except RegistryError as error:
        (outcome.lost if "no registered object" in error.reason else outcome.mixed).append(name)
        return
    try:
        same = [p.read_bytes() for p in entry.photos] == [p.read_bytes() for p in photos]
    except OSError:
        same = False
    if not same or entry.descriptions != ("small red block",):
        outcome.mixed.append(name)


def inject_objects(
    work: Path, kills: int, mirror: Path, rng: random.Random, *, photo_side: int = 1200
) -> Outcome:
    """Kill -9 `inon objects add` (3 noise photos of `photo_side` pixels, --no-embed) at a
    moment drawn from an uninterrupted add's time (until `kills` kills), then run the same
    add again: the object must be registered whole once (the rerun adds it, or says it is
    already registered), never half (an entry without its photos), and no staging folder or
    temporary file may stay behind. Each kill registers a new name into one registry."""
    outcome = Outcome("objects add")
    started = time.perf_counter()
    photos = make_photos(work / "photos", 3, photo_side)
    registry = work / "registry"

    def add(name: str) -> list[str]:
        return ["objects", "add", name, *[a for p in photos for a in ("--photo", str(p))]] + [
            "--describe",
            "small red block",
            "--no-embed",
            "--registry",
            str(registry),
            "--root",
            str(mirror),
        ]

    window = run_inon(add("reference"))
    number = 0
    while outcome.kills < kills and number < 8 * kills:
        name = f"object{number}"
        number += 1
        began = time.perf_counter()
        if killed_at_random(add(name), None, rng.uniform(0.0, window)):
            outcome.kills += 1
        else:  # the add finished first: as in run_with_kills, the window is a whole add now
            window = min(window, time.perf_counter() - began)
        done = subprocess.run([str(INON), *add(name)], capture_output=True, text=True)
        if done.returncode != 0 and "already registered" not in done.stderr:
            raise RuntimeError(f"the rerun of objects add {name} failed: {done.stderr[-800:]}")
        check_entry(registry, name, photos, outcome)
        outcome.runs += 1
    litter = registry_litter(registry)
    outcome.temporary_files = len(litter)
    outcome.seconds = time.perf_counter() - started
    return outcome


# What may differ between two runs of reproduce that did the same work: wall times, when
# and where it ran, and the hashes of files that hold wall times (the report's sources).
_RUN_KEYS = ("seconds", "environment", "generated", "duration_s", "started", "created", "sha256")
# Result files that print wall times and dates in their text; report.json holds their content.
_TIMED_FILES = ("reproduce.json", "report.md", "report.html")


def _numbers(value: object, folder: str) -> object:
    """A result document without what may differ run to run (`_RUN_KEYS`), its own folder's
    path written as RESULTS."""
    if isinstance(value, dict):
        return {k: _numbers(v, folder) for k, v in value.items() if k not in _RUN_KEYS}
    if isinstance(value, list):
        return [_numbers(v, folder) for v in value]
    if isinstance(value, str):
        return value.replace(folder, "RESULTS")
    return value


def compare_results(reference: Path, results: Path, outcome: Outcome) -> None:
    """Add to `outcome` the result files of `reference` that `results` lacks or holds with
    other contents: JSON by its numbers (`_numbers`), every other file (tables, figures,
    model and pretraining weights) byte for byte; and the temporary files left beside them."""
    for file in sorted(p for p in reference.rglob("*") if p.is_file()):
        name = str(file.relative_to(reference))
        other = results / name
        if file.name in _TIMED_FILES:
            continue
        if not other.is_file():
            outcome.lost.append(name)
            continue
        if file.suffix == ".json":
            try:
                mine = _numbers(json.loads(other.read_text()), str(results))
                same = _numbers(json.loads(file.read_text()), str(reference)) == mine
            except ValueError:  # not JSON: damaged
                same = False
        else:
            same = file.read_bytes() == other.read_bytes()
        if not same:
            outcome.corrupt.append(name)
    outcome.temporary_files += sum(1 for p in results.rglob(".*.tmp"))


def tiny_trials(work: Path) -> Path:
    """A small real trial set for reproduce --trials: one simulated trial of six IN Robot
    Pairs of each fold (`inon sim run`; about 6 s of CPU)."""
    from inon.data import load_robot_pairs

    robot = load_robot_pairs()
    pairs = [p for fold in ("train", "dev", "test") for p in robot.get(fold, "in")[:6]]
    csv = work / "reproduce-pairs.csv"
    csv.write_text("".join(f"{p.grasped},{p.target}\n" for p in pairs))
    trials = work / "reproduce-trials"
    run_inon(
        ["sim", "run", "--pairs", str(csv), "--trials", "1", "--workers", "2"]
        + ["--out", str(trials)]
    )
    return trials


def inject_reproduce(
    work: Path,
    kills: int,
    mirror: Path,
    rng: random.Random,
    *,
    trials: Path | None = None,
    cache: Path | None = None,
    warm: bool = True,
) -> Outcome:
    """Kill -9 `inon reproduce` on a tiny config: your trials (`trials`, else `tiny_trials`),
    1 seed, 1 epoch, no physics prior, no learning curve, 1 worker: every stage from the data
    to the report in one or two minutes. With `cache`, every run shares that INON_CACHE (the
    data and the object encodings made once, before the reference run); without, each chain
    of runs has its own, fetched from `mirror` and encoded by its first run (slower: the kills
    then land in the fetch and the encoding too). Every result file of the finished runs is
    compared with an uninterrupted reference (`compare_results`). `warm=False`: `cache`
    holds the data and the encodings already (no warm-up run)."""
    outcome = Outcome("reproduce")
    started = time.perf_counter()
    trials = trials or tiny_trials(work)
    common = ["reproduce", "--trials", str(trials), "--seeds", "1", "--epochs", "1"]
    common += ["--prior-drops", "0", "--no-learning-curve", "--workers", "1"]
    common += ["--mirror", str(mirror)]

    def place(folder: Path) -> tuple[list[str], dict[str, str]]:
        home = cache if cache is not None else folder / "cache"
        return ["--out", str(folder / "results")], {**os.environ, "INON_CACHE": str(home)}

    def whole(folder: Path) -> tuple[list[str], dict[str, str]]:
        extra, env = place(folder)
        return [*common, *extra], env

    if cache is not None and warm:  # the data and the encodings, before anything is timed
        run_inon(*whole(work / "reproduce-warm"))
    reference = work / "reproduce-reference"
    window = run_inon(*whole(reference))
    outcome.kills, folders = run_with_kills(
        common, work / "reproduce", kills, window, rng, place=place
    )
    outcome.runs = len(folders)
    for folder in folders:
        compare_results(reference / "results", folder / "results", outcome)
    outcome.seconds = time.perf_counter() - started
    return outcome


def _predict_answer(model: Path, scans: dict[str, str], mirror: Path) -> dict[str, object]:
    """`inon predict`'s answer for one trial's scans, or {"refused": its error line}."""
    command = [str(INON), "predict", "--model", str(model), "--root", str(mirror)]
    command += ["--grasped", scans["grasped"], "--target", scans["target"]]
    for which in ("pre", "post"):
        command += [
            f"--{which}",
            scans[f"{which}_color"],
            f"--{which}",
            scans[f"{which}_depth"],
        ]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        return {"refused": done.stderr.strip()[-300:]}
    answer: dict[str, object] = json.loads(done.stdout)
    return answer


def _scan_files(trials: Path, work: Path) -> dict[str, str]:
    """One trial of `trials` as the files `inon predict` reads (PNG colour, .npy depth)."""
    from PIL import Image

    from inon.trials import TrialDataset

    dataset = TrialDataset.open(trials)
    trial = dataset[dataset.keys()[0]]
    files = {"grasped": trial.grasped, "target": trial.target}
    for which in ("pre", "post"):
        color, depth = work / f"{which}.png", work / f"{which}.npy"
        Image.fromarray(getattr(trial, f"{which}_rgb")).save(color)
        np.save(depth, getattr(trial, f"{which}_depth"))
        files |= {f"{which}_color": str(color), f"{which}_depth": str(depth)}
    return files


def killed_while_writing(args: Sequence[str], folder: Path, parts: int) -> bool:
    """Start `inon ARGS`, SIGKILL it once the folder it writes beside `folder` holds `parts`
    entries; False when it finished first."""
    process = subprocess.Popen(
        [str(INON), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    while process.poll() is None:
        for staging in folder.parent.glob(f".{folder.name}.new-*"):
            try:
                entries = sum(1 for _ in staging.iterdir())
            except FileNotFoundError:
                continue
            if entries >= parts:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
                return True
        time.sleep(0.0005)
    return False


def inject_train_model(work: Path, kills: int, mirror: Path, rng: random.Random) -> Outcome:
    """Kill -9 `inon experiment train-model` retraining one folder (M_ego, 2 epochs, on
    `tiny_trials`), each run with the other of two seeds; after each kill compare `inon
    predict`'s answer with the two models' (exactly, the model's id included); after the last
    kill, rerun and count what is left beside the folder."""
    from inon.modelfolder import leftovers

    outcome = Outcome("train-model")
    started = time.perf_counter()
    trials = (
        tiny_trials(work) if not (work / "reproduce-trials").is_dir() else work / "reproduce-trials"
    )
    scans = _scan_files(trials, work)
    common = ["experiment", "train-model", "--trials", str(trials), "--row", "Ego"]
    common += ["--epochs", "2", "--root", str(mirror)]
    folder = work / "train-model" / "model"
    folder.parent.mkdir(parents=True, exist_ok=True)
    references = {}
    window = 0.0
    for seed in (1, 2):
        reference = work / "train-model" / f"reference-{seed}"
        window = max(window, run_inon([*common, "--seed", str(seed), "--model", str(reference)]))
        references[seed] = _predict_answer(reference, scans, mirror)
    assert references[1] != references[2], "the two seeds' models answer alike"
    run_inon([*common, "--seed", "1", "--model", str(folder)])
    current = 1
    attempts = 0
    while outcome.kills < kills and attempts < 4 * kills:
        attempts += 1
        other = 3 - current
        args = [*common, "--seed", str(other), "--model", str(folder)]
        if outcome.kills % 2 == 0:
            killed = killed_at_random(args, None, rng.uniform(0.0, window))
        else:  # while it writes: after a drawn number of parts (8 at most), or its manifest
            killed = killed_while_writing(args, folder, rng.randint(0, 8))
        outcome.runs += 1
        if not killed:
            current = other  # it finished: the folder holds the other model now
        else:
            outcome.kills += 1
        answer = _predict_answer(folder, scans, mirror)
        if "refused" in answer:
            outcome.lost.append(f"kill {outcome.kills}: {answer['refused']}")
        elif answer not in (references[1], references[2]):
            outcome.mixed.append(f"kill {outcome.kills}: p_in {answer.get('p_in')}")
    other = 3 - current
    run_inon([*common, "--seed", str(other), "--model", str(folder)])
    if _predict_answer(folder, scans, mirror) != references[other]:
        outcome.corrupt.append("the rerun's model")
    outcome.temporary_files = len(leftovers(folder)) + sum(
        1 for p in folder.parent.rglob("*") if p.name.endswith(".tmp")
    )
    outcome.seconds = time.perf_counter() - started
    return outcome


class _Load:
    """Clients posting one body to a service until stopped or cut off: the ids they were
    given as kept, the answers given without being kept, the requests cut off."""

    def __init__(self, url: str, body: bytes, content_type: str) -> None:
        import threading

        self.url, self.body, self.content_type = url, body, content_type
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.kept: list[str] = []
        self.unkept: list[str] = []
        self.failures = 0

    def client(self) -> None:
        from inon.client import InonClient

        with InonClient(self.url, timeout=30) as client:
            while not self.stop.is_set():
                try:
                    status, data = client.predict_multipart(self.body, self.content_type)
                except (OSError, http.client.HTTPException):  # killed with it in flight
                    with self.lock:
                        self.failures += 1
                    return
                if status == 200:
                    kept = json.loads(data).get("kept")
                    with self.lock:
                        if kept:
                            self.kept.append(kept)
                        else:
                            self.unkept.append("an answer given without being kept")


def inject_kept(
    work: Path,
    kills: int,
    rng: random.Random,
    *,
    model: Path | None = None,
    root: Path | None = None,
    clients: int = 8,
    window_s: float = 2.0,
    workers: int = 1,
) -> Outcome:
    """Kill -9 a loaded `inon serve --keep` `kills` times (see the module doc). `model`: the
    folder served (default: a fresh M_ego+obj, as bench_serve.py makes)."""
    import threading

    sys.path.insert(0, str(Path(__file__).parent))
    from bench_serve import fresh_model, request_body, scans
    from inon.client import InonClient

    outcome = Outcome("serve (kept answers)")
    started = time.perf_counter()
    model = model or fresh_model(work, root)
    keep = work / "kept-store"
    body, content_type = request_body(*scans("64x48"))
    answered: list[str] = []  # ids the clients were told were kept
    in_flight = 0
    command = [str(INON), "serve", "--model", str(model), "--port", "0", "--no-samples"]
    command += ["--keep", str(keep), "--workers", str(workers)]
    command += ["--root", str(root)] if root else []
    while outcome.runs < kills:
        log = work / f"serve-{outcome.runs}.log"
        with log.open("w") as errors:
            process = subprocess.Popen(
                command, stdout=subprocess.PIPE, stderr=errors, text=True,
                start_new_session=True,
            )  # fmt: skip
        assert process.stdout is not None
        line = process.stdout.readline()
        if "listening on " not in line:
            process.wait()
            raise RuntimeError(f"inon serve did not start: {log.read_text()[-800:]}")
        url = line.split("listening on ", 1)[1].strip().rstrip("/")
        with InonClient(url, timeout=600) as client:
            client.health()  # the model is loaded
        load = _Load(url, body, content_type)
        threads = [threading.Thread(target=load.client) for _ in range(clients)]
        for thread in threads:
            thread.start()
        time.sleep(rng.uniform(0.2, window_s))
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        load.stop.set()
        for thread in threads:
            thread.join()
        answered += load.kept
        outcome.lost += load.unkept
        in_flight += load.failures
        outcome.runs += 1
        outcome.kills += 1
    verify = subprocess.run(
        [str(INON), "kept", "verify", str(keep)], capture_output=True, text=True
    )
    lines = verify.stdout.splitlines()
    outcome.corrupt += [line for line in lines if line.startswith("problem:")]
    if verify.returncode != 0 and not outcome.corrupt:
        outcome.corrupt.append(f"inon kept verify failed: {verify.stderr.strip()[:200]}")
    outcome.temporary_files = sum(line.startswith("orphan") for line in lines)
    from inon.serve.kept import KeptStore

    with KeptStore(keep, recover=False) as store:
        there = {a.id for a in store.newest(1_000_000)}
    outcome.lost += sorted(set(answered) - there)
    outcome.seconds = time.perf_counter() - started
    print(
        f"serve (kept answers): {len(answered)} answers kept and reported, {in_flight} "
        f"requests in flight at the kills, {outcome.temporary_files} orphan scan file(s); "
        f"inon kept verify: {lines[0] if lines else ''}; {lines[-1] if lines else ''}",
        flush=True,
    )
    return outcome


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=20, help="kills per command")
    parser.add_argument("--bags", type=int, default=60, help="bags for ingest bags")
    parser.add_argument("--sim-trials", type=int, default=15, help="trials per pair (2 pairs)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--photo-side", type=int, default=1200, help="objects add: photo width (pixels)"
    )
    parser.add_argument("--work", type=Path, default=None, help="folder (default: a temp one)")
    parser.add_argument(
        "--mirror", type=Path, default=Path(__file__).parents[2] / "shared" / "ycblanguage"
    )
    parser.add_argument(
        "--fresh-cache",
        action="store_true",
        help="reproduce: each chain of runs with its own empty INON_CACHE (kills in the data "
        "fetch and the encoding too; slower)",
    )
    parser.add_argument(
        "--skip",
        action="append",
        default=[],
        choices=["ingest", "sim", "objects", "reproduce", "train-model", "kept"],
    )
    options = parser.parse_args()
    import tempfile

    rng = random.Random(options.seed)
    with tempfile.TemporaryDirectory(prefix="inon-faults-") as temporary:
        work = options.work or Path(temporary)
        work.mkdir(parents=True, exist_ok=True)
        outcomes = []
        if "ingest" not in options.skip:
            outcomes.append(inject_ingest(work, options.kills, options.bags, rng))
            print(outcomes[-1].line(), flush=True)
        if "sim" not in options.skip:
            outcomes.append(inject_sim(work, options.kills, options.sim_trials, rng))
            print(outcomes[-1].line(), flush=True)
        if "objects" not in options.skip:
            outcomes.append(
                inject_objects(
                    work, options.kills, options.mirror, rng, photo_side=options.photo_side
                )
            )
            print(outcomes[-1].line(), flush=True)
        if "reproduce" not in options.skip:
            cache = None if options.fresh_cache else work / "reproduce-cache"
            outcomes.append(inject_reproduce(work, options.kills, options.mirror, rng, cache=cache))
            print(outcomes[-1].line(), flush=True)
        if "train-model" not in options.skip:
            outcomes.append(inject_train_model(work, options.kills, options.mirror, rng))
            print(outcomes[-1].line(), flush=True)
        if "kept" not in options.skip:
            outcomes.append(inject_kept(work, options.kills, rng, root=options.mirror))
            print(outcomes[-1].line(), flush=True)
    total = sum(o.kills for o in outcomes)
    lost = sum(len(o.lost) for o in outcomes)
    corrupt = sum(len(o.corrupt) + len(o.duplicated) + len(o.mixed) for o in outcomes)
    litter = sum(o.temporary_files for o in outcomes if o.command in _NO_LITTER)
    print(f"total: {total} kills, {lost} lost, {corrupt} corrupt, {litter} left behind")
    sys.exit(1 if lost or corrupt or litter else 0)


if __name__ == "__main__":
    main()
