"""Object data beyond the paper's: geometry G, the physics prior P and the crowd's vote shares.

`PhysicalData` is what the object-data rows need besides the embeddings; it is small and
picklable, so worker processes get it with their job.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from inon.data.pairs import LabelledPair
from inon.data.votes import VoteShares
from inon.experiments.engine.physics_prior import PRIOR_DIM, PhysicsPrior
from inon.experiments.engine.spec import Row
from inon.features.geometry import GEOMETRY_DIM, GeometryFeatures
from inon.models.inputs import ModelInputs, model_inputs


class PhysicalDataError(ValueError):
    """A row asks for physical data that was not prepared."""


@dataclass(frozen=True)
class PhysicalData:
    geometry: GeometryFeatures | None = None
    prior: PhysicsPrior | None = None
    votes: VoteShares | None = None

    def has(self, row: Row) -> bool:
        """Whether this holds what `row` needs beyond the embeddings."""
        return (
            (not row.geometry or self.geometry is not None)
            and (not row.prior or self.prior is not None)
            and (not row.soft or self.votes is not None)
        )

    def needed_geometry(self) -> GeometryFeatures:
        """The geometry features, for a caller that checked a row needs them."""
        if self.geometry is None:
            raise PhysicalDataError("geometry features were not prepared")
        return self.geometry

    def needed_prior(self) -> PhysicsPrior:
        """The physics prior, for a caller that checked a row needs it."""
        if self.prior is None:
            raise PhysicalDataError("the physics prior was not prepared")
        return self.prior

    def dims(self, row: Row) -> tuple[int, int]:
        """(geometry_dim, prior_dim) of the row's physical branch (0: not used)."""
        return (GEOMETRY_DIM if row.geometry else 0, PRIOR_DIM if row.prior else 0)

    def inputs(self, row: Row, grasped: Sequence[str], target: Sequence[str]) -> ModelInputs:
        """The row's physical inputs for these pairs: `geometry` and/or `prior`."""
        geometry = prior = None
        if row.geometry:
            if self.geometry is None:
                raise PhysicalDataError(f"row {row.label!r} needs geometry features")
            geometry = self.geometry.pairs(grasped, target)
        if row.prior:
            if self.prior is None:
                raise PhysicalDataError(f"row {row.label!r} needs the physics prior")
            prior = self.prior.features(grasped, target)
        return model_inputs(geometry=geometry, prior=prior)

    def soft_targets(self, pairs: Sequence[LabelledPair], relation: str) -> torch.Tensor:
        """The share of crowd votes saying yes, per All Pairs pair."""
        if self.votes is None:
            raise PhysicalDataError("soft targets need the crowd's vote shares")
        try:
            shares = [self.votes[(relation, p.grasped, p.target)] for p in pairs]
        except KeyError as missing:
            raise PhysicalDataError(f"no crowd votes for {missing}") from None
        return torch.tensor(shares, dtype=torch.float32)
