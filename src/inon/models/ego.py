"""The egocentric models M_ego and M_ego+obj (Scalise et al., IROS 2019, section IV), and their
saved form.

M_ego: two 3-layer conv nets, one for the 4-channel colour input and one for the 1-channel depth
input (`inon.features.rgbd`). Each layer is conv 3x3 (padding 1, channels doubling),
max-pool 3x3 stride 3 (padding 1), ReLU. As in the paper's code, the channels double from the
input's (colour 4 -> 8 -> 16 -> 32, depth 1 -> 2 -> 4 -> 8); `channels` sets another width
for the first layer. Padding the pools keeps three of them valid on 48x64 and keeps the
border cells; the shapes are

    colour (N, 4, 48, 64) -> (N, 8, 16, 22) -> (N, 16, 6, 8) -> (N, 32, 2, 3) -> flatten 192
    depth  (N, 1, 48, 64) -> (N, 2, 16, 22) -> (N, 4, 6, 8)  -> (N, 8, 2, 3)  -> flatten 48

then a linear layer to 64 each; the two 64-d vectors are multiplied element-wise (the ego
vector) and a linear layer gives the two class logits (no, yes).

M_ego+obj: the ego vector concatenated with the object-data vector of
`inon.models.object_data.ObjectPairEncoder` (64-d, vision and language pair deltas), then a
linear layer (128 -> 2). M_ego+pre is the same network with the encoder's weights copied from
All Pairs pretraining (`load_pretrained_encoder`). Separate models are trained for IN and ON.

Saved form (`save_ego_models` / `load_ego_models`): a folder with one `<relation>.safetensors`
per relation, each an `inon.models.checkpoint` (safetensors weights; metadata: format version,
inon version, architecture, object encoder names, data manifest hash, anything the trainer
adds), and optionally further tensor files (the object embeddings). Loading never runs code.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from inon._tensor import is_broadcast
from inon.choices import RELATIONS
from inon.errors import InonError
from inon.models.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from inon.models.convpool import conv_pool, pooled_size
from inon.models.ego_attention import (
    AttentionConfig,
    StackedAttentionModels,
    TargetAttentionModel,
)
from inon.models.inputs import SCAN_INPUTS
from inon.models.object_data import ObjectPairEncoder, physical_input

EGO_VECTOR_DIM = 64
INPUT_HEIGHT = 48
INPUT_WIDTH = 64
COLOR_CHANNELS = 4
DEPTH_CHANNELS = 1
DETECTORS = ("paper", "attention")

MODEL_KIND = "inon-ego-model"  # `kind` in the checkpoint metadata of each relation's weights
TENSORS_KIND = "inon-model-tensors"  # tensors kept beside the weights (object embeddings)


class ModelError(InonError):
    """A saved egocentric model that cannot be loaded or does not fit what it is used with."""


class EgoBranch(nn.Module):
    """One conv net of M_ego: 3 x (conv 3x3 -> max-pool 3x3/3 -> ReLU), then Linear to 64."""

    def __init__(
        self, in_channels: int, channels: int | None = None, out_dim: int = EGO_VECTOR_DIM
    ):
        super().__init__()
        channels = channels or 2 * in_channels
        layers: list[nn.Module] = []
        height, width, previous = INPUT_HEIGHT, INPUT_WIDTH, in_channels
        for layer in range(3):
            current = channels * 2**layer
            layers += [
                nn.Conv2d(previous, current, kernel_size=3, padding=1),
                nn.MaxPool2d(kernel_size=3, stride=3, padding=1),
                nn.ReLU(),
            ]
            height, width, previous = pooled_size(height), pooled_size(width), current
        self.conv = nn.Sequential(*layers)
        # The conv layers (the stacked training finds their parameters through these modules,
        # `_EgoLayout`, so an architecture change is made here only).
        self.convs = [m for m in self.conv if isinstance(m, nn.Conv2d)]
        self.flat_shape = (previous, height, width)  # (32, 2, 3) for the colour branch
        self.linear = nn.Linear(previous * height * width, out_dim)

    def forward(self, image: Tensor) -> Tensor:
        # Each conv + max-pool pair runs as `conv_pool` with one seed, the very arithmetic of
        # the seed-stacked training (StackedEgoModels), so a saved model answers exactly as it
        # was evaluated in training.
        x = image.unsqueeze(0)
        for conv in self.convs:
            bias = conv.bias if conv.bias is not None else torch.zeros(conv.out_channels)
            x = torch.relu(conv_pool(x, conv.weight.unsqueeze(0), bias.unsqueeze(0)))
        return self.linear(x[0].flatten(1))


@dataclass(frozen=True)
class EgoConfig:
    """Everything needed to rebuild an egocentric model's layers (weights aside).

    object_data: whether the model has the object-data encoder (M_ego+obj / M_ego+pre).
    vision_dim, language_dim: sizes of the object embeddings the encoder takes (0 without it).
    """

    object_data: bool = False
    vision_dim: int = 0
    language_dim: int = 0
    channels: int | None = None  # first conv layer's width; None: twice the input's (paper)
    hidden: int = EGO_VECTOR_DIM
    dropout: float = 0.3
    # "paper": M_ego's two conv nets; "attention": M_att (`inon.models.ego_attention`), which
    # reads the target-relative input (`relief`) and takes no object data.
    detector: str = "paper"
    # Beyond the paper: the width of the pair's geometry G (`inon.features.geometry`), fed to
    # the object-data encoder's physical branch (0: the paper's M_ego+obj exactly).
    geometry_dim: int = 0
    # M_att's widths: its three conv layers' channels and its hidden layer's units; None: M_att's
    # own (`inon.models.ego_attention.AttentionConfig`). Saved only when set, so a folder of
    # M_att's own widths reads as it always has.
    attention_widths: tuple[int, int, int, int] | None = None

    @property
    def attention_config(self) -> AttentionConfig:
        """The M_att layers this configuration builds (the attention detector only)."""
        if self.attention_widths is None:
            return AttentionConfig()
        c1, c2, c3, hidden = self.attention_widths
        return AttentionConfig(channels=(c1, c2, c3), hidden=hidden)

    def architecture(self) -> dict[str, object]:
        """The configuration as saved with the weights (`from_architecture` reads it back)."""
        found: dict[str, object] = asdict(self)
        if self.attention_widths is None:
            del found["attention_widths"]
        return found

    @classmethod
    def from_architecture(cls, architecture: dict[str, Any]) -> EgoConfig:
        """The configuration `architecture()` saved (JSON gives the widths as a list)."""
        found = dict(architecture)
        if found.get("attention_widths") is not None:
            found["attention_widths"] = tuple(int(w) for w in found["attention_widths"])
        return cls(**found)

    def __post_init__(self) -> None:
        if self.attention_widths is not None and (
            self.detector != "attention"
            or len(self.attention_widths) != 4
            or min(self.attention_widths) <= 0
        ):
            raise ModelError(
                "attention_widths are M_att's: four positive widths (three conv layers' "
                f"channels, the hidden layer's units), got {self.attention_widths} for "
                f"detector {self.detector!r}"
            )
        if self.detector not in DETECTORS:
            raise ModelError(f"unknown detector {self.detector!r}; expected one of {DETECTORS}")
        if self.detector == "attention" and self.object_data:
            raise ModelError("the attention detector takes no object data")
        if self.object_data and (self.vision_dim <= 0 or self.language_dim <= 0):
            raise ModelError(
                "an object-data model needs vision_dim and language_dim > 0, got "
                f"{self.vision_dim} and {self.language_dim}"
            )
        if self.geometry_dim < 0 or (self.geometry_dim and not self.object_data):
            raise ModelError(
                f"geometry_dim must be >= 0 and needs object data, got {self.geometry_dim}"
            )
        if (self.channels is not None and self.channels <= 0) or self.hidden <= 0:
            raise ModelError(f"channels and hidden must be > 0, got {self.channels}, {self.hidden}")


class EgoModel(nn.Module):
    """M_ego (config.object_data False) or M_ego+obj (True). forward(**inputs) -> logits (N, 2).

    Inputs: color (N, 4, 48, 64), depth (N, 1, 48, 64) and, for M_ego+obj, vision_delta
    (N, vision_dim) and language_delta (N, language_dim). An M_ego ignores object inputs it is
    given, so one set of Examples serves every row of an experiment.
    """

    def __init__(self, config: EgoConfig) -> None:
        super().__init__()
        self.config = config
        self.attention: TargetAttentionModel | None = None
        if config.detector == "attention":
            self.attention = TargetAttentionModel(config.attention_config)
            return
        self.color_net = EgoBranch(COLOR_CHANNELS, config.channels, config.hidden)
        self.depth_net = EgoBranch(DEPTH_CHANNELS, config.channels, config.hidden)
        self.object_encoder: ObjectPairEncoder | None = None
        head_in = config.hidden
        if config.object_data:
            self.object_encoder = ObjectPairEncoder(
                config.vision_dim,
                config.language_dim,
                hidden=config.hidden,
                dropout=config.dropout,
                geometry_dim=config.geometry_dim,
            )
            head_in += self.object_encoder.out_dim
        self.head = nn.Linear(head_in, 2)

    def ego_vector(self, color: Tensor, depth: Tensor) -> Tensor:
        """(N, 64): the colour and depth nets' outputs multiplied element-wise."""
        return self.color_net(color) * self.depth_net(depth)

    def forward(
        self,
        color: Tensor | None = None,
        depth: Tensor | None = None,
        vision_delta: Tensor | None = None,
        language_delta: Tensor | None = None,
        relief: Tensor | None = None,
        geometry: Tensor | None = None,
        **_: Tensor,
    ) -> Tensor:
        if self.attention is not None:
            if relief is None:
                raise ModelError("the attention detector needs the relief input")
            return self.attention(relief=relief)
        if color is None or depth is None:
            raise ModelError("M_ego needs the color and depth inputs")
        features = self.ego_vector(color, depth)
        if self.object_encoder is not None:
            if vision_delta is None or language_delta is None:
                raise ModelError("this M_ego+obj model needs vision_delta and language_delta")
            objects = self.object_encoder(vision_delta, language_delta, geometry)
            features = torch.cat([features, objects], 1)
        return self.head(features)

    @staticmethod
    def stack(models: Sequence[EgoModel]) -> StackedEgoModels | StackedAttentionModels:
        """The seed-stacked form of M_ego or M_att models (`inon.train.stacked`)."""
        if models and models[0].attention is not None:
            if len({model.config for model in models}) != 1:
                raise ModelError("only models of one architecture can be stacked")
            return StackedAttentionModels(
                [model.attention for model in models if model.attention is not None],
                prefix="attention.",
            )
        return StackedEgoModels(models)


def build_ego_model(config: EgoConfig, seed: int) -> EgoModel:
    """A freshly initialised model; the initial weights depend only on `seed`."""
    with torch.random.fork_rng(devices=[]):  # leave the caller's global RNG untouched
        torch.manual_seed(seed)
        return EgoModel(config)


@dataclass(frozen=True)
class _BranchLayout:
    """Where one EgoBranch's parameters are named: its conv layers, then its linear layer."""

    convs: tuple[str, ...]
    linear: str


@dataclass(frozen=True)
class _EgoLayout:
    """The parameter names of an EgoModel's layers, read from its module tree (so that an
    architecture change in EgoBranch or ObjectPairEncoder is made there only)."""

    color: _BranchLayout
    depth: _BranchLayout
    head: str
    # Per object-data projection (vision, language, physical): its two linear layers.
    projections: dict[str, tuple[str, str]]
    dropout: float

    @classmethod
    def of(cls, model: EgoModel) -> _EgoLayout:
        name = {module: key for key, module in model.named_modules()}

        def branch(net: EgoBranch) -> _BranchLayout:
            return _BranchLayout(tuple(name[conv] for conv in net.convs), name[net.linear])

        projections: dict[str, tuple[str, str]] = {}
        dropout = 0.0
        encoder = model.object_encoder
        if encoder is not None:
            dropout = encoder.dropout
            for label in ("vision", "language", "physical"):
                projection = getattr(encoder, label)
                if projection is None:
                    continue
                first, second = (name[m] for m in projection if isinstance(m, nn.Linear))
                projections[label] = (first, second)
        return cls(
            branch(model.color_net), branch(model.depth_net), name[model.head], projections, dropout
        )


class StackedEgoModels:
    """Several seeds' EgoModels trained as one (`inon.train.stacked` protocol): the seed axis
    leads every parameter, each conv + max-pool layer of all seeds is one `conv_pool` call and
    the linear layers are batched matrix products. Each seed computes exactly what its
    EgoModel computes alone (the same kernels, seed by seed)."""

    def __init__(self, models: Sequence[EgoModel]) -> None:
        configs = {model.config for model in models}
        if len(configs) != 1:
            raise ModelError("only models of one architecture can be stacked")
        self.config = configs.pop()
        self.n_seeds = len(models)
        self._names = [name for name, _ in models[0].named_parameters()]
        # Linear layers' weights are kept as (S, in, out) and their biases as (S, 1, out):
        # batched products then need no transposed copy, in the forward or in the gradient
        # (~2 ms a step for the 1280-wide vision layer). state_dict_of gives nn.Linear's layout.
        self._linear_names = {
            name
            for name, param in models[0].named_parameters()
            if ".conv." not in f".{name}" and param.dim() <= 2
        }
        self._params = {}
        for name in self._names:
            value = torch.stack([dict(m.named_parameters())[name].detach() for m in models])
            if name in self._linear_names:
                value = value.transpose(1, 2) if value.dim() == 3 else value.unsqueeze(1)
            self._params[name] = value.contiguous().requires_grad_(True)
        self._layout = _EgoLayout.of(models[0])

    def named_parameters(self) -> list[tuple[str, Tensor]]:
        """The stacked leaves (linear weights as (S, in, out), see __init__)."""
        return [(name, self._params[name]) for name in self._names]

    def single_layout(self, name: str, value: Tensor) -> Tensor:
        """One seed's slice of a stacked tensor (a parameter or its gradient), in the single
        model's layout."""
        if name not in self._linear_names:
            return value
        return value.transpose(0, 1) if "weight" in name.rsplit(".", 1)[-1] else value[0]

    def state_dict_of(self, seed_index: int) -> dict[str, Tensor]:
        return {
            name: self.single_layout(name, self._params[name][seed_index].detach()).clone()
            for name in self._names
        }

    def _linear(self, prefix: str, x: Tensor) -> Tensor:
        """(S, B, in) -> (S, B, out) with each seed's own weights."""
        weight, bias = self._params[f"{prefix}.weight"], self._params[f"{prefix}.bias"]
        return torch.baddbmm(bias, x, weight)

    def _branch(self, layout: _BranchLayout, image: Tensor) -> Tensor:
        """(S, B, C, H, W), or (1, B, C, H, W) read by every seed -> (S, B, hidden)."""
        seeds, batch = self.n_seeds, image.shape[1]
        if is_broadcast(image, 1):
            # One image broadcast over the batch (the ablation's zeros, `Examples.zeroed`)
            # gives every example the same output: compute it once and broadcast it (the
            # gradient of the broadcast sums over the batch, exactly as computing each would).
            single = self._branch(layout, image[:, :1])
            return single.expand(seeds, batch, single.shape[-1])
        x = image
        for conv in layout.convs:
            weight, bias = self._params[f"{conv}.weight"], self._params[f"{conv}.bias"]
            x = torch.relu(conv_pool(x, weight, bias))
        # per seed: (C, h, w) flattened, as EgoBranch flattens
        return self._linear(layout.linear, x.flatten(2))

    def _projection(self, label: str, x: Tensor, train: bool) -> Tensor:
        first, second = self._layout.projections[label]
        hidden = torch.relu(self._linear(first, x))
        hidden = nn.functional.dropout(hidden, self._layout.dropout, training=train)
        return self._linear(second, hidden)

    def _logits(self, inputs: Mapping[str, Tensor], train: bool) -> Tensor:
        layout = self._layout
        features = self._branch(layout.color, inputs["color"]) * self._branch(
            layout.depth, inputs["depth"]
        )
        if self.config.object_data:
            objects = self._projection("vision", inputs["vision_delta"], train) * (
                self._projection("language", inputs["language_delta"], train)
            )
            if self.config.geometry_dim:
                geometry = physical_input(self.config.geometry_dim, 0, inputs.get("geometry"), None)
                objects = objects + self._projection("physical", geometry, train)
            features = torch.cat([features, objects], dim=2)
        return self._linear(layout.head, features)

    def train_logits(self, inputs: dict[str, Tensor]) -> Tensor:
        """Inputs (S, B, ...) -> logits (S, B, 2), dropout on."""
        return self._logits(inputs, train=True)

    def eval_logits(self, inputs: dict[str, Tensor]) -> Tensor:
        """Inputs (N, ...) shared by every seed -> logits (S, N, 2)."""
        # The images stay one copy that every seed's conv reads; the object-data vectors are
        # broadcast for the batched matrix products.
        shared = {
            k: v[None] if k in SCAN_INPUTS else v[None].expand(self.n_seeds, *v.shape)
            for k, v in inputs.items()
        }
        return self._logits(shared, train=False)


def load_pretrained_encoder(model: EgoModel, encoder_state: Mapping[str, Tensor]) -> EgoModel:
    """Copy All Pairs pretrained ObjectPairEncoder weights into `model` (M_ego+obj -> +pre)."""
    if model.object_encoder is None:
        raise ModelError("M_ego has no object-data layers to initialise from pretraining")
    try:
        model.object_encoder.load_state_dict(dict(encoder_state), strict=True)
    except RuntimeError as error:
        raise ModelError(f"pretrained encoder weights do not fit this model: {error}") from error
    return model


@dataclass(frozen=True)
class SavedEgoModels:
    """What `load_ego_models` returns: the models by relation and the saved metadata."""

    models: dict[str, EgoModel]
    config: EgoConfig
    encoders: dict[str, str]
    manifest_sha256: str | None
    metadata: dict[str, Any] = field(default_factory=dict)


def save_ego_models(
    directory: str | Path,
    models: Mapping[str, EgoModel],
    *,
    encoders: Mapping[str, str] | None = None,
    manifest_sha256: str | None = None,
    metadata: Mapping[str, Any] | None = None,
    extra_tensors: Mapping[str, Mapping[str, Tensor]] | None = None,
) -> Path:
    """Write models ({"in": ..., "on": ...}) to `directory`.

    encoders: names of the object encoders whose embeddings the models take, by modality
    ({"vision": ..., "language": ...}); required when the models use object data.
    extra_tensors: further named tensor files to keep beside the weights (e.g. the object
    embeddings used in training), each saved as `<name>.safetensors`.
    Every file is written atomically; the weights come last, so a folder whose weights load is
    complete. Weights of a relation not in `models` left from an earlier save are removed,
    so the folder holds one consistent set.
    """
    if not models:
        raise ModelError("no models to save", directory)
    unknown = sorted(set(models) - set(RELATIONS))
    if unknown:
        raise ModelError(f"unknown relations {unknown}; expected some of {RELATIONS}", directory)
    configs = {model.config for model in models.values()}
    if len(configs) != 1:
        raise ModelError("the models of one folder must share one architecture", directory)
    config = configs.pop()
    if config.object_data and not encoders:
        raise ModelError("object-data models must record their encoder names", directory)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    for name, tensors in (extra_tensors or {}).items():
        save_checkpoint(
            directory / f"{name}.safetensors", dict(tensors), {"kind": TENSORS_KIND, "name": name}
        )
    for absent in RELATIONS:
        if absent not in models:
            (directory / f"{absent}.safetensors").unlink(missing_ok=True)
    meta = {
        "kind": MODEL_KIND,
        "relations": sorted(models),
        "architecture": config.architecture(),
        "encoders": dict(encoders or {}),
        "data_manifest_sha256": manifest_sha256,
        "extra_tensors": sorted(extra_tensors or {}),
        "metadata": dict(metadata or {}),
    }
    for relation, model in models.items():
        save_checkpoint(
            directory / f"{relation}.safetensors",
            model.state_dict(),
            meta | {"relation": relation},
        )
    return directory


def _load(path: Path, kind: str) -> tuple[dict[str, Tensor], dict[str, Any]]:
    try:
        tensors, meta = load_checkpoint(path)
    except CheckpointError as error:
        raise ModelError(error.reason, error.path) from error
    if meta.get("kind") != kind:
        raise ModelError(f"not an {kind} file (kind {meta.get('kind')!r})", path)
    return tensors, meta


def load_tensors(directory: str | Path, name: str) -> dict[str, Tensor]:
    """`<name>.safetensors`, saved beside a model's weights by `save_ego_models`."""
    path = Path(directory) / f"{name}.safetensors"
    if not path.is_file():
        raise ModelError("missing tensor file", path)
    return _load(path, TENSORS_KIND)[0]


def load_ego_models(
    directory: str | Path,
    *,
    expect_encoders: Mapping[str, str] | None = None,
    expect_manifest_sha256: str | None = None,
) -> SavedEgoModels:
    """Load a folder written by `save_ego_models`.

    expect_encoders / expect_manifest_sha256: what the caller will feed the models with; a
    checkpoint trained with other object encoders or other object data is refused, since its
    object-data layers would read embeddings they were not trained on.
    """
    directory = Path(directory)
    paths = {r: directory / f"{r}.safetensors" for r in RELATIONS}
    present = {r: p for r, p in paths.items() if p.is_file()}
    if not present:
        raise ModelError(
            "not a saved inon model folder (no in.safetensors or on.safetensors)", directory
        )
    loaded = {relation: _load(path, MODEL_KIND) for relation, path in present.items()}
    first_meta = next(iter(loaded.values()))[1]
    for relation, (_, meta) in loaded.items():
        if meta.get("relations") != sorted(present) or meta.get("relation") != relation:
            raise ModelError(
                f"{relation}.safetensors belongs to a save of {meta.get('relations')}, but "
                f"the folder holds {sorted(present)}: save the models again",
                present[relation],
            )
        for key in ("architecture", "encoders", "data_manifest_sha256"):
            if meta.get(key) != first_meta.get(key):
                raise ModelError(f"the relations' files disagree on {key}", present[relation])
    try:
        config = EgoConfig.from_architecture(first_meta["architecture"])
        encoders = {str(k): str(v) for k, v in dict(first_meta.get("encoders") or {}).items()}
    except (KeyError, TypeError, ValueError) as error:
        raise ModelError(f"malformed model metadata: {error!r}", directory) from error
    if config.object_data and expect_encoders is not None:
        for modality, name in expect_encoders.items():
            saved = encoders.get(modality)
            if saved != name:
                raise ModelError(
                    f"model was trained with {modality} encoder {saved!r} but the embeddings "
                    f"given come from {name!r}; retrain it or use the {saved!r} encoder",
                    directory,
                )
    saved_manifest = first_meta.get("data_manifest_sha256")
    if expect_manifest_sha256 is not None and saved_manifest not in (
        None,
        expect_manifest_sha256,
    ):
        raise ModelError(
            f"model was trained on object data with manifest sha256 {saved_manifest}, "
            f"but the installed data has {expect_manifest_sha256}",
            directory,
        )
    models: dict[str, EgoModel] = {}
    for relation, (state, _) in loaded.items():
        model = EgoModel(config)
        try:
            model.load_state_dict(state, strict=True)
        except RuntimeError as error:
            hint = ""
            if config.detector == "attention":
                hint = (
                    "; M_att reads a 6-channel input (O_T's mouth added) since inon saved "
                    "5-channel ones: train it again (inon experiment train-model)"
                )
            raise ModelError(
                f"the weights do not fit the saved architecture: {error}{hint}",
                present[relation],
            ) from error
        model.eval()
        models[relation] = model
    return SavedEgoModels(
        models=models,
        config=config,
        encoders=encoders,
        manifest_sha256=saved_manifest,
        metadata=dict(first_meta.get("metadata") or {}),
    )
