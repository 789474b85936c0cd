"""Learning curves the tests of the learning curve and of the joint rows run alike."""

from __future__ import annotations

from pathlib import Path

from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.studies.learning_curve import run_learning_curve
from inon.experiments.studies.learning_curve_records import LearningCurve


def dataset_curve(
    pretrain: Path, finetune: Path, ctx: ExperimentContext, **options: object
) -> LearningCurve:
    """An IN curve pretrained on every pair of `pretrain`, fine-tuned by its trials' labels on
    `finetune`: one seed, one epoch and 3 pairs unless `options` say otherwise."""
    settings: dict = dict(
        config=TrainConfig(seeds=(1,), epochs=1),
        sizes=(3,),
        relations=("in",),
        pretrain_pairs="dataset",
        finetune_labels="trials",
    )
    return run_learning_curve(pretrain, finetune, ctx=ctx, **(settings | options))
