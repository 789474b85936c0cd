"""The model `inon predict` loads: one row's IN and ON models trained on a trial dataset,
their weights from the epoch with the best dev accuracy, calibrated on the dev trials."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import torch

from inon.choices import EVAL_FOLDS, FOLDS, RELATIONS, LabelSource, Relation
from inon.experiments.config import TrainConfig
from inon.experiments.context import ExperimentContext, prepare
from inon.experiments.egocentric.examples import labelled_examples
from inon.experiments.egocentric.tables import EGO_TABLE_ROWS
from inon.experiments.errors import ExperimentError
from inon.experiments.models import row_model
from inon.experiments.pretraining import check_pretrained
from inon.models.ego import EgoModel
from inon.train.calibration import abstain, expected_calibration_error, fit_temperature, softmax
from inon.train.loop import Examples

ABSTENTION_THRESHOLDS = tuple(round(0.5 + 0.05 * i, 2) for i in range(10))  # 0.50 .. 0.95


def calibrate(model: torch.nn.Module, dev: Examples, test: Examples) -> dict[str, Any]:
    """Temperature scaling fitted on the dev trials; expected calibration error of the test
    trials before and after; per confidence threshold, the share of test trials answered and
    the accuracy on them (calibrated probabilities)."""
    with torch.inference_mode():
        dev_logits = model(**dev.inputs).numpy()
        test_logits = model(**test.inputs).numpy()
    temperature = fit_temperature(dev_logits, dev.labels.numpy())
    labels = test.labels.numpy()
    before, after = softmax(test_logits), softmax(test_logits, temperature)
    return {
        "temperature": temperature,
        "fitted_on": "dev trials",
        "ece_test_before": expected_calibration_error(before, labels),
        "ece_test_after": expected_calibration_error(after, labels),
        "abstention_test": [asdict(abstain(after, labels, t)) for t in ABSTENTION_THRESHOLDS],
    }


def train_predictor(
    dataset_path: str | Path,
    out_dir: str | Path,
    *,
    ctx: ExperimentContext | None = None,
    root: str | Path | None = None,
    row_label: str = "Ego+L+V pre",
    seed: int = 1,
    config: TrainConfig | None = None,
    pretrained_dir: str | Path | None = None,
    relations: Sequence[Relation] = RELATIONS,
    labels: LabelSource = "robot",
    on_reading: str = "labelled",
    on_trial: Callable[[str], None] | None = None,
    on_epoch: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Train one row's IN and ON models on the dataset's train Robot Pairs and save them as a
    model folder for `inon predict` (`inon.predict.Predictor`).

    The weights kept are those of the epoch with the best dev accuracy (the honest choice);
    returns what was saved: row, seed, per relation that epoch and its dev and test accuracy.
    Beside them it saves the object-data prior (`inon.experiments.prior`: "L+V pre" for a
    "pre" row, else "L+V", on the same pairs and labels), which answers with no scan.
    """
    from inon.experiments.prior import train_prior
    from inon.predict import save_predictor  # predict imports the models, not experiments

    rows = {row.label: row for row in EGO_TABLE_ROWS}
    if row_label not in rows:
        raise ExperimentError(f"unknown row {row_label!r}; choose from {', '.join(rows)}")
    row = rows[row_label]
    ctx = ctx if ctx is not None else prepare(None if root is None else Path(root))
    config = config if config is not None else TrainConfig()
    pretrained = None if pretrained_dir is None else Path(pretrained_dir)
    check_pretrained([row], relations, pretrained)
    _, prepared = labelled_examples(dataset_path, ctx, labels, relations, on_trial, on_reading)
    examples, coverage = prepared.examples, prepared.coverage
    models: dict[str, EgoModel] = {}
    summary: dict[str, Any] = {}
    for relation in relations:
        by_fold = {fold: e.zeroed(row.zeroed_inputs) for fold, e in examples[relation].items()}
        spec = row_model(row, relation, ctx.embeddings, config, pretrained, egocentric=True)
        runs = spec.run(
            replace(config, seeds=(seed,)),
            by_fold["train"],
            {fold: by_fold[fold] for fold in EVAL_FOLDS},
            keep_state_for="dev",
            on_epoch=on_epoch,
        )
        history = runs.histories[0]
        model = spec.build(seed)
        if not isinstance(model, EgoModel):
            raise ExperimentError(f"row {row.label!r} built {type(model).__name__}, not M_ego")
        if history.best_state is None or history.best_epoch is None:
            raise ExperimentError(f"training {relation.upper()} kept no state")
        model.load_state_dict(history.best_state)
        model.eval()
        models[relation] = model
        summary[relation] = {
            "best_epoch": history.best_epoch,
            "dev_accuracy": history.accuracy["dev"][history.best_epoch],
            "test_accuracy": history.accuracy["test"][history.best_epoch],
            "coverage": [coverage[relation][fold].to_json() for fold in FOLDS],
            "calibration": calibrate(model, by_fold["dev"], by_fold["test"]),
        }
    prior_row = "L+V pre" if row.pretrained else "L+V"
    prior, prior_metadata = train_prior(
        ctx.embeddings,
        prepared.covered,
        row_label=prior_row,
        seed=seed,
        config=config,
        pretrained_dir=pretrained,
        relations=relations,
    )
    metadata = {
        "temperature": {r: summary[r]["calibration"]["temperature"] for r in summary},
        "row": row.label,
        "labels": labels,
        "on_reading": on_reading if labels == "robot" else None,
        "seed": seed,
        "train_config": config.as_dict(),
        "dataset": str(Path(dataset_path)),
        "relations": summary,
    }
    save_predictor(
        out_dir,
        models,
        embeddings=ctx.embeddings,
        metadata=metadata,
        prior=prior,
        prior_metadata=prior_metadata | {"labels": labels, "dataset": str(Path(dataset_path))},
    )
    return metadata | {"prior": prior_metadata}
