"""The physical inputs the tests of the rows beyond the paper build: geometry G of every
object, the physics prior P of some Robot Pairs (real simulator drops, one per pair), and the
people's vote shares."""

from __future__ import annotations

from pathlib import Path

from inon.data import RobotPairs
from inon.data.votes import load_vote_shares
from inon.experiments.engine.physical import PhysicalData
from inon.experiments.engine.physics_prior import PriorConfig, physics_prior
from inon.features.geometry import geometry_features
from inon.objects import ObjectTable


def physical_data(
    ycb_root: Path, objects: ObjectTable, pairs: RobotPairs, cache_root: Path
) -> PhysicalData:
    """G of every object (grouped by fold), P of `pairs` (one drop each, cached under
    `cache_root`) and the vote shares."""
    folds = [[i.name for i in objects.in_fold(f)] for f in ("train", "dev", "test")]
    names = [n for fold in folds for n in fold]
    prior = physics_prior(
        [(p.grasped, p.target) for p in pairs.pairs], PriorConfig(drops=1), cache_root=cache_root
    )
    return PhysicalData(geometry_features(names, groups=folds), prior, load_vote_shares(ycb_root))
