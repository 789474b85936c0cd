"""The model `inon predict` loads: one row's IN and ON models trained on a trial dataset,
their weights from the epoch with the best dev accuracy, calibrated on the dev trials."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

from inon.choices import EVAL_FOLDS, FOLDS, RELATIONS, LabelSource, Locations, Relation
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext, prepare
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.keys import dataset_stamp
from inon.experiments.engine.models import row_model
from inon.experiments.engine.pretraining import check_pretrained
from inon.experiments.tables.egocentric.examples import labelled_examples
from inon.experiments.tables.egocentric.joint import check_joint_rows, load_joint_set
from inon.experiments.tables.egocentric.tables import MODEL_ROWS
from inon.experiments.training.finetune import (
    FoldMajorityJSON,
    Start,
    fold_majority,
    start_row,
)
from inon.experiments.training.object_prior import train_prior
from inon.modelfolder import check_replaceable, source_commit
from inon.modelmanifest import Provenance
from inon.models.ego import EgoModel
from inon.predict import save_predictor
from inon.records import KeptModel, PredictorSummary, TrainConfigJSON
from inon.train.calibration import calibrate


def check_two_classes(train_labels: dict[str, list[int]]) -> None:
    """Refuse, before any training, a relation whose train examples are all of one class: no
    model learns to tell yes from no from one of them (before, training ran for minutes and
    then failed in a traceback)."""
    for relation, labels in train_labels.items():
        classes = sorted(set(labels))
        if len(classes) < 2:
            found = (
                "has no train trial"
                if not classes
                else f"has {len(labels)} train trial(s), all {'yes' if classes[0] else 'no'}"
            )
            raise ExperimentError(
                f"{relation.upper()}: the dataset {found}; a model needs both yes and no to learn "
                f"{relation.upper()}: add trials of train pairs with the other outcome"
            )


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
    joint_with: str | Path | None = None,
    command: str | None = None,
    locations: Locations = "found",
    finetune_from: Start | None = None,
) -> PredictorSummary:
    """Train one row's IN and ON models on the dataset's train Robot Pairs and save them as a
    model folder for `inon predict` (`inon.predict.Predictor`).

    The weights kept are those of the epoch with the best dev accuracy (the honest choice);
    returns what was saved (a `PredictorSummary`): row, seed, per relation that epoch, its dev
    and test accuracy and the calibration.
    Beside them it saves the object-data prior (`inon.experiments.training.object_prior`:
    "L+V pre" for a "pre" row, else "L+V", on the same pairs and labels), which answers with no
    scan, and the training summary; `command` (the command line that trained it) goes in the
    model card with the source commit and the training data's digest. The folder is replaced whole
    (`inon.modelfolder`): `out_dir` is checked before training starts. `locations`: where
    M_att's window goes on the trials (`inon.experiments.tables.egocentric.examples`): "found" in
    the pre scan, or "given" at each trial's recorded target location, as `inon predict`
    reads a scan it is given a location with.

    `finetune_from` (`inon.experiments.training.finetune`): the egocentric models start from that
    model's weights; the summary records its figures on the dev and test folds as loaded
    ("before") and the fine-tuned ones' ("after"), beside each fold's majority class.
    """

    rows = {row.label: row for row in MODEL_ROWS}
    if row_label not in rows:
        raise ExperimentError(f"unknown row {row_label!r}; choose from {', '.join(rows)}")
    row = rows[row_label] if finetune_from is None else start_row(rows[row_label])
    check_replaceable(out_dir)
    ctx = ctx if ctx is not None else prepare(None if root is None else Path(root))
    config = config if config is not None else TrainConfig()
    pretrained = None if pretrained_dir is None else Path(pretrained_dir)
    check_pretrained([row], relations, pretrained)
    if joint_with is not None:
        check_joint_rows([row])
    if finetune_from is not None:  # refused before the trials' features are computed
        first = row_model(row, relations[0], ctx.embeddings, config, pretrained, egocentric=True)
        finetune_from.check(rows[row_label], first, ctx.embeddings)
    _, prepared = labelled_examples(
        dataset_path, ctx, labels, relations, on_trial, on_reading, locations=locations
    )
    examples, coverage = prepared.examples, prepared.coverage
    if joint_with is None:
        check_two_classes({r: examples[r]["train"].labels.tolist() for r in relations})
    joint = None if joint_with is None else load_joint_set(joint_with, ctx, prepared, relations)
    models: dict[str, EgoModel] = {}
    summary: dict[str, KeptModel] = {}
    before: dict[str, dict[str, float]] = {}
    majority: dict[str, dict[str, FoldMajorityJSON]] = {}
    training: dict[str, TrainConfigJSON] = {}
    for relation in relations:
        by_fold = {fold: e.zeroed(row.zeroed_inputs) for fold, e in examples[relation].items()}
        train = by_fold["train"]
        if joint is not None:
            train = joint.joined_to(relation, examples[relation]["train"]).zeroed(row.zeroed_inputs)
        spec = row_model(row, relation, ctx.embeddings, config, pretrained, egocentric=True)
        training[relation] = replace(config, seeds=(seed,), **spec.training).as_dict()
        if finetune_from is not None:
            spec = finetune_from.spec_for(spec, relation)
            before[relation] = finetune_from.before(relation, by_fold)
            majority[relation] = {f: fold_majority(by_fold[f]) for f in EVAL_FOLDS}
        model, kept = spec.kept(
            config,
            seed,
            train,
            {fold: by_fold[fold] for fold in EVAL_FOLDS},
            EgoModel,
            what=f"row {row.label!r} ({relation.upper()})",
            on_epoch=on_epoch,
        )
        models[relation] = model
        summary[relation] = KeptModel(
            kept,
            calibrate(model, by_fold["dev"], by_fold["test"]),
            coverage=tuple(coverage[relation][fold] for fold in FOLDS),
        )
    prior_row = "L+V pre" if row.pretrained else "L+V"
    finetuned = None
    if finetune_from is not None:
        after = {
            r: {
                "dev": m.kept.dev_accuracy,
                "test": m.kept.test_accuracy,
                "epoch": m.kept.best_epoch,
            }
            for r, m in summary.items()
        }
        finetuned = finetune_from.record(before, after, majority, ctx.folds)
    prior, prior_summary = train_prior(
        ctx.embeddings,
        prepared.covered,
        row_label=prior_row,
        seed=seed,
        config=config,
        pretrained_dir=pretrained,
        relations=relations,
    )
    trained = PredictorSummary(
        row=row.label,
        labels=labels,
        on_reading=on_reading if labels == "robot" else None,
        seed=seed,
        train_config=config.as_dict(),
        dataset=str(Path(dataset_path)),
        relations=summary,
        prior=prior_summary,
        joint_with=None if joint is None else joint.metadata(),
        locations=locations,
        finetune=finetuned,
        training=training,
    )
    save_predictor(  # the summaries turn into the model folder's JSON here
        out_dir,
        models,
        embeddings=ctx.embeddings,
        metadata=trained.to_json(prior=False),
        prior=prior,
        prior_metadata=prior_summary.to_json()
        | {"labels": labels, "dataset": str(Path(dataset_path))},
        summary=trained.to_json(),
        provenance=Provenance(
            command=command,
            git_commit=source_commit(),
            trials=str(Path(dataset_path)),
            trials_sha256=str(dataset_stamp(Path(dataset_path))["index_sha256"]),
        ),
    )
    return trained
