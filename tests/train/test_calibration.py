from __future__ import annotations

import numpy as np
import pytest
import torch

from inon.train.calibration import (
    abstain,
    calibrate,
    expected_calibration_error,
    fit_temperature,
    softmax,
)
from inon.train.loop import Examples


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


class _Logits(torch.nn.Module):
    """A 'model' whose logits are its input (so the dev fold's separability is chosen)."""

    def forward(self, logits: torch.Tensor) -> torch.Tensor:
        return logits


def _examples(logits: np.ndarray, labels: np.ndarray) -> Examples:
    n = len(labels)
    return Examples(
        {"logits": torch.as_tensor(logits, dtype=torch.float32)},
        torch.as_tensor(labels, dtype=torch.int64),
        torch.arange(n),
    )


def test_a_dev_fold_the_model_gets_all_right_is_not_calibrated() -> None:
    """Before, T ran to the clamp (0.001): every answer read 0 or 1, wrong ones on test too
    (a user's 4-pair dev fold gave p_in 1.0 on test pairs the model got wrong)."""
    labels = np.array([0, 1, 1, 0])
    right = np.where(labels[:, None] == np.arange(2), 2.0, -2.0)
    test_logits, test_labels = _overconfident(200, 2)
    calibration = calibrate(
        _Logits(), _examples(right, labels), _examples(test_logits, test_labels)
    )
    assert calibration.temperature == 1.0 and calibration.fitted_on is None
    assert calibration.note is not None and "every dev example right" in calibration.note
    # one dev example wrong: a temperature fits, and it is not the clamp
    wrong = right.copy()
    wrong[0] = wrong[0, ::-1]
    fitted = calibrate(_Logits(), _examples(wrong, labels), _examples(test_logits, test_labels))
    assert fitted.fitted_on == "dev trials" and 1e-3 < fitted.temperature < 1e3


def test_a_temperature_at_its_clamp_is_not_applied() -> None:
    """Dev answers no better than chance: the NLL falls as T grows, T reached 1000 and every
    answer read .50003 while the model said it was calibrated."""
    labels = np.array([0, 1] * 20)
    chance = np.tile(np.array([[3.0, -3.0], [3.0, -3.0]]), (20, 1))  # always "no", half wrong
    chance[::4] = chance[::4, ::-1]  # and some "yes", as wrong as right
    test_logits, test_labels = _overconfident(200, 3)
    calibration = calibrate(
        _Logits(), _examples(chance, labels), _examples(test_logits, test_labels)
    )
    assert calibration.temperature == 1.0 and calibration.fitted_on is None
    assert calibration.note is not None and "reached its bound" in calibration.note
    assert calibration.ece_test_before == calibration.ece_test_after


def test_the_dev_ece_before_and_after_is_recorded_and_the_report_says_when_it_rose() -> None:
    from inon.records import Calibration
    from inon.report.sections import _ece_remark

    labels = np.array([0, 1, 1, 0, 1, 0])
    logits = np.array([[2.0, -2.0], [-1.0, 1.0], [1.5, -1.5], [0.5, -0.5], [-3, 3], [1, -1]])
    test_logits, test_labels = _overconfident(100, 6)
    calibration = calibrate(
        _Logits(), _examples(logits, labels), _examples(test_logits, test_labels)
    )
    assert calibration.fitted_on == "dev trials"
    assert calibration.ece_dev_before is not None and calibration.ece_dev_after is not None
    again = Calibration.from_json(calibration.to_json())
    assert (again.ece_dev_before, again.ece_dev_after) == (
        calibration.ece_dev_before,
        calibration.ece_dev_after,
    )
    rose = Calibration(1.5, "dev trials", 0.01, 0.02, None, None, 0.03, 0.04)
    assert "raised the dev ECE" in _ece_remark(rose) and "raised the test ECE" in _ece_remark(rose)
    fell = Calibration(1.5, "dev trials", 0.02, 0.01, None, None, 0.04, 0.03)
    assert _ece_remark(fell) == ""
