"""`inon reproduce`: the paper's tables from one command, resumable.

Stages, in order, each skipped when its output is already there for the same settings:
data (verify, else fetch), object encodings (cached by inon.features), Table A1 (All Pairs,
which also saves the pretraining), Table A2 without egocentric input, then (when a trial
dataset is available: --trials, or the simulator's default set) the egocentric tables, and
the report.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from inon.data.cache import default_data_root
from inon.data.errors import DataError
from inon.data.fetch import fetch, verify
from inon.experiments.context import ExperimentContext, prepare
from inon.experiments.objectdata import TrainConfig
from inon.experiments.objectdata_jobs import (
    pretrained_ready,
    run_allpairs_table,
    run_robot_no_ego_table,
)
from inon.experiments.results import write_results

Say = Callable[[str], None]


@dataclass(frozen=True)
class ReproduceConfig:
    out: Path = Path("results")
    quick: bool = False
    trials: Path | None = None  # a user's own trial dataset instead of the simulated one
    mirror: Path | None = None
    workers: int = 2
    seeds: int | None = None  # default: 10, or 2 with --quick
    epochs: int | None = None  # default: 30, or 10 with --quick

    def train_config(self) -> TrainConfig:
        seeds = self.seeds or (2 if self.quick else 10)
        epochs = self.epochs or (10 if self.quick else 30)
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
) -> StageLog:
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
    timed("encode", lambda: context.append(prepare(root, on_object=on_object)))
    ctx = context[0]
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
            records = run_allpairs_table(ctx, train, pretrained, config.workers, on_row)
            meta = base_meta | {"stage_key": key, "seconds": time.perf_counter() - start}
            write_results(out, "allpairs", records, meta, "Table A1 — object data on All Pairs")

        timed("allpairs", allpairs)

    key = _stage_key("robotpairs_no_ego", base_meta)
    if _finished(out / "robotpairs_no_ego.json", key):
        log.skipped.append("robotpairs_no_ego")
        say("Table A2 without egocentric input: already done")
    else:

        def robot_no_ego() -> None:
            say("Table A2 without egocentric input (Robot Pairs, robot labels)")
            start = time.perf_counter()
            records = run_robot_no_ego_table(ctx, train, pretrained, config.workers, on_row)
            meta = base_meta | {"stage_key": key, "seconds": time.perf_counter() - start}
            write_results(
                out,
                "robotpairs_no_ego",
                records,
                meta,
                "Table A2 (no egocentric input) — Robot Pairs, robot labels",
            )

        timed("robotpairs_no_ego", robot_no_ego)
    from inon._io import write_json

    write_json(
        out / "reproduce.json", {"config": asdict(config) | {"out": str(out)}, "log": asdict(log)}
    )
    return log
