from __future__ import annotations

import numpy as np
import pytest

from inon.train.calibration import abstain, expected_calibration_error, fit_temperature, softmax


def _overconfident(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Logits of a model that is right 75% of the time but says 99%."""
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 2, n)
    predicted = np.where(rng.random(n) < 0.75, labels, 1 - labels)
    logits = np.zeros((n, 2))
    logits[np.arange(n), predicted] = 5.0
    return logits, labels


def test_temperature_fixes_overconfidence() -> None:
    logits, labels = _overconfident(2000, 0)
    temperature = fit_temperature(logits, labels)
    assert temperature > 2.0
    # the optimum: softmax confidence equals the accuracy, 0.75 -> T = 5 / log(3)
    assert temperature == pytest.approx(5 / np.log(3), rel=0.05)
    test_logits, test_labels = _overconfident(2000, 1)
    before = expected_calibration_error(softmax(test_logits), test_labels)
    after = expected_calibration_error(softmax(test_logits, temperature), test_labels)
    assert before > 0.2 and after < 0.03
    # scaling never changes the predicted class
    assert (softmax(test_logits).argmax(1) == softmax(test_logits, temperature).argmax(1)).all()


def test_ece_of_a_perfectly_calibrated_predictor() -> None:
    rng = np.random.default_rng(0)
    confidence = rng.uniform(0.5, 1.0, 20000)
    labels = (rng.random(20000) < confidence).astype(int)  # class 1 with that probability
    probabilities = np.stack([1 - confidence, confidence], axis=1)
    assert expected_calibration_error(probabilities, labels) < 0.02


def test_abstention_coverage_and_accuracy() -> None:
    probabilities = np.array([[0.9, 0.1], [0.4, 0.6], [0.2, 0.8], [0.55, 0.45]])
    labels = np.array([0, 0, 1, 1])
    result = abstain(probabilities, labels, 0.75)
    assert result.coverage == 0.5 and result.accuracy == 1.0
    assert abstain(probabilities, labels, 0.5).accuracy == 0.5
    assert abstain(probabilities, labels, 0.99).accuracy is None
    with pytest.raises(ValueError):
        abstain(probabilities, labels, 1.5)
    with pytest.raises(ValueError):
        fit_temperature(np.zeros((0, 2)), np.zeros(0))
