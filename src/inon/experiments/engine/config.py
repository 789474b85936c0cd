"""The training settings every experiment shares (the paper's by default)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from inon.records import TrainConfigJSON
from inon.train.augment import Augmentation
from inon.train.loop import Examples
from inon.train.protocol import PAPER_SEEDS, SeedRuns, run_seeds


@dataclass(frozen=True)
class TrainConfig:
    seeds: tuple[int, ...] = PAPER_SEEDS
    epochs: int = 30
    batch_size: int = 8
    lr: float = 0.01
    object_lr_on: float = 0.001  # the paper's rate for the object-data layers on `on`
    # Training-time augmentation of the egocentric image inputs (none: the paper's training);
    # it changes no input of a row without egocentric input.
    augmentation: Augmentation | None = None
    # Each class weighs alike in the loss (`run_seeds(balance_classes=True)`); M_att's ON.
    balance_classes: bool = False

    @classmethod
    def first_seeds(cls, seeds: int, epochs: int) -> TrainConfig:
        """Seeds 1..`seeds` (the paper: 10), `epochs` epochs, the paper's other settings."""
        return cls(seeds=tuple(range(1, seeds + 1)), epochs=epochs)

    def run(
        self,
        build: Callable[[int], torch.nn.Module],
        train: Examples,
        evals: dict[str, Examples],
        *,
        constant: tuple[str, ...] = (),
        lr_overrides: dict[str, float] | None = None,
        keep_state_for: str | None = "dev",
        on_epoch: Callable[[int], None] | None = None,
        augment: Callable[[dict[str, torch.Tensor], torch.Generator], dict[str, torch.Tensor]]
        | None = None,
    ) -> SeedRuns:
        """`run_seeds` with these settings (the paper's protocol). A table row's model, its
        constant weights and learning rates come from `inon.experiments.engine.models.row_model`."""
        return run_seeds(
            build,
            train,
            evals,
            self.seeds,
            epochs=self.epochs,
            batch_size=self.batch_size,
            lr=self.lr,
            lr_overrides=lr_overrides,
            constant=constant,
            keep_state_for=keep_state_for,
            on_epoch=on_epoch,
            augment=augment if augment is not None else self._augment(),
            balance_classes=self.balance_classes,
        )

    def _augment(self) -> Augmentation | None:
        active = self.augmentation is not None and self.augmentation.active
        return self.augmentation if active else None

    def as_dict(self) -> TrainConfigJSON:
        found: TrainConfigJSON = {
            "seeds": list(self.seeds),
            "epochs": self.epochs,
            "batch_size": self.batch_size,
            "lr": self.lr,
            "object_lr_on": self.object_lr_on,
        }
        augmentation = self._augment()
        if augmentation is not None:  # named only when on: the paper's keys stay as they were
            found["augmentation"] = augmentation.describe()
        if self.balance_classes:  # likewise
            found["balance_classes"] = True
        return found
