"""The paper's object-data model.

Per modality, the difference of the two objects' embeddings (O_G minus O_T) goes through
Linear(d->64), ReLU, Dropout(0.3), Linear(64->64); the two 64-d outputs are multiplied
element-wise. A classifier adds Linear(64->2). An ablated modality is fed zeros at train and
test time (the architecture does not change), which the training data takes care of.
"""

from __future__ import annotations

import torch
from torch import nn


def _projection(in_dim: int, hidden: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(in_dim, hidden), nn.ReLU(), nn.Dropout(dropout), nn.Linear(hidden, hidden)
    )


class ObjectPairEncoder(nn.Module):
    """(vision_delta, language_delta) -> (N, hidden): the product of the two projections."""

    def __init__(self, vision_dim: int, language_dim: int, hidden: int = 64, dropout: float = 0.3):
        super().__init__()
        if vision_dim <= 0 or language_dim <= 0 or hidden <= 0:
            raise ValueError("vision_dim, language_dim and hidden must be positive")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout}")
        self.vision_dim, self.language_dim, self.out_dim = vision_dim, language_dim, hidden
        self.vision = _projection(vision_dim, hidden, dropout)
        self.language = _projection(language_dim, hidden, dropout)

    def forward(self, vision_delta: torch.Tensor, language_delta: torch.Tensor) -> torch.Tensor:
        return self.vision(vision_delta) * self.language(language_delta)


class ObjectDataClassifier(nn.Module):
    """M_obj: object data alone -> logits over (no, yes)."""

    def __init__(self, vision_dim: int, language_dim: int, hidden: int = 64, dropout: float = 0.3):
        super().__init__()
        self.encoder = ObjectPairEncoder(vision_dim, language_dim, hidden, dropout)
        self.head = nn.Linear(hidden, 2)

    def forward(self, vision_delta: torch.Tensor, language_delta: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(vision_delta, language_delta))
