"""M_att: shapes, the target region it attends to, validation, and learning a real cue."""

from __future__ import annotations

from typing import Any

import pytest
import torch

from inon.models.ego_attention import (
    AttentionConfig,
    AttentionError,
    TargetAttentionModel,
    build_attention_model,
    inside_scalars,
)
from inon.train.stacked import stack_models


def test_shapes_and_seeded_initialisation() -> None:
    model = build_attention_model(AttentionConfig(), seed=3)
    relief = torch.randn(5, 6, 32, 32)
    logits = model(relief=relief, color=torch.zeros(5, 4, 48, 64))  # others ignored
    assert logits.shape == (5, 2)
    same = build_attention_model(AttentionConfig(), seed=3)
    assert all(
        torch.equal(a, b) for a, b in zip(model.parameters(), same.parameters(), strict=True)
    )
    assert model.summaries(relief).shape == (5, 4 * AttentionConfig().channels[2])


def test_inside_summaries_read_only_the_target_and_its_mouth() -> None:
    model = build_attention_model(AttentionConfig(), seed=0).eval()
    relief = torch.zeros(1, 6, 32, 32)
    relief[0, 4, 16:32, 16:32] = 1.0  # the footprint
    relief[0, 5, 22:30, 22:30] = 1.0  # its mouth
    width = AttentionConfig().channels[2]
    footprint, mouth, rest = (slice(i * width, (i + 1) * width) for i in range(3))
    far = relief.clone()
    far[0, 2, 0:4, 0:4] = 5.0  # a change beyond the last layer's reach of the target
    base, moved = model.summaries(relief), model.summaries(far)
    assert torch.allclose(base[:, footprint], moved[:, footprint])
    assert torch.allclose(base[:, mouth], moved[:, mouth])
    assert not torch.allclose(base[:, rest], moved[:, rest])
    assert not torch.allclose(base[:, mouth], base[:, footprint])
    closed = relief.clone()
    closed[0, 5] = 0.0  # no mouth: its summary reads 0 whatever the features
    assert torch.all(model.summaries(closed)[:, mouth] == 0)


def test_bad_config_and_input_are_refused() -> None:
    with pytest.raises(AttentionError, match="3 positive widths"):
        two_widths: Any = (4, 4)  # against the declared three, on purpose
        AttentionConfig(channels=two_widths)
    with pytest.raises(AttentionError, match="dropout"):
        AttentionConfig(dropout=1.0)
    with pytest.raises(AttentionError, match=r"relief must be \(N, 6, 32, 32\)"):
        TargetAttentionModel()(relief=torch.zeros(2, 6, 48, 64))


def test_stacked_seeds_learn_where_the_change_is() -> None:
    # Label 1: the change lies inside the outline; 0: beside it. The same total change.
    gen = torch.Generator().manual_seed(0)
    relief = torch.zeros(64, 6, 32, 32)
    labels = torch.arange(64) % 2
    for i in range(64):
        top, left = (
            int(torch.randint(2, 8, (1,), generator=gen)),
            int(torch.randint(2, 20, (1,), generator=gen)),
        )
        relief[i, 4, top : top + 10, left : left + 10] = 1.0
        if labels[i]:
            relief[i, 2, top + 3 : top + 6, left + 3 : left + 6] = -1.0
        else:
            relief[i, 2, top + 12 : top + 15, left + 3 : left + 6] = -1.0
    from inon.train.loop import Examples
    from inon.train.protocol import run_seeds

    examples = Examples({"relief": relief}, labels, torch.arange(64))
    runs = run_seeds(
        lambda s: build_attention_model(AttentionConfig(), s),
        examples,
        {"train": examples},
        seeds=[1, 2],
        epochs=12,
        lr=0.003,
    )
    assert min(h.accuracy["train"][-1] for h in runs.histories) >= 0.95
    assert stack_models([TargetAttentionModel(), TargetAttentionModel()]).n_seeds == 2


def test_change_summaries_read_where_the_grasped_object_changed_the_scan() -> None:
    config = AttentionConfig(change_summaries=True)
    model = build_attention_model(config, seed=0).eval()
    width = config.channels[2]
    relief = torch.zeros(2, 6, 32, 32)
    relief[:, 4, 8:20, 8:20] = 1.0  # the footprint
    relief[0, 2, 10:14, 10:14] = -0.5  # O_G resting on O_T's top (5 cm higher)
    relief[1, 2, 26:30, 10:14] = -0.5  # O_G beside it on the table
    summaries = model.summaries(relief)
    assert summaries.shape == (2, 6 * width)
    on, off = (slice(i * width, (i + 1) * width) for i in (4, 5))
    assert torch.all(summaries[1, on] == 0) and torch.any(summaries[1, off] != 0)
    assert torch.all(summaries[0, off] == 0) and torch.any(summaries[0, on] != 0)
    small = relief.clone()
    small[:, 2] *= 0.1  # a 5 mm change is no cell O_G changed: both summaries read 0
    assert torch.all(model.summaries(small)[:, 4 * width :] == 0)
    # the first four summaries are the default model's, and the seed-stacked form agrees
    default = TargetAttentionModel()
    default.load_state_dict(
        {k: v for k, v in model.state_dict().items() if not k.startswith("hidden.")}
        | {"hidden.weight": model.hidden.weight[:, : 4 * width], "hidden.bias": model.hidden.bias},
    )
    assert torch.allclose(default.summaries(relief), summaries[:, : 4 * width])
    stacked = TargetAttentionModel.stack([model, build_attention_model(config, seed=1).eval()])
    assert torch.allclose(
        stacked.eval_logits({"relief": relief})[0], model(relief=relief), atol=1e-5
    )


def test_inside_share_reads_how_much_of_the_change_lies_in_the_footprint() -> None:
    config = AttentionConfig(inside_share="changed")
    model = build_attention_model(config, seed=0).eval()
    width = config.channels[2]
    relief = torch.zeros(3, 6, 32, 32)
    relief[:, 4, 8:20, 8:20] = 1.0  # the footprint: 144 cells
    relief[0, 2, 10:14, 10:14] = -0.5  # O_G on O_T's top: 16 changed cells, all inside
    relief[1, 2, 26:30, 10:14] = -0.5  # O_G slid off beside it: 16 cells, none inside
    relief[2, 2, 18:22, 10:14] = -0.5  # half on its edge: 8 of 16 inside
    relief[2, 2, 22:26, 10:14] = -0.05  # and 5 mm changes beside it, which are no change
    scalars = inside_scalars(relief[:, None])[:, 0]
    size = torch.log1p(torch.tensor(16 / 144))
    assert torch.allclose(scalars[:, 0], torch.tensor([1.0, 0.0, 0.5]))
    assert torch.allclose(scalars[:, 1], size.expand(3))
    raised = inside_scalars(relief[:, None], raised=True)[:, 0]  # here every change is nearer
    assert torch.equal(raised, scalars)
    knocked = relief[1:2].clone()  # O_G slid off beside O_T, and knocked O_T off 24 cells:
    knocked[0, 2, 8:10, 8:20] = 0.5  # they changed (deeper now), but nothing stands there
    assert torch.allclose(inside_scalars(knocked[:, None])[0, 0, 0], torch.tensor(24 / 40))
    assert torch.allclose(inside_scalars(knocked[:, None], raised=True), raised[1:2, None])
    nothing = torch.zeros(1, 1, 6, 32, 32)  # no footprint and no change: both 0, no NaN
    assert torch.equal(inside_scalars(nothing), torch.zeros(1, 1, 2))
    # the summaries are the default model's, the two scalars follow them and reach the logits
    summaries = model.summaries(relief)
    assert summaries.shape == (3, 4 * width + 2)
    assert torch.equal(summaries[:, 4 * width :], scalars)
    assert model.hidden.in_features == 4 * width + 2
    with torch.no_grad():
        model.hidden.weight[:, : 4 * width] = 0.0  # only the scalars left to read
    logits = model(relief=relief)
    assert not torch.allclose(logits[0], logits[1])
    # and the seed-stacked form, trained or evaluated, computes what each model computes alone
    other = build_attention_model(config, seed=1).eval()
    stacked = TargetAttentionModel.stack([model, other])
    assert torch.allclose(stacked.eval_logits({"relief": relief})[0], logits, atol=1e-5)
    assert torch.allclose(
        stacked.eval_logits({"relief": relief})[1], other(relief=relief), atol=1e-5
    )
    per_seed = torch.stack([relief, relief.flip(0)])  # (S, B, ...): each seed its own batch
    with torch.random.fork_rng(devices=[]):
        trained = stacked.train_logits({"relief": per_seed})
    assert trained.shape == (2, 3, 2)
    assert TargetAttentionModel().hidden.in_features == 4 * width  # "off" by default
    with pytest.raises(AttentionError, match="inside_share must be one of"):
        AttentionConfig(inside_share="yes")
    raised_model = build_attention_model(AttentionConfig(inside_share="raised"), seed=0).eval()
    assert torch.equal(raised_model.summaries(relief)[:, 4 * width :], raised)
