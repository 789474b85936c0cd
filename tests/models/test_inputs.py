"""The one builder of the models' inputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from inon.models.inputs import INPUT_NAMES, ModelInputError, model_inputs


def test_a_batch_holds_the_given_inputs_in_the_models_order() -> None:
    rows = 3
    batch = model_inputs(
        language_delta=np.zeros((rows, 50), np.float32),
        relief=np.zeros((rows, 4, 32, 32), np.float32),
        color=np.zeros((rows, 4, 48, 64), np.float32),
    )
    assert list(batch) == ["color", "relief", "language_delta"]
    assert [name for name in INPUT_NAMES if name in batch] == list(batch)
    assert all(tensor.dtype == torch.float32 for tensor in batch.values())


def test_a_float32_array_is_shared_and_another_becomes_float32() -> None:
    vision = np.arange(6, dtype=np.float32).reshape(2, 3)
    language = np.arange(4, dtype=np.float64).reshape(2, 2) / 3
    batch = model_inputs(vision_delta=vision, language_delta=language)
    vision[0, 0] = 42.0  # the tensor is the array's memory: features are not copied
    assert batch["vision_delta"][0, 0].item() == 42.0
    assert batch["language_delta"].dtype == torch.float32
    np.testing.assert_array_equal(batch["language_delta"].numpy(), language.astype(np.float32))
    strided = np.zeros((4, 3), np.float32)[::2]  # not C-contiguous
    assert model_inputs(geometry=strided)["geometry"].is_contiguous()


def test_tensors_pass_as_they_are_when_float32() -> None:
    color = torch.rand(2, 4, 48, 64)
    assert model_inputs(color=color)["color"] is color


def test_unequal_rows_and_scalars_are_refused_naming_the_inputs() -> None:
    with pytest.raises(
        ModelInputError, match=r"unequal numbers of rows: \{'color': 2, 'prior': 3\}"
    ):
        model_inputs(color=np.zeros((2, 4, 48, 64), np.float32), prior=np.zeros((3, 2), np.float32))
    with pytest.raises(ModelInputError, match="'prior' has no rows"):
        model_inputs(prior=np.array(1.0, np.float32))
