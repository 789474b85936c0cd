"""Row-wise twins: a model whose answer for each trial of a batch is, bit for bit, its answer
for that trial alone, on any CPU.

A BLAS matrix product of M rows (or a convolution of M images) may round differently from M
products of one row: the kernel chosen, its blocking and its vector width depend on M and on
the CPU (AVX2 and AVX-512 machines disagree in the last bits, ~1e-8 in a probability). So a
twin shares the model's weights and computes

- every `nn.Linear` one row at a time, and every `nn.Conv2d` one image at a time;
- M_ego's conv branches (`EgoBranch`) one image at a time when `conv_pool` runs on PyTorch
  (its C kernel works image by image already).

What is left runs batched: element-wise operations (+, -, *, / and comparisons are correctly
rounded, the same bits in any routine), max-pooling, and reductions over one trial's own
contiguous values (M_att's summaries), whose order does not depend on how many trials share
the batch. The softmax that turns logits into probabilities is taken row by row
(`rowwise_softmax`).
"""

from __future__ import annotations

import copy
import itertools

import torch
from torch import Tensor, nn
from torch.nn import functional

from inon.models.convpool import conv_backend
from inon.models.ego import EgoBranch


class _RowwiseLinear(nn.Module):
    """An `nn.Linear` (its very weights) that multiplies each row of a batch on its own."""

    def __init__(self, linear: nn.Linear) -> None:
        super().__init__()
        self.weight, self.bias = linear.weight, linear.bias

    def forward(self, x: Tensor) -> Tensor:
        if x.dim() != 2 or x.shape[0] < 2:
            return functional.linear(x, self.weight, self.bias)
        return torch.cat(
            [functional.linear(x[i : i + 1], self.weight, self.bias) for i in range(len(x))]
        )


class _OneByOne(nn.Module):
    """A module of one tensor input applied to each item of a batch (dimension 0) on its own."""

    def __init__(self, module: nn.Module) -> None:
        super().__init__()
        self.inner = module

    def forward(self, x: Tensor) -> Tensor:
        if x.shape[0] < 2:
            return self.inner(x)
        return torch.cat([self.inner(x[i : i + 1]) for i in range(len(x))])


def rowwise_twin(model: nn.Module) -> nn.Module:
    """A copy of `model`, sharing its parameters, whose answer for each trial of a batch is
    bit for bit its answer for that trial alone (see the module doc)."""
    shared = {id(t): t for t in itertools.chain(model.parameters(), model.buffers())}
    twin = copy.deepcopy(model, shared)
    for parent in list(twin.modules()):
        for name, child in list(parent.named_children()):
            if isinstance(child, nn.Linear):
                setattr(parent, name, _RowwiseLinear(child))
            elif isinstance(child, nn.Conv2d) or (
                # the PyTorch fallback of `conv_pool` convolves a batch at once
                isinstance(child, EgoBranch) and conv_backend() != "c"
            ):
                setattr(parent, name, _OneByOne(child))
    return twin.eval()


def rowwise_softmax(logits: Tensor) -> Tensor:
    """softmax over dimension 1, each row on its own (see the module doc)."""
    if logits.shape[0] < 2:
        return torch.softmax(logits, dim=1)
    return torch.cat([torch.softmax(row, dim=1) for row in logits.split(1)])
