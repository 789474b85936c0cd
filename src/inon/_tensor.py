"""Tensor helpers shared by the models and the trainers."""

from __future__ import annotations

import torch


def is_broadcast(tensor: torch.Tensor, dim: int = 0) -> bool:
    """Whether every entry along `dim` is the same memory (a stride-0, expanded dimension)."""
    return tensor.dim() > dim and tensor.shape[dim] > 1 and tensor.stride(dim) == 0


def take_rows(tensor: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """tensor[index], except that a tensor broadcast along its rows gives a broadcast view."""
    if is_broadcast(tensor):
        return tensor[0].expand(*index.shape, *tensor.shape[1:])
    return tensor[index]
