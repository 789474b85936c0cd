"""Several seeds' copies of one model, trained as one: the seed axis leads every tensor.

`stack_models(models)` returns a `StackedModel`. A model class may provide its own fast
implementation (`Model.stack(models)`, e.g. batched matrix products for the object-data MLP);
any other model is stacked generically with `torch.func.vmap` over `functional_call`.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Protocol

import torch
from torch import nn
from torch.func import functional_call, stack_module_state, vmap

from inon.models.inputs import ModelInputs


class StackedModel(Protocol):
    n_seeds: int

    def named_parameters(self) -> list[tuple[str, torch.Tensor]]:
        """Leaf tensors with a leading seed axis, named as in the single model."""

    def train_logits(self, inputs: ModelInputs) -> torch.Tensor:
        """Training mode (dropout on): inputs (S, B, ...) -> logits (S, B, 2)."""

    def eval_logits(self, inputs: ModelInputs) -> torch.Tensor:
        """Eval mode: inputs (N, ...) shared by all seeds -> logits (S, N, 2)."""

    def state_dict_of(self, seed_index: int) -> dict[str, torch.Tensor]:
        """One seed's weights, loadable into the single model."""


class VmapStack:
    """Generic stacking: any nn.Module whose forward takes keyword tensors."""

    def __init__(self, models: Sequence[nn.Module]) -> None:
        self.n_seeds = len(models)
        params, buffers = stack_module_state(list(models))
        self._params, self._buffers = params, buffers
        self._base = copy.deepcopy(models[0]).to("meta")

        def call(p: dict, b: dict, inputs: dict) -> torch.Tensor:
            return functional_call(self._base, (p, b), args=(), kwargs=inputs)

        self._train = vmap(call, in_dims=(0, 0, 0), randomness="different")
        self._eval = vmap(call, in_dims=(0, 0, None), randomness="different")

    def named_parameters(self) -> list[tuple[str, torch.Tensor]]:
        return list(self._params.items())

    def train_logits(self, inputs: ModelInputs) -> torch.Tensor:
        self._base.train()
        return self._train(self._params, self._buffers, inputs)

    def eval_logits(self, inputs: ModelInputs) -> torch.Tensor:
        self._base.eval()
        return self._eval(self._params, self._buffers, inputs)

    def state_dict_of(self, seed_index: int) -> dict[str, torch.Tensor]:
        both = self._params | self._buffers
        return {k: v[seed_index].detach().clone() for k, v in both.items()}


def stack_models(models: Sequence[nn.Module]) -> StackedModel:
    if not models:
        raise ValueError("no models to stack")
    kinds = {type(m) for m in models}
    if len(kinds) != 1:
        raise ValueError(f"models of different types cannot be stacked: {kinds}")
    native = getattr(type(models[0]), "stack", None)
    return native(models) if callable(native) else VmapStack(models)
