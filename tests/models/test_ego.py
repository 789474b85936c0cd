"""M_ego / M_ego+obj: shapes, seeding, learning, saving and loading."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

import inon.models.ego as ego_module
from inon.models.checkpoint import load_checkpoint, save_checkpoint
from inon.models.ego import (
    EgoConfig,
    EgoModel,
    ModelError,
    StackedEgoModels,
    build_ego_model,
    load_ego_models,
    load_pretrained_encoder,
    save_ego_models,
)
from inon.models.inputs import ModelInputs, model_inputs
from inon.train.loop import Examples

OBJECT_CONFIG = EgoConfig(object_data=True, vision_dim=12, language_dim=7)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _inputs(count: int, seed: int = 0) -> ModelInputs:
    generator = torch.Generator().manual_seed(seed)
    return model_inputs(
        color=torch.rand(count, 4, 48, 64, generator=generator),
        depth=torch.randn(count, 1, 48, 64, generator=generator) * 0.05,
        vision_delta=torch.randn(count, 12, generator=generator),
        language_delta=torch.randn(count, 7, generator=generator),
    )


def test_branch_shapes_are_the_documented_ones() -> None:
    model = EgoModel(EgoConfig())
    assert model.color_net.flat_shape == (32, 2, 3)
    assert model.depth_net.flat_shape == (8, 2, 3)
    inputs = _inputs(3)
    assert model.color_net.conv(inputs["color"]).shape == (3, 32, 2, 3)
    assert model.depth_net.conv(inputs["depth"]).shape == (3, 8, 2, 3)
    assert model.ego_vector(inputs["color"], inputs["depth"]).shape == (3, 64)
    assert model.head.in_features == 64


def test_ego_model_ignores_object_inputs_and_obj_model_concatenates() -> None:
    inputs = _inputs(5)
    ego = build_ego_model(EgoConfig(), seed=1)
    assert torch.equal(ego(**inputs), ego(inputs["color"], inputs["depth"]))
    with_objects = build_ego_model(OBJECT_CONFIG, seed=1)
    assert with_objects.head.in_features == 128
    assert with_objects(**inputs).shape == (5, 2)
    with pytest.raises(ModelError, match="needs vision_delta"):
        with_objects(inputs["color"], inputs["depth"])
    with pytest.raises(ModelError, match="needs the color and depth"):
        ego(depth=inputs["depth"])  # M_att reads the relief alone; M_ego needs both scans


def test_initial_weights_depend_only_on_the_seed_and_leave_global_rng_alone() -> None:
    torch.manual_seed(123)
    expected_next = torch.rand(1)
    torch.manual_seed(123)
    first = build_ego_model(OBJECT_CONFIG, seed=4)
    assert torch.equal(torch.rand(1), expected_next)
    second = build_ego_model(OBJECT_CONFIG, seed=4)
    other = build_ego_model(OBJECT_CONFIG, seed=5)
    for name, value in first.state_dict().items():
        assert torch.equal(value, second.state_dict()[name])
    assert not torch.equal(first.head.weight, other.head.weight)


def test_ego_model_learns_a_depth_change_signal() -> None:
    # Class 1 trials have a raised patch in the depth change, class 0 trials do not.
    generator = torch.Generator().manual_seed(0)
    count = 32
    labels = torch.arange(count) % 2
    depth = torch.randn(count, 1, 48, 64, generator=generator) * 0.01
    depth[labels == 1, :, 20:30, 25:40] += 0.08
    color = torch.rand(count, 4, 48, 64, generator=generator)
    model = build_ego_model(EgoConfig(), seed=2)
    optimiser = torch.optim.Adam(model.parameters(), lr=0.01)
    for _ in range(100):
        loss = torch.nn.functional.cross_entropy(model(color, depth), labels)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    model.eval()
    with torch.no_grad():
        accuracy = (model(color, depth).argmax(1) == labels).float().mean()
    assert accuracy == 1.0


def test_save_and_load_round_trip(tmp_path: Path) -> None:
    models = {"in": build_ego_model(OBJECT_CONFIG, 1), "on": build_ego_model(OBJECT_CONFIG, 2)}
    encoders = {"vision": "resnet-test", "language": "glove-test"}
    save_ego_models(
        tmp_path / "m",
        models,
        encoders=encoders,
        manifest_sha256="abc",
        metadata={"seed": 1},
        extra_tensors={"extra": {"x": torch.ones(2)}},
    )
    loaded = load_ego_models(tmp_path / "m", expect_encoders=encoders, expect_manifest_sha256="abc")
    assert loaded.config == OBJECT_CONFIG
    assert loaded.encoders == encoders and loaded.metadata == {"seed": 1}
    inputs = _inputs(4)
    for relation, model in models.items():
        model.eval()
        assert torch.equal(loaded.models[relation](**inputs), model(**inputs))
        assert not loaded.models[relation].training
    assert sorted(p.name for p in (tmp_path / "m").iterdir()) == [
        "extra.safetensors",
        "in.safetensors",
        "on.safetensors",
    ]
    # Saving fewer relations into the folder leaves one consistent set, not a stale "in".
    save_ego_models(tmp_path / "m", {"on": models["on"]}, encoders=encoders)
    assert set(load_ego_models(tmp_path / "m").models) == {"on"}


def test_loading_with_other_encoders_or_data_is_refused(tmp_path: Path) -> None:
    save_ego_models(
        tmp_path,
        {"on": build_ego_model(OBJECT_CONFIG, 1)},
        encoders={"vision": "resnet152", "language": "glove"},
        manifest_sha256="abc",
    )
    with pytest.raises(ModelError, match="vision encoder 'resnet152'.*'efficientnet'"):
        load_ego_models(tmp_path, expect_encoders={"vision": "efficientnet"})
    with pytest.raises(ModelError, match="manifest sha256 abc"):
        load_ego_models(tmp_path, expect_manifest_sha256="def")


def test_newer_or_broken_folders_give_clear_errors(tmp_path: Path) -> None:
    model = build_ego_model(EgoConfig(), 1)
    save_ego_models(tmp_path, {"in": model})
    weights = tmp_path / "in.safetensors"
    _, meta = load_checkpoint(weights)
    saved = {k: v for k, v in meta.items() if k not in ("format", "inon_version")}

    save_checkpoint(weights, model.state_dict(), saved | {"format_version": 99})
    with pytest.raises(ModelError, match="newer than this inon"):
        load_ego_models(tmp_path)

    narrower = saved | {"architecture": saved["architecture"] | {"channels": 4}}
    save_checkpoint(weights, model.state_dict(), narrower)
    with pytest.raises(ModelError, match="do not fit the saved architecture"):
        load_ego_models(tmp_path)

    save_checkpoint(weights, model.state_dict(), saved | {"relations": ["in", "on"]})
    with pytest.raises(ModelError, match="save the models again"):
        load_ego_models(tmp_path)

    weights.write_bytes(b"not safetensors")
    with pytest.raises(ModelError, match="not an inon checkpoint"):
        load_ego_models(tmp_path)

    with pytest.raises(ModelError, match="not a saved inon model folder"):
        load_ego_models(tmp_path / "absent")


def test_saving_refuses_mixed_architectures_and_unnamed_encoders(tmp_path: Path) -> None:
    mixed = {"in": build_ego_model(EgoConfig(), 1), "on": build_ego_model(OBJECT_CONFIG, 1)}
    with pytest.raises(ModelError, match="share one architecture"):
        save_ego_models(tmp_path, mixed)
    with pytest.raises(ModelError, match="encoder names"):
        save_ego_models(tmp_path, {"on": build_ego_model(OBJECT_CONFIG, 1)})
    assert not list(tmp_path.iterdir())  # nothing written


def test_pretrained_encoder_weights_are_copied() -> None:
    source = build_ego_model(OBJECT_CONFIG, seed=7)
    target = build_ego_model(OBJECT_CONFIG, seed=8)
    assert source.object_encoder is not None and target.object_encoder is not None
    load_pretrained_encoder(target, source.object_encoder.state_dict())
    for name, value in source.object_encoder.state_dict().items():
        assert torch.equal(target.object_encoder.state_dict()[name], value)
    assert not torch.equal(source.head.weight, target.head.weight)
    with pytest.raises(ModelError, match="no object-data layers"):
        load_pretrained_encoder(build_ego_model(EgoConfig(), 1), {})


def test_stacked_models_compute_what_each_model_computes() -> None:
    models = [build_ego_model(OBJECT_CONFIG, seed).eval() for seed in (1, 2, 3)]
    stacked = EgoModel.stack(models)
    inputs = _inputs(5)
    with torch.no_grad():
        together = stacked.eval_logits(inputs)
        alone = torch.stack([model(**inputs) for model in models])
    torch.testing.assert_close(together, alone, atol=1e-6, rtol=1e-5)
    assert [name for name, _ in stacked.named_parameters()] == [
        name for name, _ in models[0].named_parameters()
    ]
    reloaded = EgoModel(OBJECT_CONFIG).eval()
    reloaded.load_state_dict(stacked.state_dict_of(1))
    torch.testing.assert_close(reloaded(**inputs), alone[1])
    # Training: each seed sees its own batch (M_ego has no dropout, so train == eval here).
    ego_models = [build_ego_model(EgoConfig(), seed) for seed in (4, 5)]
    ego_stacked = EgoModel.stack(ego_models)
    batches = [_inputs(3, seed=10), _inputs(3, seed=11)]
    per_seed = {k: torch.stack([b[k] for b in batches]) for k in ("color", "depth")}
    with torch.no_grad():
        torch.testing.assert_close(
            ego_stacked.train_logits(per_seed),
            torch.stack([m(**b) for m, b in zip(ego_models, batches, strict=True)]),
            atol=1e-6,
            rtol=1e-5,
        )


def test_seeds_trained_together_follow_their_solo_runs() -> None:
    from inon.train.protocol import run_seeds

    inputs = _inputs(24, seed=3)
    labels = torch.arange(24) % 2
    inputs["depth"][labels == 1, :, 10:20, 10:30] += 0.1
    examples = Examples(inputs, labels, torch.arange(24) // 3)

    def build(seed: int) -> EgoModel:
        return build_ego_model(EgoConfig(), seed)  # no dropout: runs are deterministic

    together = run_seeds(build, examples, {"dev": examples}, [1, 2], epochs=2)
    alone = run_seeds(build, examples, {"dev": examples}, [2], epochs=2)
    torch.testing.assert_close(
        torch.tensor(together.histories[1].train_loss),
        torch.tensor(alone.histories[0].train_loss),
        atol=1e-3,
        rtol=1e-3,
    )
    assert together.histories[1].accuracy["dev"] == alone.histories[0].accuracy["dev"]


def test_stacked_zero_ego_input_shortcut_is_exact(monkeypatch: pytest.MonkeyPatch) -> None:
    """Rows without egocentric input feed zeros broadcast over the examples
    (`Examples.zeroed`): the stacked model computes the branch once and broadcasts it; outputs
    and gradients equal each single model's per-example ones."""
    models = [build_ego_model(OBJECT_CONFIG, seed).eval() for seed in (1, 2)]
    examples = Examples(_inputs(6), torch.zeros(6, dtype=torch.long), torch.arange(6))
    inputs = examples.zeroed(["color", "depth"]).inputs
    assert inputs["color"].stride(0) == 0 and not inputs["color"].any()
    batches: list[int] = []
    real_conv_pool = ego_module.conv_pool

    def counting(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        batches.append(x.shape[1])
        return real_conv_pool(x, weight, bias)

    monkeypatch.setattr(ego_module, "conv_pool", counting)
    stacked = EgoModel.stack(models)
    assert isinstance(stacked, StackedEgoModels)  # not the attention detector's stack
    logits = stacked.eval_logits(inputs)  # dropout off, gradients on
    assert batches == [1] * 6  # 3 layers x 2 branches, each on one image
    monkeypatch.setattr(ego_module, "conv_pool", real_conv_pool)
    logits.sum().backward()
    params = dict(stacked.named_parameters())
    for index, model in enumerate(models):
        single = model(**inputs)
        torch.testing.assert_close(logits[index], single)
        single.sum().backward()
        for name, param in model.named_parameters():
            stacked_grad = params[name].grad
            assert stacked_grad is not None, name
            grad = stacked.single_layout(name, stacked_grad[index])
            torch.testing.assert_close(grad, param.grad, msg=name)


GEOMETRY_CONFIG = EgoConfig(object_data=True, vision_dim=12, language_dim=7, geometry_dim=5)


def test_geometry_feeds_the_object_encoder_and_stacks_exactly(tmp_path: Path) -> None:
    """M_ego+obj with G: the pair's geometry enters the object-data encoder's physical branch
    (its output changes with G); the stacked seeds compute what each model computes; a save
    keeps geometry_dim."""
    models = [build_ego_model(GEOMETRY_CONFIG, seed).eval() for seed in (1, 2)]
    inputs = _inputs(4) | {
        "geometry": torch.randn(4, 5, generator=torch.Generator().manual_seed(3))
    }
    with torch.no_grad():
        alone = torch.stack([model(**inputs) for model in models])
        moved = models[0](**(inputs | {"geometry": inputs["geometry"] + 1.0}))
        together = EgoModel.stack(models).eval_logits(inputs)
    assert not torch.allclose(moved, alone[0])
    torch.testing.assert_close(together, alone, atol=1e-6, rtol=1e-5)
    with pytest.raises(ValueError, match="geometry input of width 5"):
        models[0](**_inputs(4))
    with pytest.raises(ModelError, match="needs object data"):
        EgoConfig(geometry_dim=5)
    save_ego_models(tmp_path, {"in": models[0]}, encoders={"vision": "v", "language": "l"})
    loaded = load_ego_models(tmp_path)
    assert loaded.models["in"].config.geometry_dim == 5


def test_a_wide_attention_model_saves_its_widths_and_loads_back(tmp_path: Path) -> None:
    wide = EgoConfig(detector="attention", attention_widths=(4, 6, 6, 10))
    models = {"in": build_ego_model(wide, 1), "on": build_ego_model(wide, 2)}
    attention = models["in"].attention
    assert attention is not None and attention.config.channels == (4, 6, 6)
    assert attention.config.hidden == 10
    save_ego_models(tmp_path / "m", models)
    loaded = load_ego_models(tmp_path / "m")
    assert loaded.config == wide
    relief = torch.rand(3, 6, 32, 32, generator=torch.Generator().manual_seed(0))
    for relation, model in models.items():
        model.eval()
        assert torch.equal(loaded.models[relation](relief=relief), model(relief=relief))
    _, meta = load_checkpoint(tmp_path / "m" / "in.safetensors")
    assert meta["architecture"]["attention_widths"] == [4, 6, 6, 10]


def test_an_attention_model_of_its_own_widths_saves_no_widths(tmp_path: Path) -> None:
    plain = EgoConfig(detector="attention")
    save_ego_models(tmp_path / "m", {"in": build_ego_model(plain, 1)})
    _, meta = load_checkpoint(tmp_path / "m" / "in.safetensors")
    assert "attention_widths" not in meta["architecture"]  # read as before the setting was
    assert load_ego_models(tmp_path / "m").config == plain


def test_attention_widths_are_refused_for_m_ego_and_when_not_four_positive() -> None:
    with pytest.raises(ModelError, match="attention_widths are M_att's"):
        EgoConfig(attention_widths=(4, 6, 6, 10))
    with pytest.raises(ModelError, match="four positive widths"):
        EgoConfig(detector="attention", attention_widths=(4, 0, 6, 10))
