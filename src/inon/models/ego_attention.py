"""M_att: an egocentric detector that attends to the target's region found in the pre scan.

The paper's M_ego (`inon.models.ego`) pools 3x3 with stride 3 three times, so by its last
layer a 64x48 scan is 3x2 cells and where O_G lies relative to O_T is mostly gone; it also
reads the post scan's colours, by which it can memorise the training objects (the folds share
no object). M_att reads the target-relative input of `inon.features.relief` (relief before
and after relative to O_T's rim, depth and colour change, O_T's outline from the pre scan; no
object colour, no absolute height of O_T) and keeps the grid fine:

    relief (N, 6, 32, 32) -> conv 3x3, ReLU, max-pool 2 -> (N, c1, 16, 16)
                          -> conv 3x3, ReLU, max-pool 2 -> (N, c2, 8, 8)
                          -> conv 3x3, ReLU             -> (N, c3, 8, 8)

on the 32x32-cell window around O_T that the pre scan finds (`inon.features.relief`: the
attention, at the full 64x48 resolution of the scan), then four summaries of the last
feature map: its mean over O_T's footprint (pooled to the 8x8 grid: a cell holding any of it),
its mean over O_T's mouth (likewise; 0 for a target without one), its mean over the rest of the
window, and its maximum anywhere; concatenated (4 c3), a hidden layer (ReLU, dropout) and the
two logits. "Inside the mouth and below its rim", "on a closed top", "beside it on the table"
are then each a direction of the first three summaries, wherever in the image the target
stands. With `AttentionConfig.change_summaries` two more summaries (6 c3) average the features
over the cells whose depth O_G changed by 1 cm or more, inside O_T's footprint and outside it:
where O_G itself lies, on O_T's top or beside it on the table. With
`AttentionConfig.inside_share` the hidden layer also reads two scalars beside the summaries,
from the scans alone: the share of the cells O_G changed that lie in O_T's footprint (0 when
no cell changed) and log(1 + changed cells / footprint cells), O_G's size per outline (the two
statistics the mask oracle of `inon experiment visibility` reads from the true masks). The
cells are those whose depth moved by 1 cm or more ("changed") or only those that came 1 cm or
more nearer the camera ("raised": where something now stands, not where O_T was knocked from).

It takes the inputs by keyword like M_ego and ignores the ones it does not read, so one set of
examples serves M_ego and M_att alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch.nn import functional

from inon.features.relief import RELIEF_CHANNELS, WINDOW

CHANGE_CHANNEL = 2  # inon.features.relief.CHANNEL_NAMES: the depth change (metres x 10)
OUTLINE_CHANNEL = 4  # O_T's footprint
MOUTH_CHANNEL = 5  # and its mouth
SUMMARIES = 4  # inside the footprint, inside the mouth, elsewhere, maximum
CHANGE_SUMMARIES = 2  # with `change_summaries`: where O_G changed the scan, on and off O_T
CHANGE_MIN = 0.1  # a cell O_G changed: its depth moved by 1 cm or more (relief x 10)
GRID_POOL = 4  # 32x32 -> 8x8 after the two 2x2 pools
INSIDE_SCALARS = 2  # with `inside_share`: O_G's changed cells' share in the footprint, its size
INSIDE_SHARES = ("off", "changed", "raised")  # `inside_share`: which cells count as O_G's


class AttentionError(ValueError):
    """An M_att configuration or input that does not fit."""


@dataclass(frozen=True)
class AttentionConfig:
    """M_att's layer sizes (weights aside)."""

    channels: tuple[int, int, int] = (8, 16, 16)
    hidden: int = 32
    dropout: float = 0.2
    # Two more summaries: the features' means over the cells whose depth O_G changed by 1 cm
    # or more (where O_G came to rest, or left), inside O_T's footprint and outside it.
    change_summaries: bool = False
    # Two scalars beside the summaries: the share of O_G's cells inside O_T's footprint, and
    # log(1 + O_G's cells / footprint cells); O_G's cells are those whose depth changed by 1 cm
    # or more ("changed") or came 1 cm or more nearer ("raised"); "off": no scalars.
    inside_share: str = "off"

    @property
    def scalars(self) -> int:
        """How many scalars the hidden layer reads beside the summaries."""
        return 0 if self.inside_share == "off" else INSIDE_SCALARS

    @property
    def summaries(self) -> int:
        """How many c3-wide summaries the hidden layer reads."""
        return SUMMARIES + (CHANGE_SUMMARIES if self.change_summaries else 0)

    def __post_init__(self) -> None:
        if len(self.channels) != 3 or min(self.channels) <= 0 or self.hidden <= 0:
            raise AttentionError(
                f"channels must be 3 positive widths and hidden > 0, got {self.channels}, "
                f"{self.hidden}"
            )
        if not 0.0 <= self.dropout < 1.0:
            raise AttentionError(f"dropout must be in [0, 1), got {self.dropout}")
        if self.inside_share not in INSIDE_SHARES:
            raise AttentionError(
                f"inside_share must be one of {INSIDE_SHARES}, got {self.inside_share!r}"
            )


class TargetAttentionModel(nn.Module):
    """forward(relief=(N, 6, 32, 32), **ignored) -> logits (N, 2)."""

    def __init__(self, config: AttentionConfig | None = None) -> None:
        super().__init__()
        self.config = config or AttentionConfig()
        c1, c2, c3 = self.config.channels
        self.conv1 = nn.Conv2d(RELIEF_CHANNELS, c1, kernel_size=3, padding=1)
        self.conv2 = nn.Conv2d(c1, c2, kernel_size=3, padding=1)
        self.conv3 = nn.Conv2d(c2, c3, kernel_size=3, padding=1)
        self.hidden = nn.Linear(
            self.config.summaries * c3 + self.config.scalars, self.config.hidden
        )
        self.dropout = nn.Dropout(self.config.dropout)
        self.head = nn.Linear(self.config.hidden, 2)

    def summaries(self, relief: Tensor) -> Tensor:
        """(N, 6, 32, 32) -> (N, 4 c3): means over O_T's footprint, its mouth and elsewhere,
        and the maximum (and with `change_summaries` (N, 6 c3): the means over O_G's changed
        cells on and off the footprint; with `inside_share` the two scalars of
        `inside_scalars` after them)."""
        if relief.dim() != 4 or relief.shape[1:] != (RELIEF_CHANNELS, WINDOW, WINDOW):
            raise AttentionError(
                f"relief must be (N, {RELIEF_CHANNELS}, {WINDOW}, {WINDOW}), got "
                f"{tuple(relief.shape)}"
            )
        x = torch.relu(functional.max_pool2d(self.conv1(relief), 2))
        x = torch.relu(functional.max_pool2d(self.conv2(x), 2))
        x = torch.relu(self.conv3(x))
        found = _summaries(x[:, None], _masks(relief[:, None], self.config.change_summaries))
        if self.config.scalars:
            scalars = inside_scalars(relief[:, None], self.config.inside_share == "raised")
            found = torch.cat([found, scalars], dim=2)
        return found[:, 0]

    def forward(self, relief: Tensor, **_: Tensor) -> Tensor:
        hidden = self.dropout(torch.relu(self.hidden(self.summaries(relief))))
        return self.head(hidden)

    @staticmethod
    def stack(models: list[TargetAttentionModel]) -> StackedAttentionModels:
        """The seed-stacked form of M_att models (`inon.train.stacked`)."""
        return StackedAttentionModels(models)


def build_attention_model(config: AttentionConfig, seed: int) -> TargetAttentionModel:
    """A freshly initialised M_att; the initial weights depend only on `seed`."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return TargetAttentionModel(config)


def inside_scalars(relief: Tensor, raised: bool = False) -> Tensor:
    """Relief (B, S, 6, 32, 32) -> (B, S, 2): the share of the cells O_G changed (|depth
    change| >= CHANGE_MIN; with `raised` only those that came CHANGE_MIN or more nearer the
    camera) that lie in O_T's footprint (0 when none did), and log(1 + those cells / footprint
    cells) (the footprint counted as at least one cell). From the scans alone: both masks are
    the relief input's own channels."""
    change = relief[:, :, CHANGE_CHANNEL]
    changed = (-change if raised else change.abs()) >= CHANGE_MIN
    changed = changed.to(relief.dtype)
    footprint = relief[:, :, OUTLINE_CHANNEL]
    n_changed = changed.sum((2, 3))
    share = (changed * footprint).sum((2, 3)) / n_changed.clamp_min(1.0)
    size = torch.log1p(n_changed / footprint.sum((2, 3)).clamp_min(1.0))
    return torch.stack([share, size], dim=2)


def _masks(relief: Tensor, change: bool) -> Tensor:
    """Relief (B, S, 6, 32, 32) -> the masks the summaries average over, (B, S, k, 32, 32):
    O_T's footprint and mouth, and with `change` the cells O_G changed (|depth change| >=
    CHANGE_MIN) inside the footprint and outside it."""
    masks = relief[:, :, [OUTLINE_CHANNEL, MOUTH_CHANNEL]]
    if not change:
        return masks
    changed = (relief[:, :, CHANGE_CHANNEL].abs() >= CHANGE_MIN).to(relief.dtype)
    footprint = masks[:, :, 0]
    moved = torch.stack([changed * footprint, changed * (1.0 - footprint)], dim=2)
    return torch.cat([masks, moved], dim=2)


def _summaries(x: Tensor, masks: Tensor) -> Tensor:
    """Features x (B, S, c3, 8, 8) and the masks of `_masks` (B, S or 1, k, 32, 32) ->
    (B, S, (k + 2) c3): the features' means over the footprint, the mouth and the rest of the
    window (each mask pooled to the 8x8 grid: a cell holding any of it), their maximum, and
    (k = 4) their means over O_G's changed cells on and off the footprint."""
    batch, seeds, kinds = masks.shape[:3]
    pooled = functional.max_pool2d(masks.flatten(0, 1), GRID_POOL)
    pooled = pooled.reshape(batch, seeds, kinds, 1, *pooled.shape[2:])  # (B, S, k, 1, 8, 8)
    region, mouth = pooled[:, :, 0], pooled[:, :, 1]
    rest = 1.0 - region

    def mean(mask: Tensor) -> Tensor:
        return (x * mask).sum((3, 4)) / mask.sum((3, 4)).clamp_min(1.0)

    found = [mean(region), mean(mouth), mean(rest), x.amax((3, 4))]
    found += [mean(pooled[:, :, kind]) for kind in range(2, kinds)]
    return torch.cat(found, dim=2)


class StackedAttentionModels:
    """Several seeds' M_att trained as one (`inon.train.stacked` protocol): each conv layer of
    all seeds is one grouped convolution (seeds as groups; the first layer of an evaluation,
    whose input every seed shares, one plain convolution to all seeds' channels), the linear
    layers batched matrix products. Each seed computes what its model computes alone."""

    def __init__(self, models: list[TargetAttentionModel], prefix: str = "") -> None:
        configs = {model.config for model in models}
        if len(configs) != 1:
            raise AttentionError("only models of one architecture can be stacked")
        self.config = configs.pop()
        self.n_seeds = len(models)
        self.prefix = prefix  # what the parameters' names start with in the enclosing model
        self._names = [name for name, _ in models[0].named_parameters()]
        self._params = {
            name: torch.stack([dict(m.named_parameters())[name].detach() for m in models])
            .contiguous()
            .requires_grad_(True)
            for name in self._names
        }

    def named_parameters(self) -> list[tuple[str, Tensor]]:
        return [(self.prefix + name, self._params[name]) for name in self._names]

    def state_dict_of(self, seed_index: int) -> dict[str, Tensor]:
        return {
            self.prefix + name: self._params[name][seed_index].detach().clone()
            for name in self._names
        }

    def _conv(self, name: str, x: Tensor, shared: bool) -> Tensor:
        """x (B, S*C, H, W), or (B, C, H, W) when every seed reads it -> (B, S*C', H, W)."""
        weight = self._params[f"{name}.weight"]  # (S, C', C, 3, 3)
        bias = self._params[f"{name}.bias"].reshape(-1)
        flat = weight.reshape(-1, *weight.shape[2:])
        groups = 1 if shared else self.n_seeds
        # channels-last: this CPU's grouped convolution, its backward and the max-pools after
        # it run ~1.7x faster a training step in that layout (benchmarks/bench_att_step.py)
        x = x.contiguous(memory_format=torch.channels_last)
        return functional.conv2d(x, flat, bias, padding=1, groups=groups)

    def _linear(self, name: str, x: Tensor) -> Tensor:
        """(S, B, in) -> (S, B, out)."""
        weight, bias = self._params[f"{name}.weight"], self._params[f"{name}.bias"]
        return torch.baddbmm(bias[:, None, :], x, weight.transpose(1, 2))

    def _logits(self, relief: Tensor, shared: bool, train: bool) -> Tensor:
        seeds = self.n_seeds
        change = self.config.change_summaries
        if shared:  # (N, 6, H, W)
            x, masks = relief, _masks(relief[:, None], change)
        else:  # (S, B, 6, H, W)
            x = relief.transpose(0, 1).reshape(relief.shape[1], -1, *relief.shape[3:])
            masks = _masks(relief.transpose(0, 1), change)
        x = torch.relu(functional.max_pool2d(self._conv("conv1", x, shared), 2))
        x = torch.relu(functional.max_pool2d(self._conv("conv2", x, False), 2))
        x = torch.relu(self._conv("conv3", x, False))
        batch = x.shape[0]
        x = x.reshape(batch, seeds, -1, *x.shape[2:])  # (B, S, c3, 8, 8)
        summaries = _summaries(x, masks)
        if self.config.scalars:  # (B, S, 2): every seed reads the same scalars
            each = relief[:, None] if shared else relief.transpose(0, 1)
            scalars = inside_scalars(each, self.config.inside_share == "raised")
            summaries = torch.cat([summaries, scalars.expand(-1, seeds, -1)], dim=2)
        summaries = summaries.transpose(0, 1)
        hidden = torch.relu(self._linear("hidden", summaries))
        hidden = functional.dropout(hidden, self.config.dropout, training=train)
        return self._linear("head", hidden)

    def train_logits(self, inputs: dict[str, Tensor]) -> Tensor:
        """Inputs (S, B, ...) -> logits (S, B, 2), dropout on."""
        return self._logits(inputs["relief"], shared=False, train=True)

    def eval_logits(self, inputs: dict[str, Tensor]) -> Tensor:
        """Inputs (N, ...) shared by every seed -> logits (S, N, 2)."""
        return self._logits(inputs["relief"], shared=True, train=False)
