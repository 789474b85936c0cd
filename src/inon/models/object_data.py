"""The paper's object-data model.

Per modality, the difference of the two objects' embeddings (O_G minus O_T) goes through
Linear(d->64), ReLU, Dropout(0.3), Linear(64->64); the two 64-d outputs are multiplied
element-wise. A classifier adds Linear(64->2). An ablated modality is fed zeros at train and
test time (the architecture does not change), which the training data takes care of.
"""

from __future__ import annotations

from typing import TypedDict, Unpack

import torch
from torch import nn

from inon.models.inputs import ModelInputs


class EncoderOptions(TypedDict, total=False):
    """`ObjectPairEncoder`'s settings beyond its input widths (their defaults are its own)."""

    hidden: int
    dropout: float
    geometry_dim: int
    prior_dim: int


class PhysicalInputs(TypedDict, total=False):
    """The physical branch's inputs (geometry G, physics prior P), for models that have it."""

    geometry: torch.Tensor | None
    prior: torch.Tensor | None


def _projection(in_dim: int, hidden: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(in_dim, hidden), nn.ReLU(), nn.Dropout(dropout), nn.Linear(hidden, hidden)
    )


class ObjectPairEncoder(nn.Module):
    """(vision_delta, language_delta[, geometry, prior]) -> (N, hidden).

    The paper's encoder is the product of the vision and language projections. With physical
    inputs (geometry G of the pair, `inon.features.geometry`, and the physics prior P,
    `inon.experiments.engine.physics_prior`; `geometry_dim` / `prior_dim` > 0), a third
    projection of their concatenation is added to that product: an encoder without them is the
    paper's exactly.
    """

    def __init__(
        self,
        vision_dim: int,
        language_dim: int,
        hidden: int = 64,
        dropout: float = 0.3,
        geometry_dim: int = 0,
        prior_dim: int = 0,
    ):
        super().__init__()
        if vision_dim <= 0 or language_dim <= 0 or hidden <= 0:
            raise ValueError("vision_dim, language_dim and hidden must be positive")
        if geometry_dim < 0 or prior_dim < 0:
            raise ValueError("geometry_dim and prior_dim must not be negative")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout}")
        self.vision_dim, self.language_dim, self.out_dim = vision_dim, language_dim, hidden
        self.geometry_dim, self.prior_dim = geometry_dim, prior_dim
        self.dropout = dropout
        self.vision = _projection(vision_dim, hidden, dropout)
        self.language = _projection(language_dim, hidden, dropout)
        self.physical: nn.Sequential | None = None
        if geometry_dim + prior_dim > 0:
            self.physical = _projection(geometry_dim + prior_dim, hidden, dropout)

    def physical_input(
        self, geometry: torch.Tensor | None, prior: torch.Tensor | None
    ) -> torch.Tensor:
        return physical_input(self.geometry_dim, self.prior_dim, geometry, prior)

    def forward(
        self,
        vision_delta: torch.Tensor,
        language_delta: torch.Tensor,
        geometry: torch.Tensor | None = None,
        prior: torch.Tensor | None = None,
    ) -> torch.Tensor:
        joint = self.vision(vision_delta) * self.language(language_delta)
        if self.physical is not None:
            joint = joint + self.physical(self.physical_input(geometry, prior))
        return joint


def physical_input(
    geometry_dim: int, prior_dim: int, geometry: torch.Tensor | None, prior: torch.Tensor | None
) -> torch.Tensor:
    """The physical branch's input: geometry then prior, each present when its dim is > 0."""
    parts = []
    for name, dim, value in (("geometry", geometry_dim, geometry), ("prior", prior_dim, prior)):
        if dim == 0:
            continue
        if value is None or value.shape[-1] != dim:
            got = None if value is None else tuple(value.shape)
            raise ValueError(f"this model needs a {name} input of width {dim}, got {got}")
        parts.append(value)
    return parts[0] if len(parts) == 1 else torch.cat(parts, dim=-1)


class ObjectDataClassifier(nn.Module):
    """M_obj: object data alone -> logits over (no, yes)."""

    def __init__(
        self, vision_dim: int, language_dim: int, **options: Unpack[EncoderOptions]
    ) -> None:
        super().__init__()
        self.encoder = ObjectPairEncoder(vision_dim, language_dim, **options)
        self.head = nn.Linear(self.encoder.out_dim, 2)

    def forward(
        self,
        vision_delta: torch.Tensor,
        language_delta: torch.Tensor,
        **physical: Unpack[PhysicalInputs],
    ) -> torch.Tensor:
        return self.head(self.encoder(vision_delta, language_delta, **physical))

    @staticmethod
    def stack(models: list[ObjectDataClassifier]) -> _StackedObjectData:
        """The seed-stacked form of M_obj models (`inon.train.stacked`)."""
        return _StackedObjectData(models)


class _StackedObjectData:
    """Native seed-stacked ObjectDataClassifier: batched matrix products over the seed axis
    (~2.5x faster than the generic vmap stacking, which matters for All Pairs' 2500 pairs)."""

    def __init__(self, models: list[ObjectDataClassifier]) -> None:
        self.n_seeds = len(models)
        self.dropout = models[0].encoder.dropout
        encoder = models[0].encoder
        self.geometry_dim, self.prior_dim = encoder.geometry_dim, encoder.prior_dim
        self._names: list[str] = []
        self._params: dict[str, torch.Tensor] = {}
        for name, _ in models[0].named_parameters():
            stacked = torch.stack([dict(m.named_parameters())[name].detach() for m in models])
            if name.endswith("weight"):
                stacked = stacked.transpose(1, 2).contiguous()  # (S, in, out) for bmm
            else:
                stacked = stacked.unsqueeze(1)  # (S, 1, out) broadcasts over the batch
            self._params[name] = stacked.requires_grad_(True)
            self._names.append(name)

    def named_parameters(self) -> list[tuple[str, torch.Tensor]]:
        return [(n, self._params[n]) for n in self._names]

    def _projection(self, prefix: str, x: torch.Tensor, train: bool) -> torch.Tensor:
        p = self._params
        h = torch.relu(torch.baddbmm(p[f"{prefix}.0.bias"], x, p[f"{prefix}.0.weight"]))
        h = nn.functional.dropout(h, self.dropout, training=train)
        return torch.baddbmm(p[f"{prefix}.3.bias"], h, p[f"{prefix}.3.weight"])

    def _logits(self, inputs: ModelInputs, train: bool) -> torch.Tensor:
        joint = self._projection("encoder.vision", inputs["vision_delta"], train) * (
            self._projection("encoder.language", inputs["language_delta"], train)
        )
        if self.geometry_dim + self.prior_dim > 0:
            physical = physical_input(
                self.geometry_dim, self.prior_dim, inputs.get("geometry"), inputs.get("prior")
            )
            joint = joint + self._projection("encoder.physical", physical, train)
        return torch.baddbmm(self._params["head.bias"], joint, self._params["head.weight"])

    def train_logits(self, inputs: ModelInputs) -> torch.Tensor:
        return self._logits(inputs, True)

    def eval_logits(self, inputs: ModelInputs) -> torch.Tensor:
        expand = {k: v.unsqueeze(0).expand(self.n_seeds, *v.shape) for k, v in inputs.items()}
        return self._logits(expand, False)

    def state_dict_of(self, seed_index: int) -> dict[str, torch.Tensor]:
        out = {}
        for name in self._names:
            value = self._params[name][seed_index].detach()
            out[name] = (
                value.transpose(0, 1).clone() if name.endswith("weight") else value[0].clone()
            )
        return out
