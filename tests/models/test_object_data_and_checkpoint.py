"""The object-data model's architecture, the baselines, and checkpoints."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from inon.models.baselines import majority_accuracy, majority_class, random_accuracies
from inon.models.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from inon.models.inputs import model_inputs
from inon.models.object_data import ObjectDataClassifier, ObjectPairEncoder


def test_architecture_is_the_papers() -> None:
    encoder = ObjectPairEncoder(1280, 50)
    linears = [m for m in encoder.vision if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(1280, 64), (64, 64)]
    assert encoder.vision[2].p == 0.3
    encoder.eval()
    v, lang = torch.randn(4, 1280), torch.randn(4, 50)
    torch.testing.assert_close(encoder(v, lang), encoder.vision(v) * encoder.language(lang))
    assert ObjectDataClassifier(1280, 50)(v, lang).shape == (4, 2)
    with pytest.raises(ValueError):
        ObjectPairEncoder(0, 50)


def test_native_stack_matches_the_single_models() -> None:
    models = []
    for seed in (1, 2):
        torch.manual_seed(seed)
        models.append(ObjectDataClassifier(16, 6).eval())
    stacked = ObjectDataClassifier.stack(models)
    inputs = model_inputs(vision_delta=torch.randn(5, 16), language_delta=torch.randn(5, 6))
    logits = stacked.eval_logits(inputs)
    for s, model in enumerate(models):
        torch.testing.assert_close(logits[s], model(**inputs))
        restored = ObjectDataClassifier(16, 6)
        restored.load_state_dict(stacked.state_dict_of(s))
        torch.testing.assert_close(restored.eval()(**inputs), model(**inputs))


def test_baselines() -> None:
    assert majority_class(np.array([1, 1, 0])) == 1
    assert majority_class(np.array([1, 0])) == 0  # a tie goes to no
    assert majority_accuracy(np.array([0, 0, 1]), np.array([0, 1, 1, 1])) == 0.25
    rand = random_accuracies(np.zeros(1000, dtype=int), [1, 2, 3])
    assert len(rand) == 3 and all(0.45 < r < 0.55 for r in rand)
    assert rand == random_accuracies(np.zeros(1000, dtype=int), [1, 2, 3])


def test_checkpoint_round_trip_and_mismatch(tmp_path: Path) -> None:
    model = ObjectDataClassifier(8, 4)
    path = tmp_path / "m.safetensors"
    encoders = {"vision": "efficientnet-lite0/object", "language": "glove-6b-50d"}
    save_checkpoint(path, model.state_dict(), {"encoders": encoders, "relation": "in"})
    state, meta = load_checkpoint(path, expect={"encoders": encoders})
    assert meta["relation"] == "in" and meta["format"] == "inon-checkpoint"
    restored = ObjectDataClassifier(8, 4)
    restored.load_state_dict(state)
    with pytest.raises(CheckpointError, match="made with encoders"):
        load_checkpoint(path, expect={"encoders": {"vision": "resnet152", "language": "glove"}})
    (tmp_path / "junk.safetensors").write_bytes(b"\x00" * 20)
    with pytest.raises(CheckpointError, match="junk.safetensors"):
        load_checkpoint(tmp_path / "junk.safetensors")
    with pytest.raises(CheckpointError, match="cannot read"):
        load_checkpoint(tmp_path / "absent.safetensors")


def test_a_damaged_checkpoint_header_is_a_short_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.safetensors"
    header = b'{"w": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]}, ' + b"x" * 24_000
    path.write_bytes(len(header).to_bytes(8, "little") + header + b"\0" * 8)
    with pytest.raises(CheckpointError) as error:
        load_checkpoint(path)
    message = str(error.value)
    assert str(path) in message and len(message) < 600 and "\n" not in message
