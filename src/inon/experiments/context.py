"""What every experiment starts from: the data, the object embeddings, and their provenance."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from inon.data.manifest import load_manifest
from inon.data.objects import FOLDS, ObjectTable, load_objects
from inon.data.pairs import (
    AllPairs,
    HumanJudgement,
    RobotPairs,
    load_all_pairs,
    load_human_judgements,
    load_robot_pairs,
)
from inon.data.votes import load_vote_shares
from inon.experiments.physical import PhysicalData
from inon.features.geometry import geometry_features
from inon.features.objects import (
    EmbeddingCache,
    ObjectEmbeddings,
    encode_objects,
    language_encoder,
    vision_encoder,
)
from inon.features.vision import DEFAULT_CROP
from inon.sim.prior import PhysicsPrior


@dataclass
class ExperimentContext:
    objects: ObjectTable
    all_pairs: AllPairs
    robot_pairs: RobotPairs  # as labelled; `inon.data.readings.read_on` gives other readings
    embeddings: ObjectEmbeddings
    manifest_digest: str
    # Geometry and vote shares (cheap, from prepare); the physics prior once computed
    # (`with_prior`, `inon.sim.prior.physics_prior`).
    physical: PhysicalData = field(default_factory=PhysicalData)
    # Three people's answers per dev/test pair (`inon.experiments.people`).
    judgements: list[HumanJudgement] = field(default_factory=list)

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
) -> ExperimentContext:
    objects = load_objects(root)
    embeddings = encode_objects(
        objects,
        vision_encoder(vision, vision_weights, crop),
        language_encoder(language, glove_file),
        cache=EmbeddingCache(cache_root),
        on_object=on_object,
    )
    folds = [[info.name for info in objects.in_fold(fold)] for fold in FOLDS]
    physical = PhysicalData(
        geometry=geometry_features(embeddings.names, groups=folds),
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
    )
