"""Calibrated probabilities: temperature scaling fitted on dev, expected calibration error, and
abstention (answer only when confident; report coverage and accuracy at that setting).

Temperature scaling divides a model's logits by one scalar T > 0 chosen to minimise the
negative log-likelihood of held-out (dev) labels. It changes confidence, never the predicted
class (Guo et al., 2017).
"""

from __future__ import annotations

import numpy as np
import torch

from inon.records import Abstention, Calibration
from inon.train.loop import Examples


def fit_temperature(logits: np.ndarray | torch.Tensor, labels: np.ndarray | torch.Tensor) -> float:
    """The T > 0 minimising the NLL of softmax(logits / T) on these labels (log T optimised,
    so T stays positive)."""
    z = torch.as_tensor(np.asarray(logits), dtype=torch.float64)
    y = torch.as_tensor(np.asarray(labels), dtype=torch.int64)
    if z.ndim != 2 or len(z) != len(y) or len(y) == 0:
        raise ValueError("logits must be (N, C) and labels (N,), N > 0")
    log_t = torch.zeros(1, dtype=torch.float64, requires_grad=True)
    optimizer = torch.optim.LBFGS([log_t], lr=0.1, max_iter=200, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        optimizer.zero_grad()
        loss = torch.nn.functional.cross_entropy(z / log_t.exp(), y)
        loss.backward()
        return loss

    optimizer.step(closure)
    return float(log_t.detach().exp().clamp(MIN_TEMPERATURE, MAX_TEMPERATURE))


MIN_TEMPERATURE, MAX_TEMPERATURE = 1e-3, 1e3  # the bounds a fitted T is clamped to


def at_clamp(temperature: float) -> bool:
    """Whether a fitted temperature reached a bound: no T fits (the NLL still falls at the
    bound), and applying it would flatten every answer to .5 (T = 1000) or push it to 0 or 1."""
    return not MIN_TEMPERATURE * 1.001 < temperature < MAX_TEMPERATURE / 1.001


def softmax(logits: np.ndarray, temperature: float = 1.0) -> np.ndarray:
    z = np.asarray(logits, dtype=np.float64) / temperature
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def expected_calibration_error(
    probabilities: np.ndarray, labels: np.ndarray, bins: int = 10
) -> float:
    """ECE: the mean |accuracy - confidence| over equal-width confidence bins, weighted by the
    share of examples in each bin (confidence = the predicted class's probability)."""
    p = np.asarray(probabilities, dtype=np.float64)
    y = np.asarray(labels)
    confidence = p.max(axis=1)
    correct = (p.argmax(axis=1) == y).astype(np.float64)
    edges = np.linspace(0.0, 1.0, bins + 1)
    ece = 0.0
    for low, high in zip(edges[:-1], edges[1:], strict=True):
        inside = (confidence > low) & (confidence <= high)
        if inside.any():
            ece += inside.mean() * abs(correct[inside].mean() - confidence[inside].mean())
    return float(ece)


def abstain(probabilities: np.ndarray, labels: np.ndarray, threshold: float) -> Abstention:
    """Answer only where the predicted class's probability is at least `threshold`."""
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"threshold must be in [0, 1], got {threshold}")
    p = np.asarray(probabilities, dtype=np.float64)
    answered = p.max(axis=1) >= threshold
    coverage = float(answered.mean()) if len(p) else 0.0
    if not answered.any():
        return Abstention(threshold, coverage, None)
    accuracy = float((p[answered].argmax(axis=1) == np.asarray(labels)[answered]).mean())
    return Abstention(threshold, coverage, accuracy)


ABSTENTION_THRESHOLDS = tuple(round(0.5 + 0.05 * i, 2) for i in range(10))  # 0.50 .. 0.95


def _not_calibrated(test_logits: np.ndarray, labels: np.ndarray, note: str) -> Calibration:
    """T = 1, the test figures of the raw probabilities, and `note` saying why."""
    raw = softmax(test_logits)
    return Calibration(
        temperature=1.0,
        fitted_on=None,
        ece_test_before=expected_calibration_error(raw, labels),
        ece_test_after=expected_calibration_error(raw, labels),
        abstention_test=tuple(abstain(raw, labels, t) for t in ABSTENTION_THRESHOLDS),
        note=note,
    )


def calibrate(model: torch.nn.Module, dev: Examples, test: Examples) -> Calibration:
    """Temperature scaling fitted on the dev examples; expected calibration error of the test
    examples before and after; per confidence threshold, the share of test examples answered
    and the accuracy on them (calibrated probabilities).

    When the model gets every dev example right, no temperature fits: the NLL keeps falling
    as T goes to 0, and the fitted T (the clamp's 0.001) would read every answer as 0 or 1,
    wrong ones included (a 4-pair dev fold of a user's own folds did this: p_in 1.0 on test
    pairs it got wrong). Then T stays 1 and the note says why; so too when the fitted T
    reaches a bound of its clamp (a dev fold on which the model's answers are no better than
    chance: T = 1000 read every answer as .5)."""
    with torch.inference_mode():
        dev_logits = model(**dev.inputs).numpy()
        test_logits = model(**test.inputs).numpy()
    labels = test.labels.numpy()
    if bool((dev_logits.argmax(axis=1) == dev.labels.numpy()).all()):
        return _not_calibrated(
            test_logits,
            labels,
            "not calibrated: the model gets every dev example right, so no temperature "
            "fits (it would read every answer as 0 or 1)",
        )
    temperature = fit_temperature(dev_logits, dev.labels.numpy())
    if at_clamp(temperature):
        return _not_calibrated(
            test_logits,
            labels,
            f"not calibrated: the temperature fitted on dev reached its bound "
            f"(T = {temperature:g}), so no temperature fits; applying it would read every "
            "answer as " + ("0.5" if temperature > 1 else "0 or 1"),
        )
    dev_labels = dev.labels.numpy()
    dev_before = expected_calibration_error(softmax(dev_logits), dev_labels)
    dev_after = expected_calibration_error(softmax(dev_logits, temperature), dev_labels)
    before, after = softmax(test_logits), softmax(test_logits, temperature)
    return Calibration(
        temperature=temperature,
        fitted_on="dev trials",
        ece_dev_before=dev_before,
        ece_dev_after=dev_after,
        ece_test_before=expected_calibration_error(before, labels),
        ece_test_after=expected_calibration_error(after, labels),
        abstention_test=tuple(abstain(after, labels, t) for t in ABSTENTION_THRESHOLDS),
    )
