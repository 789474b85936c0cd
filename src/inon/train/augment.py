"""Training-time augmentation of the egocentric image inputs: flips, shifts, colour jitter,
zoom and depth holes.

Applied to each training batch (`run_seeds(augment=...)`), never to what is evaluated. Every
example draws its own flip, shift and jitter from the run's generator, and one draw moves all
image inputs of that example together (a flipped colour map with an unflipped depth map
would be a scene that never was).

- flip: left-right. The survey camera sits on the target's symmetry plane (x = 0), so a
  mirrored scene is as likely as the scene.
- shift: up to `shift` cells in each direction (the arm's placement and the survey pose's
  repeatability), the border cells repeated into the gap.
- colour jitter: a gain of 1 + N(0, sigma) on the colour-change channels (and on each of
  the post scan's chromaticities, renormalised to sum to 1), as exposure and white balance
  vary from trial to trial.
- scale: a zoom about the image's centre by a factor drawn log-uniformly in
  [1 / (1 + scale), 1 + scale] (nearest cell, borders repeated), as a camera nearer or farther
  than the survey pose sees the scene; heights and depth changes keep their values.
- holes: up to `holes` of the 2x2-cell patches lose their depth (each example draws its share
  uniformly from [0, holes]): the depth-derived channels read 0 there, as a cell without valid
  depth does (`inon.features.relief`), the way shiny and clear surfaces and IR shadows leave
  real depth maps; the outline, mouth and colour channels keep theirs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor
from torch.nn import functional

from inon._tensor import is_broadcast

IMAGE_KEYS = ("color", "depth", "relief")
# The channels a colour gain applies to, by input (inon.features.rgbd and .relief).
CHROMA_CHANNELS = {"color": (0, 1, 2)}
COLOR_CHANGE_CHANNEL = {"color": 3, "relief": 3}
# The channels a depth hole empties, by input: M_ego's depth change; M_att's relief before
# and after and its depth change (`inon.features.relief.CHANNEL_NAMES`).
DEPTH_CHANNELS = {"depth": (0,), "relief": (0, 1, 2)}
HOLE_PATCH = 2  # cells: a hole's side


@dataclass(frozen=True)
class Augmentation:
    """What to vary; the default changes nothing."""

    flip: bool = False
    shift: int = 0  # cells, each direction
    color_jitter: float = 0.0  # sigma of the gain
    scale: float = 0.0  # zoom factors in [1 / (1 + scale), 1 + scale]
    holes: float = 0.0  # the most of an example's patches that lose their depth

    def __post_init__(self) -> None:
        if self.shift < 0 or self.color_jitter < 0 or self.scale < 0:
            raise ValueError(
                f"shift, color_jitter and scale must be >= 0, got {self.shift}, "
                f"{self.color_jitter}, {self.scale}"
            )
        if not 0.0 <= self.holes < 1.0:
            raise ValueError(f"holes must be in [0, 1), got {self.holes}")

    @property
    def active(self) -> bool:
        return (
            self.flip or self.shift > 0 or self.color_jitter > 0 or self.scale > 0 or self.holes > 0
        )

    @classmethod
    def parse(cls, text: str) -> Augmentation:
        """'none', or comma-separated 'flip', 'shift=N' (cells), 'jitter=SIGMA', 'scale=F',
        'holes=P'."""
        options: dict[str, object] = {}
        for part in (p.strip() for p in text.split(",")):
            name, _, value = part.partition("=")
            try:
                if part in ("", "none"):
                    continue
                if part == "flip":
                    options["flip"] = True
                elif name == "shift" and value:
                    options["shift"] = int(value)
                elif name == "jitter" and value:
                    options["color_jitter"] = float(value)
                elif name in ("scale", "holes") and value:
                    options[name] = float(value)
                else:
                    raise ValueError(part)
            except ValueError:
                raise ValueError(
                    f"augmentation must be 'none' or comma-separated 'flip', 'shift=N', "
                    f"'jitter=SIGMA', 'scale=F', 'holes=P'; cannot read {part!r}"
                ) from None
        return cls(**options)  # type: ignore[arg-type]

    def describe(self) -> str:
        parts = (["flip"] if self.flip else []) + ([f"shift {self.shift}"] if self.shift else [])
        parts += [f"colour jitter {self.color_jitter:g}"] if self.color_jitter else []
        parts += [f"scale {self.scale:g}"] if self.scale else []
        parts += [f"holes {self.holes:g}"] if self.holes else []
        return ", ".join(parts) or "none"

    def __call__(self, inputs: dict[str, Tensor], generator: torch.Generator) -> dict[str, Tensor]:
        """Inputs (S, B, ...) of one training batch -> the same, augmented (new tensors)."""
        images = {k: v for k, v in inputs.items() if k in IMAGE_KEYS and not is_broadcast(v, 1)}
        if not self.active or not images:
            return inputs
        lead = next(iter(images.values())).shape[:2]  # (S, B)
        count = int(lead[0] * lead[1])
        flips = torch.rand(count, generator=generator) < 0.5 if self.flip else None
        offsets = (
            torch.randint(-self.shift, self.shift + 1, (2, count), generator=generator)
            if self.shift
            else None
        )
        gains = (
            1.0 + self.color_jitter * torch.randn(count, 4, generator=generator)
            if self.color_jitter
            else None
        )
        # drawn after the draws above, so that a setting without scale or holes draws as before
        zooms = (
            torch.exp(math.log1p(self.scale) * (2 * torch.rand(count, generator=generator) - 1))
            if self.scale
            else None
        )
        hole_rates = self.holes * torch.rand(count, generator=generator) if self.holes else None
        hole_draws: dict[tuple[int, ...], Tensor] = {}  # one hole map per image size
        out = dict(inputs)
        for key, value in images.items():
            x = value.reshape(count, *value.shape[2:])
            if flips is not None:
                x = torch.where(flips[:, None, None, None], x.flip(-1), x)
            if offsets is not None:
                x = _shift(x, offsets, self.shift)
            if gains is not None:
                x = _jitter(key, x, gains)
            if zooms is not None:
                x = _zoom(x, zooms)
            if hole_rates is not None and key in DEPTH_CHANNELS:
                size = tuple(x.shape[-2:])
                if size not in hole_draws:
                    hole_draws[size] = _hole_map(hole_rates, size, generator)
                x = _empty(x, hole_draws[size], DEPTH_CHANNELS[key])
            out[key] = x.reshape(value.shape)
        return out


def _zoom(x: Tensor, factors: Tensor) -> Tensor:
    """(N, C, H, W) zoomed about the centre by factors (N,) (> 1: nearer), nearest cell,
    borders repeated."""
    n = x.shape[0]
    theta = torch.zeros(n, 2, 3, dtype=x.dtype)
    theta[:, 0, 0] = theta[:, 1, 1] = (1.0 / factors).to(x.dtype)
    grid = functional.affine_grid(theta, list(x.shape), align_corners=False)
    return functional.grid_sample(
        x, grid, mode="nearest", padding_mode="border", align_corners=False
    )


def _hole_map(rates: Tensor, size: tuple[int, ...], generator: torch.Generator) -> Tensor:
    """Each example's holes (N, 1, H, W) bool: HOLE_PATCH-square patches, each a hole with
    its example's rate."""
    height, width = size
    patches = (-(-height // HOLE_PATCH), -(-width // HOLE_PATCH))
    draws = (
        torch.rand(rates.shape[0], 1, *patches, generator=generator) < rates[:, None, None, None]
    )
    full = draws.repeat_interleave(HOLE_PATCH, 2).repeat_interleave(HOLE_PATCH, 3)
    return full[:, :, :height, :width]


def _empty(x: Tensor, holes: Tensor, channels: tuple[int, ...]) -> Tensor:
    """(N, C, H, W) with `channels` zeroed where `holes` (N, 1, H, W)."""
    x = x.clone()
    picked = list(channels)
    x[:, picked] = x[:, picked].masked_fill(holes, 0.0)
    return x


def _shift(x: Tensor, offsets: Tensor, limit: int) -> Tensor:
    """(N, C, H, W) moved by offsets (2, N) cells (rows, columns), borders repeated."""
    n, channels, height, width = x.shape
    padded = functional.pad(x, (limit, limit, limit, limit), mode="replicate")
    rows = torch.arange(height)[None, :] + limit - offsets[0][:, None]  # (N, H)
    cols = torch.arange(width)[None, :] + limit - offsets[1][:, None]  # (N, W)
    return padded[
        torch.arange(n)[:, None, None, None],
        torch.arange(channels)[None, :, None, None],
        rows[:, None, :, None],
        cols[:, None, None, :],
    ]


def _jitter(key: str, x: Tensor, gains: Tensor) -> Tensor:
    chroma = CHROMA_CHANNELS.get(key)
    change = COLOR_CHANGE_CHANNEL.get(key)
    if chroma is None and change is None:
        return x
    x = x.clone()
    if chroma is not None:
        scaled = x[:, list(chroma)] * gains[:, : len(chroma), None, None].clamp_min(0.1)
        x[:, list(chroma)] = scaled / scaled.sum(1, keepdim=True).clamp_min(1e-6)
    if change is not None:
        x[:, change] = x[:, change] * gains[:, 3, None, None].clamp_min(0.0)
    return x
