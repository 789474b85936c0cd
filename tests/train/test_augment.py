"""Training-time augmentation: each example's flip, shift and jitter, all inputs together."""

from __future__ import annotations

import pytest
import torch

from inon.train.augment import Augmentation
from inon.train.loop import Examples
from inon.train.protocol import run_seeds


def _batch(seeds: int = 2, batch: int = 3) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(0)
    return {
        "color": torch.rand(seeds, batch, 4, 48, 64, generator=gen),
        "depth": torch.rand(seeds, batch, 1, 48, 64, generator=gen),
        "vision_delta": torch.rand(seeds, batch, 7, generator=gen),
    }


def test_default_changes_nothing() -> None:
    batch = _batch()
    assert Augmentation()(batch, torch.Generator()) is batch
    assert Augmentation().describe() == "none"


def test_flip_moves_every_image_input_of_an_example_together() -> None:
    batch = _batch(seeds=4, batch=8)
    out = Augmentation(flip=True)(batch, torch.Generator().manual_seed(1))
    flipped_color = (out["color"] == batch["color"].flip(-1)).flatten(2).all(-1)
    kept_color = (out["color"] == batch["color"]).flatten(2).all(-1)
    flipped_depth = (out["depth"] == batch["depth"].flip(-1)).flatten(2).all(-1)
    assert (flipped_color | kept_color).all() and flipped_color.any() and kept_color.any()
    assert torch.equal(flipped_color, flipped_depth)
    assert out["vision_delta"] is batch["vision_delta"]  # not an image


def test_shift_moves_content_and_repeats_the_border() -> None:
    x = torch.arange(48 * 64, dtype=torch.float32).reshape(1, 1, 1, 48, 64)
    batch = {"depth": x.expand(1, 50, 1, 48, 64).clone()}
    out = Augmentation(shift=2)(batch, torch.Generator().manual_seed(0))["depth"][0, :, 0]
    for image in out:
        # a whole-cell shift: some (dy, dx) in [-2, 2] maps the interior exactly
        matches = [
            (dy, dx)
            for dy in range(-2, 3)
            for dx in range(-2, 3)
            if torch.equal(image[4:-4, 4:-4], x[0, 0, 0, 4 - dy : 44 - dy, 4 - dx : 60 - dx])
        ]
        assert len(matches) == 1
    assert len({tuple(image[10, 10:12].tolist()) for image in out}) > 5


def test_color_jitter_keeps_chromaticity_summing_to_one() -> None:
    batch = _batch()
    batch["color"][:, :, :3] /= batch["color"][:, :, :3].sum(2, keepdim=True)
    out = Augmentation(color_jitter=0.1)(batch, torch.Generator().manual_seed(0))["color"]
    assert torch.allclose(out[:, :, :3].sum(2), torch.ones(2, 3, 48, 64), atol=1e-5)
    assert not torch.equal(out, batch["color"])
    assert torch.equal(_batch()["depth"], batch["depth"])


def test_negative_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="shift and color_jitter"):
        Augmentation(shift=-1)


def test_run_seeds_trains_on_augmented_batches_only() -> None:
    seen: list[torch.Tensor] = []

    def augment(batch: dict[str, torch.Tensor], gen: torch.Generator) -> dict[str, torch.Tensor]:
        seen.append(batch["x"])
        return {"x": batch["x"] + 100.0}

    class Probe(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.linear = torch.nn.Linear(1, 2)
            self.inputs: list[torch.Tensor] = []

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.linear(x)

    examples = Examples(
        {"x": torch.zeros(6, 1)}, torch.zeros(6, dtype=torch.int64), torch.arange(6)
    )
    runs = run_seeds(
        lambda s: Probe(),
        examples,
        {"dev": examples},
        seeds=[1, 2],
        epochs=2,
        batch_size=3,
        augment=augment,
    )
    assert len(seen) == 4 and all(b.shape == (2, 3, 1) for b in seen)
    assert len(runs.histories[0].accuracy["dev"]) == 2


def test_parse_reads_the_cli_form_and_refuses_anything_else() -> None:
    assert Augmentation.parse("none") == Augmentation()
    assert Augmentation.parse("flip, shift=2,jitter=0.1") == Augmentation(True, 2, 0.1)
    for bad in ("flop", "shift=", "shift=two", "jitter=-1", "shift=-2"):
        with pytest.raises(ValueError):
            Augmentation.parse(bad)


def test_a_train_config_names_its_augmentation_only_when_on() -> None:
    from inon.experiments.engine.config import TrainConfig

    assert "augmentation" not in TrainConfig().as_dict()
    assert "augmentation" not in TrainConfig(augmentation=Augmentation()).as_dict()
    on = TrainConfig(augmentation=Augmentation(flip=True, shift=2))
    assert on.as_dict()["augmentation"] == "flip, shift 2"
