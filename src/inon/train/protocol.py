"""The paper's protocol (10 seeds x 30 epochs, mean +- std) and its two reporting rules.

- paper: for each seed, the best accuracy over the epochs *on the evaluated fold itself*
  (what the paper reports; optimistic, since the epoch is picked on the fold reported).
- honest: for each seed, the epoch with the best dev accuracy (first such epoch), and the
  accuracy of that epoch on the evaluated fold.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from inon.train.loop import Examples, History, fit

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


def _mean_std(values: list[float]) -> tuple[float, float]:
    return float(np.mean(values)), float(np.std(values))


def run_seeds(
    build_model: Callable[[int], nn.Module],
    train: Examples,
    evals: dict[str, Examples],
    seeds: Iterable[int] = PAPER_SEEDS,
    on_seed: Callable[[int], None] | None = None,
    **fit_kwargs: object,
) -> SeedRuns:
    """Train one model per seed (built after seeding, so initialisation follows the seed)."""
    runs = SeedRuns(list(seeds))
    for seed in runs.seeds:
        seed_everything(seed)
        model = build_model(seed)
        runs.histories.append(fit(model, train, evals, seed=seed, **fit_kwargs))  # type: ignore[arg-type]
        if on_seed is not None:
            on_seed(seed)
    return runs
