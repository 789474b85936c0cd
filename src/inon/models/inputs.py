"""The models' inputs: the names every model reads, and the one builder of a batch.

A batch is a mapping from an input's name to an (N, ...) float32 tensor, a row per example
(`ModelInputs`). Each model reads the names it needs: M_ego (`inon.models.ego`) the colour
and depth deltas and the object deltas, M_att (`inon.models.ego_attention`) the relief
window, the object-data models (`inon.models.object_data`) the object deltas and the physical
inputs. Training, evaluation, the predictor, the tests and the benchmarks all build it with
`model_inputs`, so a name is spelled, typed and checked in one place.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
import torch

from inon.errors import InonError

InputName = Literal[
    "color", "depth", "relief", "vision_delta", "language_delta", "geometry", "prior"
]
# In this order in every batch (the order the models were first trained with).
INPUT_NAMES: tuple[InputName, ...] = get_args(InputName)
SCAN_INPUTS: tuple[InputName, ...] = ("color", "depth", "relief")
OBJECT_INPUTS: tuple[InputName, ...] = ("vision_delta", "language_delta")
PHYSICAL_INPUTS: tuple[InputName, ...] = ("geometry", "prior")

ModelInputs = dict[str, torch.Tensor]
Array = np.ndarray | torch.Tensor


class ModelInputError(InonError):
    """Model inputs that do not make a batch (a scalar, or unequal numbers of rows)."""


def model_inputs(
    *,
    color: Array | None = None,
    depth: Array | None = None,
    relief: Array | None = None,
    vision_delta: Array | None = None,
    language_delta: Array | None = None,
    geometry: Array | None = None,
    prior: Array | None = None,
) -> ModelInputs:
    """The given inputs as one batch, in `INPUT_NAMES` order; the ones not given are left out.

    color, depth: (N, 3 | 1, H, W) scan deltas (`inon.features.rgbd`); relief: (N, C, W, W)
    M_att's windows (`inon.features.relief`); vision_delta, language_delta: (N, D) O_G minus
    O_T (`ObjectEmbeddings.pair_deltas`); geometry, prior: (N, D) the physical rows' inputs.
    Each becomes float32 (the models' weights are float32) and all must have the same N. A
    float32 C-contiguous numpy array is shared with its tensor, not copied."""
    given: dict[InputName, Array | None] = {
        "color": color,
        "depth": depth,
        "relief": relief,
        "vision_delta": vision_delta,
        "language_delta": language_delta,
        "geometry": geometry,
        "prior": prior,
    }
    batch: ModelInputs = {}
    for name in INPUT_NAMES:
        value = given[name]
        if value is None:
            continue
        if value.ndim < 1:
            raise ModelInputError(f"model input {name!r} has no rows (a scalar)")
        if isinstance(value, torch.Tensor):
            batch[name] = value.to(torch.float32)
        else:
            batch[name] = torch.from_numpy(np.ascontiguousarray(value, np.float32))
    rows = {name: len(tensor) for name, tensor in batch.items()}
    if len(set(rows.values())) > 1:
        raise ModelInputError(f"model inputs have unequal numbers of rows: {rows}")
    return batch


def scan_inputs(
    color: Array | None,
    depth: Array | None,
    relief: Array | None,
    object_deltas: tuple[Array, Array] | None = None,
) -> ModelInputs:
    """A detector's batch: the scan inputs it reads (None: not read) and, for a model with
    object data, the pairs' (vision, language) deltas as `ObjectEmbeddings.pair_deltas`
    gives them."""
    vision, language = (None, None) if object_deltas is None else object_deltas
    return model_inputs(
        color=color, depth=depth, relief=relief, vision_delta=vision, language_delta=language
    )
