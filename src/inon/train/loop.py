"""One training run: Adam, mini-batches, accuracy on each evaluated split after every epoch.

Accuracy is over groups: each example belongs to a group (a pair); a group's prediction is the
majority vote of its examples (a tie votes no). With one example per pair this is plain accuracy.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, field

import torch
from torch import nn

from inon._tensor import take_rows
from inon.models.inputs import ModelInputs


@dataclass
class Examples:
    inputs: ModelInputs  # each (N, ...) float32 (`inon.models.inputs.model_inputs`)
    labels: torch.Tensor  # (N,) int64
    groups: torch.Tensor  # (N,) int64
    # (N,) float32 P(yes) to train on instead of the labels (soft targets, e.g. the share of
    # crowd votes); accuracy is always against `labels`.
    targets: torch.Tensor | None = None

    def __post_init__(self) -> None:
        n = len(self.labels)
        for key, value in self.inputs.items():
            if len(value) != n:
                raise ValueError(f"input {key!r} has {len(value)} rows, labels have {n}")
        if len(self.groups) != n:
            raise ValueError(f"groups has {len(self.groups)} rows, labels have {n}")
        if self.targets is not None and (
            len(self.targets) != n or bool(((self.targets < 0) | (self.targets > 1)).any())
        ):
            raise ValueError(f"targets must be {n} probabilities in [0, 1]")

    def __len__(self) -> int:
        return len(self.labels)

    def zeroed(self, keys: Sequence[str]) -> Examples:
        """The ablation: these inputs replaced by zeros of the same shape.

        The zeros are one example broadcast over the rows (stride 0), which takes no memory and
        tells a model that every example of the input is the same (`take` keeps that)."""
        inputs = {
            k: (torch.zeros((1, *v.shape[1:]), dtype=v.dtype).expand(v.shape) if k in keys else v)
            for k, v in self.inputs.items()
        }
        return Examples(inputs, self.labels, self.groups, self.targets)

    def take(self, index: torch.Tensor) -> ModelInputs:
        """The inputs of the examples `index` (any shape), each (*index.shape, ...). A broadcast
        input (every row the same) stays a broadcast view instead of being copied."""
        return {k: take_rows(v, index) for k, v in self.inputs.items()}

    def group_labels(self) -> torch.Tensor:
        """One label per group, in group order: the majority of its examples' labels, a tie
        no, as `vote` aggregates the predictions (examples of a group may carry their own
        labels, e.g. a simulated pair's trials)."""
        return vote(self.labels, self.groups)


def pair_loss(
    logits: torch.Tensor,
    labels: torch.Tensor,
    targets: torch.Tensor | None,
    class_weights: torch.Tensor | None = None,
) -> torch.Tensor:
    """Per-example cross-entropy (no reduction) against the labels, or against the soft
    targets P(yes) when given. With `class_weights` (one per class, labels only), each
    example's loss is weighted by its class's weight, the weights scaled to mean 1."""
    flat = logits.reshape(-1, logits.shape[-1])
    if class_weights is not None:
        if targets is not None:
            raise ValueError("class weights apply to labels, not to soft targets")
        weighted = nn.functional.cross_entropy(
            flat, labels.reshape(-1), weight=class_weights, reduction="none"
        )
        return weighted * (len(class_weights) / class_weights.sum())
    if targets is None:
        return nn.functional.cross_entropy(flat, labels.reshape(-1), reduction="none")
    t = targets.reshape(-1).to(flat.dtype)
    return nn.functional.cross_entropy(flat, torch.stack([1 - t, t], dim=1), reduction="none")


def balanced_class_weights(labels: torch.Tensor, classes: int = 2) -> torch.Tensor:
    """Per-class weights n / (classes * n_class) of the training labels: each class weighs as
    much in the loss as the other, however rare it is."""
    counts = torch.bincount(labels.reshape(-1), minlength=classes).float()
    if len(counts) != classes or bool((counts == 0).any()):
        raise ValueError(
            f"cannot balance the classes: the training labels count {counts.tolist()} per "
            f"class, and every one of the {classes} classes needs an example"
        )
    return counts.sum() / (classes * counts)


def vote(predictions: torch.Tensor, groups: torch.Tensor) -> torch.Tensor:
    """Majority vote of binary predictions per group, in sorted group order; ties -> 0."""
    unique, inverse = torch.unique(groups, return_inverse=True)
    yes = torch.zeros(len(unique)).index_add_(0, inverse, predictions.float())
    total = torch.zeros(len(unique)).index_add_(0, inverse, torch.ones(len(predictions)))
    return (yes * 2 > total).long()


@torch.inference_mode()
def predict_proba(model: nn.Module, examples: Examples, batch_size: int = 512) -> torch.Tensor:
    """P(yes) per example."""
    model.eval()
    out = []
    for start in range(0, len(examples), batch_size):
        batch = {k: v[start : start + batch_size] for k, v in examples.inputs.items()}
        out.append(torch.softmax(model(**batch), dim=1)[:, 1])
    return torch.cat(out) if out else torch.zeros(0)


def group_accuracy(model: nn.Module, examples: Examples) -> float:
    predictions = (predict_proba(model, examples) > 0.5).long()
    voted = vote(predictions, examples.groups)
    return float((voted == examples.group_labels()).float().mean())


@dataclass
class History:
    accuracy: dict[str, list[float]] = field(default_factory=dict)  # split -> per epoch
    # split -> per epoch, the voted prediction of every group (in sorted group order)
    predictions: dict[str, list[list[int]]] = field(default_factory=dict)
    train_loss: list[float] = field(default_factory=list)
    best_epoch: int | None = None  # on `keep_state_for`, first best
    best_state: dict[str, torch.Tensor] | None = None


def fit(
    model: nn.Module,
    train: Examples,
    evals: dict[str, Examples],
    *,
    epochs: int = 30,
    batch_size: int = 8,
    lr: float = 0.01,
    lr_overrides: dict[str, float] | None = None,
    seed: int,
    keep_state_for: str | None = "dev",
) -> History:
    """Train `model` in place; returns per-epoch accuracies and the state at the best epoch on
    `keep_state_for` (the honest protocol's model)."""
    if epochs < 1 or batch_size < 1 or lr <= 0:
        raise ValueError("epochs, batch_size and lr must be positive")
    if keep_state_for is not None and keep_state_for not in evals:
        keep_state_for = None
    generator = torch.Generator().manual_seed(seed)
    optimizer = torch.optim.Adam(_param_groups(model, lr, lr_overrides or {}), lr=lr)
    history = History(accuracy={name: [] for name in evals})
    best = -1.0
    for epoch in range(epochs):
        model.train()
        order = torch.randperm(len(train), generator=generator)
        total = 0.0
        for start in range(0, len(order), batch_size):
            index = order[start : start + batch_size]
            batch = train.take(index)
            optimizer.zero_grad()
            targets = None if train.targets is None else train.targets[index]
            loss = pair_loss(model(**batch), train.labels[index], targets).mean()
            loss.backward()
            optimizer.step()
            total += float(loss.detach()) * len(index)
        history.train_loss.append(total / max(1, len(train)))
        for name, examples in evals.items():
            history.accuracy[name].append(group_accuracy(model, examples))
        if keep_state_for is not None and history.accuracy[keep_state_for][-1] > best:
            best = history.accuracy[keep_state_for][-1]
            history.best_epoch = epoch
            history.best_state = copy.deepcopy(model.state_dict())
    return history


def _param_groups(
    model: nn.Module, lr: float, overrides: dict[str, float]
) -> list[dict[str, object]]:
    """Parameters whose name starts with an override prefix get that learning rate."""
    groups: dict[float, list[nn.Parameter]] = {}
    for name, param in model.named_parameters():
        rate = next((r for prefix, r in overrides.items() if name.startswith(prefix)), lr)
        groups.setdefault(rate, []).append(param)
    return [{"params": params, "lr": rate} for rate, params in groups.items()]
