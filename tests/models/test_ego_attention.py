"""M_att: shapes, the target region it attends to, validation, and learning a real cue."""

from __future__ import annotations

import pytest
import torch

from inon.models.ego_attention import (
    AttentionConfig,
    AttentionError,
    TargetAttentionModel,
    build_attention_model,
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
        AttentionConfig(channels=(4, 4))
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
