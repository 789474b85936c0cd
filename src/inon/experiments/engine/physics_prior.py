"""The physics prior (P): per pair, the share of simulated drops that end IN and ON.

Physics only (no rendering): each drop is the simulator's drop trial (`inon.sim.scene`, loaded
only when drops are simulated), seeded from the run seed and the trial's identity, so a pair's
prior does not depend on the other pairs, on the number of workers or on how often a run was
resumed. Priors are cached under the inon cache, in a file named after everything that shapes
a drop (settings, catalog, seed) and the drops per pair (All Pairs and Robot Pairs: a 3-drop
run caches apart from the default 1-drop run); a run computes only the pairs the cache lacks,
and saves as it goes.

Pairs naming registered objects (`inon objects add ... --shape`) are dropped with the same
settings, their objects' catalog entries written as a catalog file named by its content
(`registered_catalog`). They, and the pairs of a user's folds, are cached apart (scope
"yours"), under a key that holds the entries they use: the paper's pairs keep their cache
(a user's run adds no drops to it) and a changed entry never reuses a stale prior.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from inon import __version__
from inon._io import write_json
from inon.data.cache import cache_dir
from inon.objects.catalog import builtin_catalog_path
from inon.sim.errors import SimError
from inon.sim.settings import DropSettings, prior_settings

if TYPE_CHECKING:
    from inon.parallel import ExecutorConfig

Pair = tuple[str, str]
PRIOR_FORMAT = "inon-physics-prior"
PRIOR_DIM = 2  # share IN, share ON


@dataclass(frozen=True)
class PriorConfig:
    """What shapes the prior: drops per pair (more for the Robot Pairs, whose tables are
    small and whose prior is read as an answer), the run seed, the drop settings."""

    drops: int = 1
    robot_drops: int = 3
    seed: int = 0
    settings: DropSettings = field(default_factory=lambda: prior_settings())
    catalog_files: tuple[str, ...] = ()
    # "" for the paper's pairs; "yours" for the pairs of a user's folds or naming registered
    # objects, cached apart (so a user's run never adds drops to the paper's pairs' cache,
    # which a later run on the paper's data would read). Keyed only when set.
    scope: str = ""

    def __post_init__(self) -> None:
        if self.drops < 1 or self.robot_drops < 1:
            raise SimError(
                f"the prior needs at least 1 drop per pair, got {self.drops} / {self.robot_drops}"
            )

    def key(self) -> str:
        """A digest of everything that shapes a drop (a changed simulator gets a new cache)
        and of the drops per pair: a run with more drops (`--prior-drops 3`) caches apart, so
        a default run never reads its counts (a pair's share depends on its drops)."""

        catalogs = [builtin_catalog_path().read_text(encoding="utf-8")]
        catalogs += [Path(p).read_text(encoding="utf-8") for p in self.catalog_files]
        parts: list[object] = [self.settings.key_text(), self.seed, catalogs, __version__]
        parts.append({"drops": self.drops, "robot_drops": self.robot_drops})
        text = json.dumps(parts + ([self.scope] if self.scope else []), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def as_dict(self) -> dict[str, object]:
        return {
            "drops": self.drops,
            "robot_drops": self.robot_drops,
            "seed": self.seed,
            "time_step_s": self.settings.time_step_s,
            "settings": self.settings.key_text(),
            # Every drop setting by name (the release height, placement error, container
            # mass scale, friction, ...): a cache file says what physics made it.
            "drop_settings": asdict(self.settings),
            "catalog_files": list(self.catalog_files),
            "key": self.key(),
        } | ({"scope": self.scope} if self.scope else {})


@dataclass(frozen=True)
class PhysicsPrior:
    """Per pair: (drops ending IN, drops ending ON, drops). `yours`: the config of the pairs
    cached apart (naming registered objects, or of a user's folds: `config` with the
    registered objects' catalog file and scope "yours"), when there are any."""

    counts: dict[Pair, tuple[int, int, int]]
    config: PriorConfig
    yours: PriorConfig | None = None

    def shares(self, grasped: str, target: str) -> tuple[float, float]:
        found = self.counts.get((grasped, target))
        if found is None:
            raise SimError(f"no physics prior for {grasped} -> {target} (not simulated)")
        yes_in, yes_on, drops = found
        return yes_in / drops, yes_on / drops

    def features(self, grasped: Sequence[str], target: Sequence[str]) -> np.ndarray:
        """(N, 2) float32: the share of drops ending IN and ON, per pair."""
        rows = [self.shares(g, t) for g, t in zip(grasped, target, strict=True)]
        return np.array(rows, dtype=np.float32).reshape(len(rows), PRIOR_DIM)


def prior_path(config: PriorConfig, root: Path | None = None) -> Path:
    return (root or cache_dir() / "prior") / f"physics-prior-{config.key()}.json"


def _read(path: Path, config: PriorConfig) -> dict[Pair, tuple[int, int, int]]:
    if not path.exists():
        return {}
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
        if document.get("format") != PRIOR_FORMAT or document.get("key") != config.key():
            raise SimError("not a physics prior of these settings", path)
        recorded = document.get("config", {}).get("drop_settings")
        wanted = asdict(config.settings)
        if recorded is not None and recorded != wanted:
            differ = sorted(
                k for k in set(recorded) | set(wanted) if recorded.get(k) != wanted.get(k)
            )
            raise SimError(
                f"the physics prior was made with other drop settings ({', '.join(differ)}); "
                "it must not be mixed with these: delete it to recompute",
                path,
            )
        return {
            (str(row[0]), str(row[1])): (int(row[2]), int(row[3]), int(row[4]))
            for row in document["pairs"]
        }
    except (OSError, ValueError, KeyError, TypeError, IndexError) as error:
        raise SimError(
            f"unreadable physics prior ({error}); delete it to recompute", path
        ) from None


def _write(path: Path, config: PriorConfig, counts: dict[Pair, tuple[int, int, int]]) -> None:
    write_json(
        path,
        {
            "format": PRIOR_FORMAT,
            "key": config.key(),
            "config": config.as_dict(),
            "pairs": [[g, t, *counts[(g, t)]] for g, t in sorted(counts)],
        },
    )


def registered_catalog(entries: Iterable[Mapping[str, Any]], root: Path | None = None) -> Path:
    """`entries` (catalog entries, e.g. `ObjectRegistry.catalog_entries`) as a catalog file
    under the prior cache, named by its content: the same entries give the same file, and a
    prior config naming it keys on them (`PriorConfig.key` reads its catalog files)."""
    objects = sorted((dict(entry) for entry in entries), key=lambda entry: str(entry["name"]))
    document = {"format": "inon-sim-catalog", "version": 1, "objects": objects}
    text = json.dumps(document, sort_keys=True)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = (root or cache_dir() / "prior") / f"registered-catalog-{digest}.json"
    write_json(path, document)  # atomic; the same entries write the same text
    return path


@dataclass
class _Plan:
    """One cache file's pairs: what is cached and what must be simulated (drops per pair)."""

    config: PriorConfig
    path: Path
    wanted: dict[Pair, int]
    counts: dict[Pair, tuple[int, int, int]]

    @property
    def todo(self) -> list[Pair]:
        return [p for p, drops in self.wanted.items() if self.counts.get(p, (0, 0, 0))[2] < drops]


def physics_prior(
    pairs: Iterable[Pair],
    config: PriorConfig | None = None,
    *,
    robot_pairs: Iterable[Pair] = (),
    registered: Mapping[str, Mapping[str, Any]] | None = None,
    apart: Iterable[Pair] = (),
    workers: int = 1,
    executor: ExecutorConfig | None = None,
    cache_root: Path | None = None,
    chunk: int = 400,
    progress: Callable[[int], None] | None = None,
    on_total: Callable[[int], None] | None = None,
) -> PhysicsPrior:
    """The prior of every pair (`config.drops` drops each; `config.robot_drops` for
    `robot_pairs`), simulating (physics only, where `executor` says: default `workers` local
    processes; `inon.parallel`) what the cache lacks,
    `chunk` pairs at a time, each chunk saved before the next (resumable). A pair's drops are
    its trials 0, 1, ...: a cached pair with fewer drops than wanted is simulated again.

    `registered`: catalog entries by name of objects outside the built-in catalog. The pairs
    naming them, and those in `apart` (a user's folds' pairs), are dropped with the same
    settings and the entries they use as a catalog file (`registered_catalog`), cached apart
    (`PriorConfig.scope`) under a key that holds those entries (the prior's `yours`)."""
    config = config or PriorConfig()
    wanted = {pair: config.drops for pair in pairs}
    for pair in robot_pairs:
        wanted[pair] = max(wanted.get(pair, 0), config.robot_drops)
    extra, yours = registered or {}, set(apart)
    theirs = {p: d for p, d in wanted.items() if p in yours or p[0] in extra or p[1] in extra}
    ours = {p: d for p, d in wanted.items() if p not in theirs}
    plans = [_plan(config, ours, cache_root)]
    other: PriorConfig | None = None
    if theirs:
        used = sorted({name for pair in theirs for name in pair if name in extra})
        files = config.catalog_files
        if used:
            files += (str(registered_catalog((extra[name] for name in used), cache_root)),)
        other = replace(config, catalog_files=files, scope="yours")
        plans.append(_plan(other, theirs, cache_root))
    if on_total is not None:
        on_total(sum(plan.wanted[pair] for plan in plans for pair in plan.todo))
    counts: dict[Pair, tuple[int, int, int]] = {}
    for plan in plans:
        _simulate(plan, workers, executor, chunk, progress)
        counts |= {pair: plan.counts[pair] for pair in plan.wanted}
    return PhysicsPrior({pair: counts[pair] for pair in wanted}, config, other)


def _plan(config: PriorConfig, wanted: dict[Pair, int], cache_root: Path | None) -> _Plan:
    path = prior_path(config, cache_root)
    return _Plan(config, path, wanted, _read(path, config) if wanted else {})


def _simulate(
    plan: _Plan,
    workers: int,
    executor: ExecutorConfig | None,
    chunk: int,
    progress: Callable[[int], None] | None,
) -> None:
    """Simulate the plan's missing pairs into its counts, saving after each chunk."""
    # pybullet loads only when drops are simulated (a cached prior needs none).
    from inon.sim.runner import SimConfig, simulate_outcomes

    todo = plan.todo
    for drops in sorted({plan.wanted[pair] for pair in todo}):
        group = [pair for pair in todo if plan.wanted[pair] == drops]
        sim = SimConfig(
            trials=drops,
            seed=plan.config.seed,
            render=False,
            settings=plan.config.settings,
            catalog_files=plan.config.catalog_files,
        )
        for start in range(0, len(group), chunk):
            block = group[start : start + chunk]
            outcomes = simulate_outcomes(
                block, sim, workers=workers, progress=progress, executor=executor
            )
            for pair, found in outcomes.items():
                plan.counts[pair] = (
                    sum(o.label_in for o in found),
                    sum(o.label_on for o in found),
                    len(found),
                )
            _write(plan.path, plan.config, plan.counts)


def with_settings(config: PriorConfig, **changes: Any) -> PriorConfig:
    """The config with drop settings changed (e.g. placement error), for settings sweeps."""
    return replace(config, settings=replace(config.settings, **changes))
