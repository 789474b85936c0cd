"""The paper's protocol (10 seeds x 30 epochs, mean +- std) and its two reporting rules.

- paper: for each seed, the best accuracy over the epochs *on the evaluated fold itself*
  (what the paper reports; optimistic, since the epoch is picked on the fold reported).
- honest: for each seed, the epoch with the best dev accuracy (first such epoch), and the
  accuracy of that epoch on the evaluated fold.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from inon.train.loop import Examples, History, balanced_class_weights, pair_loss, vote
from inon.train.stacked import StackedModel, stack_models

PAPER_SEEDS = tuple(range(1, 11))


def seed_everything(seed: int) -> None:
    """Seed torch's and numpy's generators for model initialisation and dropout."""
    torch.manual_seed(seed)
    np.random.seed(seed)
    random.seed(seed)


@dataclass
class SeedRuns:
    seeds: list[int]
    histories: list[History] = field(default_factory=list)

    def per_seed_paper(self, split: str) -> list[float]:
        return [max(h.accuracy[split]) for h in self.histories]

    def per_seed_honest(self, split: str, select: str = "dev") -> list[float]:
        out = []
        for h in self.histories:
            epoch = int(np.argmax(h.accuracy[select]))
            out.append(h.accuracy[split][epoch])
        return out

    def paper(self, split: str) -> tuple[float, float]:
        return _mean_std(self.per_seed_paper(split))

    def honest(self, split: str = "test", select: str = "dev") -> tuple[float, float]:
        return _mean_std(self.per_seed_honest(split, select))

    def curves(self, split: str) -> list[list[float]]:
        return [h.accuracy[split] for h in self.histories]

    def honest_epochs(self, select: str = "dev") -> list[int]:
        return [int(np.argmax(h.accuracy[select])) for h in self.histories]

    def honest_predictions(self, split: str, select: str = "dev") -> list[list[int]]:
        """Per seed, the voted prediction of every group of `split` at the epoch chosen on dev."""
        return [
            h.predictions[split][epoch]
            for h, epoch in zip(self.histories, self.honest_epochs(select), strict=True)
        ]


def _mean_std(values: list[float]) -> tuple[float, float]:
    return float(np.mean(values)), float(np.std(values))


def run_seeds(
    build_model: Callable[[int], nn.Module],
    train: Examples,
    evals: dict[str, Examples],
    seeds: Iterable[int] = PAPER_SEEDS,
    *,
    epochs: int = 30,
    batch_size: int = 8,
    lr: float = 0.01,
    lr_overrides: dict[str, float] | None = None,
    constant: Sequence[str] = (),
    keep_state_for: str | None = "dev",
    on_epoch: Callable[[int], None] | None = None,
    augment: Callable[[dict[str, torch.Tensor], torch.Generator], dict[str, torch.Tensor]]
    | None = None,
    balance_classes: bool = False,
) -> SeedRuns:
    """Train one model per seed, all seeds at once.

    The seeds' models are stacked (see `inon.train.stacked`) and trained together: each seed keeps
    its own initialisation (built after seeding with it), its own shuffling of the train
    examples (a generator seeded with it) and its own dropout masks. Adam works elementwise
    and the loss is a sum of per-seed losses, so every seed follows exactly the optimisation
    it would follow alone, and the per-step overhead is paid once for all seeds.

    `augment(batch, generator)` (e.g. `inon.train.augment.Augmentation`) changes each
    training batch (inputs (S, B, ...)); its draws come from a generator seeded with the first
    seed, so a run is repeatable. Evaluation never sees it.

    `constant` names parameters whose gradient is identically zero (the first-layer weight of
    an input zeroed by the ablation): they are left out of the optimiser, which changes no
    result (Adam moves a parameter with zero gradients by exactly zero) and saves the work.

    `balance_classes`: each train example's loss is weighted by its class's
    `balanced_class_weights` of the train labels (M_att's ON, whose train trials are 88% yes).
    """
    seeds = list(seeds)
    if not seeds:
        raise ValueError("no seeds")
    if epochs < 1 or batch_size < 1 or lr <= 0:
        raise ValueError("epochs, batch_size and lr must be positive")
    class_weights = None
    if balance_classes:
        if train.targets is not None:
            raise ValueError("balance_classes weighs labels; these examples train on soft targets")
        class_weights = balanced_class_weights(train.labels)
    models = []
    for seed in seeds:
        seed_everything(seed)
        models.append(build_model(seed))
    stacked = stack_models(models)
    # Parameters whose gradient is identically zero (the first-layer weights of an input that
    # is zeroed for the ablation) would get zero Adam updates: leaving them out of the
    # optimiser gives the same result, without computing and updating 90% of the weights.
    params = []
    for name, param in stacked.named_parameters():
        if name in constant:
            param.requires_grad_(False)
        else:
            params.append((name, param))
    # fused: one kernel over all parameters; ~6x faster than the default for small models.
    optimizer = torch.optim.Adam(_stacked_groups(params, lr, lr_overrides or {}), lr=lr, fused=True)
    generators = [torch.Generator().manual_seed(seed) for seed in seeds]
    torch.manual_seed(seeds[0])  # dropout masks of the stacked model come from the global generator
    augment_generator = torch.Generator().manual_seed(1_000_003 * seeds[0] + 17)
    n_seeds, n = len(seeds), len(train)
    runs = SeedRuns(seeds, [History(accuracy={name: [] for name in evals}) for _ in seeds])
    best = [-1.0] * n_seeds
    if keep_state_for is not None and keep_state_for not in evals:
        keep_state_for = None
    for epoch in range(epochs):
        orders = torch.stack([torch.randperm(n, generator=g) for g in generators])
        totals = torch.zeros(n_seeds)
        for start in range(0, n, batch_size):
            index = orders[:, start : start + batch_size]  # (S, B)
            batch = train.take(index)
            if augment is not None:
                batch = augment(batch, augment_generator)
            labels = train.labels[index]
            targets = None if train.targets is None else train.targets[index]
            optimizer.zero_grad()
            logits = stacked.train_logits(batch)  # (S, B, 2)
            losses = pair_loss(logits, labels, targets, class_weights).view(n_seeds, -1)
            per_seed = losses.mean(dim=1)
            per_seed.sum().backward()
            optimizer.step()
            totals += per_seed.detach() * index.shape[1]
        with torch.no_grad():
            for name, examples in evals.items():
                probabilities = _stacked_proba(stacked, examples)
                truth = examples.group_labels()
                for s in range(n_seeds):
                    voted = vote((probabilities[s] > 0.5).long(), examples.groups)
                    history = runs.histories[s]
                    history.accuracy[name].append(float((voted == truth).float().mean()))
                    history.predictions.setdefault(name, []).append(voted.tolist())
        for s in range(n_seeds):
            history = runs.histories[s]
            history.train_loss.append(float(totals[s]) / n)
            if keep_state_for is not None and history.accuracy[keep_state_for][-1] > best[s]:
                best[s] = history.accuracy[keep_state_for][-1]
                history.best_epoch = epoch
                history.best_state = stacked.state_dict_of(s)
        if on_epoch is not None:
            on_epoch(epoch)
    return runs


def _stacked_proba(stacked: StackedModel, examples: Examples, chunk: int = 1024) -> torch.Tensor:
    """(S, N) probability of yes under every seed's model."""
    out = []
    for start in range(0, len(examples), chunk):
        inputs = {k: v[start : start + chunk] for k, v in examples.inputs.items()}
        out.append(torch.softmax(stacked.eval_logits(inputs), dim=-1)[..., 1])
    return torch.cat(out, dim=1)


def _stacked_groups(
    params: list[tuple[str, torch.Tensor]], lr: float, overrides: dict[str, float]
) -> list[dict[str, object]]:
    groups: dict[float, list[torch.Tensor]] = {}
    for name, param in params:
        rate = next((r for prefix, r in overrides.items() if name.startswith(prefix)), lr)
        groups.setdefault(rate, []).append(param)
    return [{"params": group, "lr": rate} for rate, group in groups.items()]


def unstack_state(runs: SeedRuns, seed: int) -> dict[str, torch.Tensor]:
    """The best-on-dev state of one seed's model, loadable with `load_state_dict`."""
    history = runs.histories[runs.seeds.index(seed)]
    if history.best_state is None:
        raise ValueError("no state was kept (keep_state_for was None or not evaluated)")
    return history.best_state
