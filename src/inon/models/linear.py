"""A logistic regression with explicit parameters: the small model on geometry G and the physics
prior P (`inon.experiments.tables.linear`).

Fitted by Newton's method in float64 on the (weighted) mean log loss plus `l2` times the
squared weights (the bias is not penalised, nor the columns named `unpenalised`: a learned
correction on top of a prior, whose logit column then keeps its own weight); `balanced`
weighs each class by the inverse of its share, so both classes count alike. Deterministic:
no seed, no dropout, no epochs; the same data give the same weights.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


class LinearModelError(ValueError):
    """Bad input to the logistic regression (shape, values, parameters)."""


def _check_features(features: np.ndarray, width: int | None = None) -> np.ndarray:
    x = np.asarray(features, dtype=np.float64)
    if x.ndim != 2:
        raise LinearModelError(f"features must be 2-D (pairs x features), got shape {x.shape}")
    if width is not None and x.shape[1] != width:
        raise LinearModelError(f"this model takes {width} features, got {x.shape[1]}")
    if not np.isfinite(x).all():
        raise LinearModelError("features hold NaN or infinite values")
    return x


@dataclass(frozen=True)
class LogisticModel:
    weights: np.ndarray  # (features,)
    bias: float
    l2: float
    balanced: bool = False

    def decision(self, features: np.ndarray) -> np.ndarray:
        """The logit of yes, per row of `features`."""
        x = _check_features(features, len(self.weights))
        return x @ self.weights + self.bias

    def probability(self, features: np.ndarray) -> np.ndarray:
        return 1.0 / (1.0 + np.exp(-self.decision(features)))

    def predict(self, features: np.ndarray) -> np.ndarray:
        """1 (yes) where the probability of yes is above one half, else 0."""
        return (self.decision(features) > 0).astype(np.int64)


def fit_logistic(
    features: np.ndarray,
    labels: np.ndarray,
    l2: float,
    *,
    balanced: bool = False,
    unpenalised: Sequence[int] = (),
    max_iter: int = 100,
    tolerance: float = 1e-10,
) -> LogisticModel:
    """The weights minimising mean log loss + `l2` * |w|^2 on (`features`, `labels` in 0/1,
    or shares of yes in [0, 1]: soft targets); with `balanced`, each example's loss weighs
    n / (2 * its class's count), a share counting for its majority class. The columns in
    `unpenalised` (indices) carry no penalty, like the bias."""
    x = _check_features(features)
    y = np.asarray(labels)
    if y.shape != (x.shape[0],):
        raise LinearModelError(f"{x.shape[0]} feature rows but labels of shape {y.shape}")
    if x.shape[0] == 0:
        raise LinearModelError("no examples to fit")
    if not (np.isfinite(y).all() and ((y >= 0) & (y <= 1)).all()):
        raise LinearModelError("labels must be 0 or 1 (or shares of yes in [0, 1])")
    if not (np.isfinite(l2) and l2 > 0):
        raise LinearModelError(f"l2 must be a positive number, got {l2}")
    # Newton's method on the convex objective (exact: a few steps to machine precision).
    n, d = x.shape
    design = np.concatenate([x, np.ones((n, 1))], axis=1)
    penalty = np.full(d + 1, 2.0 * l2)
    penalty[-1] = 0.0  # the bias is not penalised
    for column in unpenalised:
        if not 0 <= column < d:
            raise LinearModelError(f"unpenalised column {column} is not one of 0..{d - 1}")
        penalty[column] = 0.0
    weight = np.ones(n)
    if balanced:
        classes = (y >= 0.5).astype(np.int64)  # a share of yes counts for its majority
        counts = np.bincount(classes, minlength=2)
        weight = n / (2.0 * np.maximum(counts, 1))[classes]
    theta = np.zeros(d + 1)
    for _ in range(max_iter):
        p = 1.0 / (1.0 + np.exp(-(design @ theta)))
        gradient = design.T @ (weight * (p - y)) / n + penalty * theta
        hessian = (design.T * (weight * p * (1 - p))) @ design / n + np.diag(penalty)
        step = np.linalg.solve(hessian + 1e-12 * np.eye(d + 1), gradient)
        theta = theta - step
        if float(np.abs(step).max()) < tolerance:
            break
    if not np.isfinite(theta).all():
        raise LinearModelError("the fit diverged (one class only and a tiny l2?)")
    return LogisticModel(theta[:-1].copy(), float(theta[-1]), float(l2), balanced)
