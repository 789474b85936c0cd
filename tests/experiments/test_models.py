"""The one model builder: every row's model, its constant weights and its learning rates."""

from __future__ import annotations

from pathlib import Path

import pytest

from inon.choices import Relation
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.models import row_model
from inon.experiments.engine.spec import (
    ALLPAIRS_ROWS,
    ROBOT_EGO_ROWS,
    ROBOT_NO_EGO_ROWS,
    TABLE_II_ROWS,
)
from inon.features.objects import ObjectEmbeddings
from inon.models.ego import EgoModel
from inon.models.object_data import ObjectDataClassifier

ROWS = tuple(dict.fromkeys((*ALLPAIRS_ROWS, *ROBOT_NO_EGO_ROWS, *ROBOT_EGO_ROWS, *TABLE_II_ROWS)))


@pytest.mark.parametrize("egocentric", [None, True])
@pytest.mark.parametrize("relation", ["in", "on"])
def test_constant_weights_and_lr_prefixes_name_real_parameters(
    embeddings: ObjectEmbeddings, relation: Relation, egocentric: bool | None
) -> None:
    config = TrainConfig()
    for row in ROWS:
        spec = row_model(row, relation, embeddings, config, Path("unused"), egocentric=egocentric)
        if row.pretrained:
            continue  # building would load the (absent) checkpoint
        model = spec.build(1)
        ego = row.ego if egocentric is None else egocentric
        assert isinstance(model, EgoModel if ego else ObjectDataClassifier)
        names = {name for name, _ in model.named_parameters()}
        assert set(spec.constant) <= names, row.label
        for prefix, rate in spec.lr_overrides.items():
            assert any(name.startswith(prefix) for name in names), (row.label, prefix)
            assert rate == config.object_lr_on
        # The ablation's zeroed inputs are exactly those whose first layer is constant.
        assert ("vision.0.weight" in " ".join(spec.constant)) == (
            row.uses_object_data and not row.vision
        )
        assert bool(spec.lr_overrides) == (relation == "on" and row.uses_object_data)


def test_a_pre_row_needs_the_pretraining_folder(embeddings: ObjectEmbeddings) -> None:
    pre = next(row for row in ROBOT_NO_EGO_ROWS if row.pretrained)
    with pytest.raises(ExperimentError, match="needs All Pairs pretrained"):
        row_model(pre, "in", embeddings, TrainConfig(), None)


def test_ego_rows_take_geometry_beside_l_v_but_no_prior(embeddings: ObjectEmbeddings) -> None:
    from inon.experiments.engine.errors import ExperimentError
    from inon.experiments.engine.spec import EGO_GEOMETRY_ROWS, Row
    from inon.features.geometry import GEOMETRY_DIM

    config = TrainConfig(seeds=(1,), epochs=1)
    model = row_model(EGO_GEOMETRY_ROWS[0], "in", embeddings, config).build(1)
    assert isinstance(model, EgoModel)
    assert model.config.geometry_dim == GEOMETRY_DIM
    with pytest.raises(ExperimentError, match="no physics prior"):
        row_model(
            Row("Ego+L+V+G+P", True, True, True, geometry=True, prior=True),
            "in",
            embeddings,
            config,
        )
    with pytest.raises(ExperimentError, match="beside L\\+V only"):
        row_model(Row("Ego+G", True, False, False, geometry=True), "in", embeddings, config)


def test_m_att_trains_on_with_balanced_classes_and_in_without(
    embeddings: ObjectEmbeddings,
) -> None:
    from inon.experiments.engine.spec import ATTENTION_ROW

    config = TrainConfig()
    on = row_model(ATTENTION_ROW, "on", embeddings, config)
    assert on.training == {"batch_size": 32, "lr": 0.003, "balance_classes": True}
    assert row_model(ATTENTION_ROW, "in", embeddings, config).training == {
        "batch_size": 32,
        "lr": 0.003,
    }
    # the paper's rows keep the table's training
    assert all(
        row_model(row, "on", embeddings, config).training == {}
        for row in TABLE_II_ROWS
        if row.detector == "paper" and not row.pretrained
    )
