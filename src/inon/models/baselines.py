"""The paper's baselines: majority class of the train labels, and uniform random guessing."""

from __future__ import annotations

import numpy as np


def majority_class(train_labels: np.ndarray) -> int:
    """The most frequent train label (ties go to the smaller label, i.e. no)."""
    counts = np.bincount(np.asarray(train_labels, dtype=np.int64), minlength=2)
    return int(np.argmax(counts))


def majority_accuracy(train_labels: np.ndarray, eval_labels: np.ndarray) -> float:
    return float(np.mean(np.asarray(eval_labels) == majority_class(train_labels)))


def random_accuracies(eval_labels: np.ndarray, seeds: list[int], n_classes: int = 2) -> list[float]:
    """Accuracy of uniform random guesses, one figure per seed."""
    labels = np.asarray(eval_labels)
    return [
        float(np.mean(np.random.default_rng(seed).integers(0, n_classes, len(labels)) == labels))
        for seed in seeds
    ]
