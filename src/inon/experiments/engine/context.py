"""What every experiment starts from: the data, the object embeddings, and their provenance."""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from inon.choices import FOLDS
from inon.data.manifest import load_manifest
from inon.data.objects import load_objects
from inon.data.pairs import (
    AllPairs,
    HumanJudgement,
    RobotPairs,
    load_all_pairs,
    load_human_judgements,
    load_robot_pairs,
)
from inon.data.votes import load_vote_shares
from inon.experiments.engine.physical import PhysicalData
from inon.experiments.engine.physics_prior import PhysicsPrior, PriorConfig, physics_prior
from inon.features.geometry import geometry_features
from inon.features.objects import (
    EmbeddingCache,
    ObjectEmbeddings,
    encode_objects,
    language_encoder,
    vision_encoder,
)
from inon.features.vision import DEFAULT_CROP
from inon.objects import ObjectInfo, ObjectRegistry, ObjectTable
from inon.objects.catalog import load_catalog
from inon.parallel import ExecutorConfig
from inon.sim.errors import no_geometry
from inon.trials import TrialDataset
from inon.trials.folds import read_folds, robot_pairs_from_folds


@dataclass
class ExperimentContext:
    objects: ObjectTable
    all_pairs: AllPairs
    robot_pairs: RobotPairs  # as labelled; `inon.data.readings.read_on` gives other readings
    embeddings: ObjectEmbeddings
    manifest_digest: str
    # Geometry and vote shares (cheap, from prepare); the physics prior once computed
    # (`with_prior`, `inon.experiments.engine.physics_prior.physics_prior`).
    physical: PhysicalData = field(default_factory=PhysicalData)
    # Three people's answers per dev/test pair (`inon.experiments.tables.people`).
    judgements: list[HumanJudgement] = field(default_factory=list)

    # Set by `with_folds`: the user's folds file, whose pairs replace the paper's Robot Pairs.
    folds: dict[str, str] | None = None
    # Whether Tables A1 and A2 train the learned rows on geometry, the prior or soft votes
    # (G, L+V+G, ... soft). The rows that need no training ("physics, no training", "G+P
    # linear", "people") come with the data either way. `inon reproduce` leaves the learned
    # ones to --full (they more than double Table A1's time).
    physical_rows: bool = True
    # The registered objects with geometry as simulator catalog entries, by name (from the
    # registry when prepared): the physics prior drops them (`ensure_prior`).
    catalog_entries: dict[str, dict[str, object]] = field(default_factory=dict)

    def metadata(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "data_manifest_sha256": self.manifest_digest,
            "encoders": self.embeddings.encoders,
            "out_of_vocabulary": self.embeddings.out_of_vocabulary,
        }
        if self.physical.geometry is not None:
            out["geometry"] = self.physical.geometry.digest
        if self.physical.prior is not None:
            out["physics_prior"] = self.physical.prior.config.as_dict()
            if self.physical.prior.yours is not None:
                out["physics_prior_yours"] = self.physical.prior.yours.as_dict()
        registered = [o.name for o in self.objects if not o.fold]
        if registered:
            out["registered_objects"] = registered
        if self.folds is not None:
            out["folds"] = self.folds
        if not self.physical_rows:
            out["physical_rows"] = False  # absent when True: earlier results keep their keys
        return out

    def with_prior(self, prior: PhysicsPrior) -> ExperimentContext:
        return replace(self, physical=replace(self.physical, prior=prior))

    def table_pairs(self) -> list[tuple[str, str]]:
        """Every pair a table uses: All Pairs of both relations (which hold the Robot Pairs:
        those are pairs of one fold too) and the Robot Pairs, in a fixed order."""
        pairs = [
            (p.grasped, p.target)
            for fold in self.all_pairs.pairs.values()
            for relation in fold.values()
            for p in relation
        ]
        pairs += [(p.grasped, p.target) for p in self.robot_pairs.pairs]
        return list(dict.fromkeys(pairs))


def with_folds(ctx: ExperimentContext, trials: Path, folds_file: Path) -> ExperimentContext:
    """The context with the user's folds (`inon trials split`) in place of the paper's Robot
    Pairs: each pair of the folds file labelled from its trials in `trials`. Experiments then
    read `robot_pairs` as before (with labels "robot": these pairs already hold the trials')."""

    folds = read_folds(folds_file)
    for name in folds.objects:
        ctx.objects.resolve(name)  # every object of the folds must be known (or registered)
    containers = {o.name: o.is_container for o in ctx.objects}
    pairs = robot_pairs_from_folds(TrialDataset.open(trials), folds, containers)
    digest = hashlib.sha256(Path(folds_file).read_bytes()).hexdigest()
    return replace(ctx, robot_pairs=pairs, folds={"path": str(folds_file), "sha256": digest})


def prepare(
    root: Path | None = None,
    *,
    vision: str = "efficientnet-lite0",
    vision_weights: Path | None = None,
    crop: str = DEFAULT_CROP,
    language: str = "glove-6b-50d",
    glove_file: Path | None = None,
    cache_root: Path | None = None,
    on_object: Callable[[str], None] | None = None,
    registry: ObjectRegistry | None = None,
    on_left_out: Callable[[str], None] | None = None,
) -> ExperimentContext:
    """The paper's data and the embeddings of every object (with a registry: the registered
    objects too, so the user's folds and trials may name them). A registered object the
    language encoder cannot encode (no word of its descriptions has a vector) is left out,
    told to `on_left_out` in one line naming it (default: a warning); a paper object that
    cannot be encoded is an error."""
    paper = load_objects(root)
    objects = paper if registry is None else registry.object_table(paper)
    left_out: list[str] = []

    def leave_out(obj: ObjectInfo, reason: str) -> bool:
        if obj.name in paper:
            return False
        left_out.append(obj.name)
        line = (
            f"{reason}; it is left out (`inon objects remove {obj.name}` and add it again "
            "described in common English words)"
        )
        if on_left_out is not None:
            on_left_out(line)
        else:
            warnings.warn(line, stacklevel=3)
        return True

    embeddings = encode_objects(
        objects,
        vision_encoder(vision, vision_weights, crop),
        language_encoder(language, glove_file),
        cache=EmbeddingCache(cache_root),
        on_object=on_object,
        on_unencodable=leave_out,
    )
    if left_out:
        objects = ObjectTable([o for o in objects if o.name not in left_out], objects.root)
    # Geometry of the paper's objects and of the registered ones with geometry (their catalog
    # entries), standardised over the paper's alone, so the paper's features stay as they are.
    folds = [[info.name for info in paper.in_fold(fold)] for fold in FOLDS]
    extra = None if registry is None else registry.write_sim_catalog()
    shaped = [] if registry is None else [e.name for e in registry if e.geometry is not None]
    physical = PhysicalData(
        geometry=geometry_features(
            (*paper.names, *shaped),
            load_catalog([] if extra is None else [extra]),
            groups=folds,
            standardise_over=paper.names,
        ),
        votes=load_vote_shares(root),
    )
    return ExperimentContext(
        objects,
        load_all_pairs(root),
        load_robot_pairs(root, objects=objects),
        embeddings,
        load_manifest().digest,
        physical,
        load_human_judgements(root, objects=objects),
        catalog_entries={} if registry is None else _catalog_entries(registry),
    )


def _catalog_entries(registry: ObjectRegistry) -> dict[str, dict[str, object]]:
    return {str(entry["name"]): entry for entry in registry.catalog_entries()}


def ensure_prior(
    ctx: ExperimentContext,
    config: PriorConfig | None = None,
    workers: int | ExecutorConfig = 1,
    progress: Callable[[int], None] | None = None,
    on_total: Callable[[int], None] | None = None,
    cache_root: Path | None = None,
) -> ExperimentContext:
    """The context with the physics prior of every pair a table uses (All Pairs and Robot
    Pairs, or the user's folds' pairs once `with_folds` has put them there), from the cache,
    simulating (physics only; `workers` local processes, or where an ExecutorConfig says) the
    pairs it lacks. Registered objects are dropped as their catalog entries; the pairs of a
    user's folds are cached apart from the paper's; a registered object without geometry is
    an error that names it."""

    executor = workers if isinstance(workers, ExecutorConfig) else ExecutorConfig("local", workers)
    pairs = ctx.table_pairs()
    registered = {o.name for o in ctx.objects if not o.fold}
    for name in dict.fromkeys(n for pair in pairs for n in pair):
        if name in registered and name not in ctx.catalog_entries:
            raise no_geometry(name)
    robot_pairs = [(p.grasped, p.target) for p in ctx.robot_pairs.pairs]
    prior = physics_prior(
        pairs,
        config,
        robot_pairs=robot_pairs,
        registered=ctx.catalog_entries,
        # A user's folds' pairs are cached apart: their extra drops never reach the paper's.
        apart=robot_pairs if ctx.folds is not None else (),
        executor=executor,
        cache_root=cache_root,
        progress=progress,
        on_total=on_total,
    )
    return ctx.with_prior(prior)
