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
    with pytest.raises(ValueError, match="shift, color_jitter and scale"):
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


def test_scale_zooms_about_the_centre_and_keeps_values() -> None:
    x = torch.arange(32 * 32, dtype=torch.float32).reshape(1, 1, 1, 32, 32)
    batch = {"relief": x.expand(1, 40, 6, 32, 32).clone()}
    out = Augmentation(scale=0.5)(batch, torch.Generator().manual_seed(0))["relief"][0]
    values = set(x.flatten().tolist())
    assert set(out.flatten().tolist()) <= values  # nearest cell: no value made up
    zoomed = [not torch.equal(image[0], x[0, 0, 0]) for image in out]
    assert sum(zoomed) > 30
    # a zoom in repeats cells (fewer distinct values), a zoom out repeats the border
    distinct = [len(set(image[0].flatten().tolist())) for image in out]
    assert min(distinct) < 32 * 32
    assert all(torch.equal(image[0], image[5]) for image in out)  # every channel alike


def test_holes_empty_only_the_depth_channels_in_patches() -> None:
    batch = {"relief": torch.ones(2, 30, 6, 32, 32), "depth": torch.ones(2, 30, 1, 48, 64)}
    out = Augmentation(holes=0.5)(batch, torch.Generator().manual_seed(0))
    relief = out["relief"]
    emptied = relief[:, :, 0] == 0
    assert emptied.any() and not emptied.all()
    assert torch.equal(emptied, relief[:, :, 1] == 0) and torch.equal(emptied, relief[:, :, 2] == 0)
    assert (relief[:, :, 3:] == 1).all()  # colour change, outline and mouth keep theirs
    patches = emptied.reshape(2, 30, 16, 2, 16, 2)
    assert torch.equal(patches.all(5).all(3), patches.any(5).any(3))  # whole 2x2 patches
    shares = emptied.float().mean((2, 3))
    assert shares.max() <= 0.75 and shares.std() > 0.01  # each example its own share
    assert (out["depth"] == 0).any()


def test_scale_and_holes_are_parsed_and_named() -> None:
    parsed = Augmentation.parse("flip,shift=2,scale=0.3,holes=0.2")
    assert parsed == Augmentation(flip=True, shift=2, scale=0.3, holes=0.2)
    assert parsed.describe() == "flip, shift 2, scale 0.3, holes 0.2"
    with pytest.raises(ValueError, match="holes must be in"):
        Augmentation(holes=1.0)
    with pytest.raises(ValueError, match="scale"):
        Augmentation(scale=-0.1)


def test_holes_are_drawn_after_the_flips_and_shifts() -> None:
    gen = torch.Generator().manual_seed(0)
    batch = {"relief": torch.rand(2, 6, 6, 32, 32, generator=gen)}
    plain = Augmentation(flip=True, shift=2)(batch, torch.Generator().manual_seed(3))
    holed = Augmentation(flip=True, shift=2, holes=0.3)(batch, torch.Generator().manual_seed(3))
    # the channels holes leave alone moved exactly as without holes
    assert torch.equal(plain["relief"][:, :, 3:], holed["relief"][:, :, 3:])
    assert not torch.equal(plain["relief"][:, :, :3], holed["relief"][:, :, :3])
