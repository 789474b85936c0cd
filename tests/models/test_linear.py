"""The logistic regression of the "G+P linear" row: it fits what it should, deterministically,
and refuses bad input with a clear message."""

from __future__ import annotations

import numpy as np
import pytest

from inon.models.linear import LinearModelError, fit_logistic


def _separable(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(200, 3))
    y = (x[:, 0] - 2 * x[:, 2] + 0.1 * rng.normal(size=200) > 0).astype(np.int64)
    return x, y


def test_fits_a_linear_rule_and_the_penalty_shrinks_the_weights() -> None:
    x, y = _separable()
    loose, tight = fit_logistic(x, y, 1e-3), fit_logistic(x, y, 1.0)
    assert np.mean(loose.predict(x) == y) > 0.95
    assert np.linalg.norm(tight.weights) < np.linalg.norm(loose.weights)
    # The sign pattern of the rule: + on feature 0, - on feature 2, about 0 on feature 1.
    assert loose.weights[0] > 0 > loose.weights[2]
    assert abs(loose.weights[1]) < 0.25 * abs(loose.weights[2])
    p = loose.probability(x)
    assert np.all((p > 0) & (p < 1)) and np.array_equal(loose.predict(x), (p > 0.5).astype(int))


def test_the_optimum_has_zero_gradient_and_the_fit_is_deterministic() -> None:
    x, y = _separable(1)
    model = fit_logistic(x, y, 0.05)
    p = model.probability(x)
    grad_w = x.T @ (p - y) / len(y) + 2 * 0.05 * model.weights
    grad_b = float(np.mean(p - y))
    assert np.abs(grad_w).max() < 1e-8 and abs(grad_b) < 1e-8
    again = fit_logistic(x, y, 0.05)
    assert np.array_equal(again.weights, model.weights) and again.bias == model.bias


def test_one_class_gives_that_class_not_a_crash() -> None:
    x, _ = _separable()
    model = fit_logistic(x, np.ones(len(x), dtype=np.int64), 0.1)
    assert model.predict(x).all()


@pytest.mark.parametrize(
    ("x", "y", "l2", "message"),
    [
        (np.zeros(4), np.zeros(4), 0.1, "2-D"),
        (np.zeros((4, 2)), np.zeros(3), 0.1, "labels of shape"),
        (np.zeros((4, 2)), np.array([0, 1, 2, 0]), 0.1, "0 or 1"),
        (np.full((4, 2), np.nan), np.zeros(4), 0.1, "NaN"),
        (np.zeros((4, 2)), np.zeros(4), 0.0, "positive"),
        (np.zeros((0, 2)), np.zeros(0), 0.1, "no examples"),
    ],
)
def test_bad_input_is_refused(x: np.ndarray, y: np.ndarray, l2: float, message: str) -> None:
    with pytest.raises(LinearModelError, match=message):
        fit_logistic(x, y, l2)


def test_a_model_refuses_features_of_another_width() -> None:
    x, y = _separable()
    with pytest.raises(LinearModelError, match="takes 3 features, got 2"):
        fit_logistic(x, y, 0.1).predict(x[:, :2])


def test_balanced_weights_move_the_boundary_toward_the_larger_class() -> None:
    rng = np.random.default_rng(3)
    # 90 yes around +0.5, 10 no around -0.5, overlapping: unweighted, the fit leans to yes
    x = np.concatenate([rng.normal(0.5, 1.0, 90), rng.normal(-0.5, 1.0, 10)])[:, None]
    y = np.array([1] * 90 + [0] * 10)
    plain, balanced = fit_logistic(x, y, 0.01), fit_logistic(x, y, 0.01, balanced=True)
    assert balanced.balanced and not plain.balanced
    assert balanced.predict(x).mean() < plain.predict(x).mean()
    assert balanced.bias < plain.bias


def test_soft_targets_fit_the_shares_and_weigh_by_their_majority() -> None:
    x, y = _separable(2)
    shares = np.where(y == 1, 0.8, 0.2)
    soft = fit_logistic(x, shares, 1e-3)
    hard = fit_logistic(x, y, 1e-3)
    assert np.mean(soft.predict(x) == y) > 0.95  # the same rule
    # Cross-entropy against shares of .8/.2 bounds the fitted probabilities near them.
    assert 0.5 < float(np.median(soft.probability(x)[y == 1])) < 0.95
    assert np.linalg.norm(soft.weights) < np.linalg.norm(hard.weights)
    weighted = fit_logistic(x, shares, 1e-3, balanced=True)
    assert weighted.balanced and np.mean(weighted.predict(x) == y) > 0.95
    with pytest.raises(LinearModelError, match=r"shares of yes in \[0, 1\]"):
        fit_logistic(x, shares + 0.5, 0.1)


def test_an_unpenalised_column_keeps_its_weight_under_a_strong_penalty() -> None:
    # The correction rows' prior logit: unpenalised, it stays at its unpenalised optimum
    # (zero gradient there) while the penalised columns shrink toward zero.
    x, y = _separable(2)
    free = fit_logistic(x, y, 100.0, unpenalised=(0,))
    tight = fit_logistic(x, y, 100.0)
    assert abs(free.weights[0]) > 10 * abs(tight.weights[0])
    assert abs(free.weights[2]) < 0.1
    p = free.probability(x)
    assert abs(float(x[:, 0] @ (p - y)) / len(y)) < 1e-8  # no penalty term on column 0
    with pytest.raises(LinearModelError, match="unpenalised column 3 is not one of 0..2"):
        fit_logistic(x, y, 1.0, unpenalised=(3,))
