"""One model builder for every row of every table.

A row (`inon.experiments.engine.spec.Row`) names its inputs and whether its object layers start from
All Pairs pretraining. `row_model` turns it into what training needs: build(seed), the
first-layer weights that only ever see zeros in the row's ablation (left out of the optimiser;
results are unchanged, see `run_seeds`), and the learning rates that differ from the default
(the paper's rate for the object-data layers of ON models).

Rows without egocentric input use the paper's object-data model (M_obj); rows with it, M_ego
(+obj when the row has object data). `egocentric=True` builds M_ego for any row (the model
`inon predict` loads), with the ablated inputs zeroed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TypeVar

from torch import nn

from inon.choices import Relation
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.physics_prior import PRIOR_DIM
from inon.experiments.engine.pretraining import load_pretrained, pretraining_source
from inon.experiments.engine.spec import Row, TrainOverrides, attention_training
from inon.features.geometry import GEOMETRY_DIM
from inon.features.objects import ObjectEmbeddings
from inon.models.ego import EgoConfig, EgoModel, build_ego_model, load_pretrained_encoder
from inon.models.object_data import ObjectDataClassifier
from inon.records import KeptEpoch
from inon.train.loop import Examples
from inon.train.protocol import SeedRuns

# Where each model keeps its ObjectPairEncoder (the layers All Pairs pretrains).
OBJECT_LAYERS = {ObjectDataClassifier: "encoder.", EgoModel: "object_encoder."}
IMAGE_FIRST_LAYERS = ("color_net.conv.0.weight", "depth_net.conv.0.weight")
M = TypeVar("M", bound=nn.Module)


@dataclass(frozen=True)
class RowModel:
    """How one row's model is built and trained, for one relation."""

    build: Callable[[int], nn.Module]
    constant: tuple[str, ...] = ()
    lr_overrides: dict[str, float] = field(default_factory=dict)
    # Training settings of this model that differ from the table's (M_att's batch and rate).
    training: TrainOverrides = field(default_factory=lambda: TrainOverrides())

    def run(
        self, config: TrainConfig, train: Examples, evals: dict[str, Examples], **options: Any
    ) -> SeedRuns:
        """All of `config`'s seeds of this model (options: keep_state_for, on_epoch)."""
        return replace(config, **self.training).run(
            self.build,
            train,
            evals,
            constant=self.constant,
            lr_overrides=self.lr_overrides,
            **options,
        )

    def kept(
        self,
        config: TrainConfig,
        seed: int,
        train: Examples,
        evals: dict[str, Examples],
        kind: type[M],
        *,
        what: str,
        on_epoch: Callable[[int], None] | None = None,
    ) -> tuple[M, KeptEpoch]:
        """One `seed` trained, its weights kept from the epoch with the best dev accuracy, in
        eval mode; with that epoch and its dev and test accuracy (`evals` holds dev and test).
        `what` names the model in errors."""
        runs = self.run(
            replace(config, seeds=(seed,)), train, evals, keep_state_for="dev", on_epoch=on_epoch
        )
        history = runs.histories[0]
        model = self.build(seed)
        if not isinstance(model, kind):
            raise ExperimentError(f"{what} built {type(model).__name__}, not {kind.__name__}")
        if history.best_state is None or history.best_epoch is None:
            raise ExperimentError(f"training {what} kept no state")
        model.load_state_dict(history.best_state)
        model.eval()
        return model, KeptEpoch(
            history.best_epoch,
            history.accuracy["dev"][history.best_epoch],
            history.accuracy["test"][history.best_epoch],
        )


def row_model(
    row: Row,
    relation: Relation,
    embeddings: ObjectEmbeddings,
    config: TrainConfig,
    pretrained_dir: Path | None = None,
    *,
    egocentric: bool | None = None,
) -> RowModel:
    """The model of `row` for `relation` (M_ego when `egocentric`, default: `row.ego`); a
    "pre" row's object layers start from seed s's All Pairs model of the same modalities
    (`inon experiment allpairs` writes them under `pretrained_dir`)."""
    ego = row.ego if egocentric is None else egocentric
    source = pretraining_source(row, relation, pretrained_dir)
    vision_dim, language_dim = int(embeddings.vision.shape[1]), int(embeddings.language.shape[1])
    build: Callable[[int], nn.Module]
    if ego and row.prior:
        raise ExperimentError(f"row {row.label!r}: M_ego+obj takes no physics prior")
    if ego and row.geometry and not (row.language and row.vision):
        raise ExperimentError(f"row {row.label!r}: M_ego+obj takes geometry beside L+V only")
    if ego:
        ego_config = EgoConfig(
            object_data=row.uses_object_data,
            vision_dim=vision_dim if row.uses_object_data else 0,
            language_dim=language_dim if row.uses_object_data else 0,
            detector=row.detector,
            geometry_dim=GEOMETRY_DIM if row.geometry else 0,
            attention_widths=row.attention_widths,
        )

        def build_ego(seed: int) -> EgoModel:
            model = build_ego_model(ego_config, seed)
            if source is not None:
                load_pretrained_encoder(model, load_pretrained(source, seed, embeddings))
            return model

        build, prefix = build_ego, OBJECT_LAYERS[EgoModel]
    else:
        # Geometry G and the physics prior P (rows beyond the paper) feed a third, physical
        # branch; a row without them has the paper's model exactly.
        geometry_dim = GEOMETRY_DIM if row.geometry else 0
        prior_dim = PRIOR_DIM if row.prior else 0

        def build_object_data(seed: int) -> ObjectDataClassifier:
            model = ObjectDataClassifier(
                vision_dim, language_dim, geometry_dim=geometry_dim, prior_dim=prior_dim
            )
            if source is not None:
                model.encoder.load_state_dict(load_pretrained(source, seed, embeddings))
            return model

        build, prefix = build_object_data, OBJECT_LAYERS[ObjectDataClassifier]
    constant: list[str] = []
    if ego and not row.ego:
        constant += IMAGE_FIRST_LAYERS
    if row.uses_object_data and not row.vision:
        constant.append(f"{prefix}vision.0.weight")
    if row.uses_object_data and not row.language:
        constant.append(f"{prefix}language.0.weight")
    overrides = {prefix: config.object_lr_on} if relation == "on" and row.uses_object_data else {}
    training = (
        attention_training(relation) if ego and row.detector == "attention" else TrainOverrides()
    )
    return RowModel(build, tuple(constant), overrides, training)
