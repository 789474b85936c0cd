"""Table II and Table A2 on the RGB-D trials of a dataset: the rows as parallel jobs, and the
baselines over the covered pairs."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path

import torch

from inon.choices import EVAL_FOLDS, FOLDS, RELATIONS, LabelSource, Relation
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext, prepare
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.models import row_model
from inon.experiments.engine.pretraining import check_pretrained
from inon.experiments.engine.runner import Job, run_jobs
from inon.experiments.engine.spec import (
    ATTENTION_ROW,
    ROBOT_EGO_ROWS,
    ROBOT_NO_EGO_ROWS,
    TABLE_II_ROWS,
    WIDE_ATTENTION_ROW,
    Row,
)
from inon.experiments.tables.egocentric.examples import (
    ListedPair,
    examples_file,
    labelled_examples,
    load_examples,
    save_examples,
)
from inon.experiments.tables.egocentric.joint import check_joint_rows, load_joint_set
from inon.experiments.tables.objectdata import baseline_records, summarise
from inon.experiments.tables.objectdata_jobs import robot_no_ego_jobs
from inon.features.geometry import GeometryFeatures
from inon.features.objects import ObjectEmbeddings
from inon.parallel import ExecutorConfig
from inon.records import Record, ResultsDocument
from inon.train.loop import Examples

# Every row of Table II and Table A2, once (Table II's Ego+L+V and Ego+L+V pre are A2 rows too).
EGO_TABLE_ROWS: tuple[Row, ...] = tuple(
    dict.fromkeys((*TABLE_II_ROWS, *ROBOT_NO_EGO_ROWS, *ROBOT_EGO_ROWS))
)
# The rows a model folder can be trained with (`inon experiment train-model`, `robustness`,
# `adaptation`, `ego-diagnosis` by --row): the tables' rows and the wide M_att.
MODEL_ROWS: tuple[Row, ...] = (*EGO_TABLE_ROWS, WIDE_ATTENTION_ROW)
# What `inon reproduce` runs by default: Table II's rows and Table A2's rows without
# egocentric input (cheap: one example per pair). Table A2's four egocentric rows that are not
# in Table II (Ego+L, Ego+V and their "pre") cost about as much as Table II again; they run with
# `inon reproduce --full` or `inon experiment robotpairs --trials DATASET`.
DEFAULT_EGO_TABLE_ROWS: tuple[Row, ...] = tuple(dict.fromkeys((*TABLE_II_ROWS, *ROBOT_NO_EGO_ROWS)))
TABLE_II_LABELS = (*(row.label for row in TABLE_II_ROWS), "MC", "Random")
TABLE_A2_LABELS = (
    *(row.label for row in (*ROBOT_NO_EGO_ROWS, *ROBOT_EGO_ROWS, ATTENTION_ROW)),
    "MC",
    "Random",
)
EXPERIMENT_NAME = "robotpairs_ego"
# How every row and baseline is scored, by label source (named in the results' meta). Both
# score pairs; a pair's prediction is always the majority vote of its trials' predictions.
SCORING: dict[str, str] = {
    "robot": (
        "per pair, against the robot's label for the pair; every trial of a pair trains on "
        "that label; a pair's prediction is the majority vote of its trials' (a tie is no)"
    ),
    "trials": (
        "per pair, against the majority of its trials' own labels (a tie is no), the rule by "
        "which its prediction is the majority vote of its trials' predictions, so a detector "
        "that reads every trial right scores 1.0; every trial trains on its own label; rows "
        "without egocentric input and the MC / Random baselines take the same pair labels"
    ),
}
# Relative run times of the jobs (measured: ~85 s with object data, ~65 s without, ~8 s for
# a row without egocentric input), so the dearest start first.
COST_EGO_OBJECT, COST_EGO, COST_NO_EGO = 1.3, 1.0, 0.1
COST_ATTENTION = 3.0  # M_att: about three M_ego


def ego_row(
    examples_dir: Path,
    relation: Relation,
    row: Row,
    config: TrainConfig,
    pretrained_dir: Path | None,
    embeddings: ObjectEmbeddings,
    pairs: dict[str, list[ListedPair]],
    geometry: GeometryFeatures | None = None,
    train_accuracy: bool = False,
) -> list[Record]:
    """One row and relation of Table II / A2 on the trials (a worker job): all seeds trained
    together; the records of both protocols on dev and test, with every seed's per-pair
    predictions at its dev-chosen epoch (`pairs`: fold -> pairs in group order, every fold
    for a row with geometry, whose trials read their pair's G). With `train_accuracy`, the
    train fold is evaluated every epoch too (about a third more time) and its accuracy at
    the chosen epochs recorded (the paper's footnote)."""
    examples = {
        fold: load_examples(examples_file(examples_dir, relation, fold)).zeroed(row.zeroed_inputs)
        for fold in FOLDS
    }
    if row.geometry:
        if geometry is None:
            raise ExperimentError(f"row {row.label!r} needs geometry features")
        examples = {f: with_geometry(e, geometry, pairs[f]) for f, e in examples.items()}
    model = row_model(row, relation, embeddings, config, pretrained_dir)
    evals: dict[str, Examples] = {fold: examples[fold] for fold in EVAL_FOLDS}
    if train_accuracy:
        evals["train"] = examples["train"]
    runs = model.run(
        config,
        examples["train"],
        evals,
        keep_state_for=None,  # the protocols need the accuracies only
    )
    return summarise("robotpairs", row.label, relation, runs, pairs)


def with_geometry(
    examples: Examples, geometry: GeometryFeatures, pairs: Sequence[ListedPair]
) -> Examples:
    """The examples with each trial's pair geometry G as the input `geometry`."""
    groups = examples.groups.tolist()
    rows = geometry.pairs([pairs[g][0] for g in groups], [pairs[g][1] for g in groups])
    inputs = examples.inputs | {"geometry": torch.from_numpy(rows)}
    return Examples(inputs, examples.labels, examples.groups, examples.targets)


def run_egocentric_experiment(
    dataset_path: str | Path,
    *,
    ctx: ExperimentContext | None = None,
    root: str | Path | None = None,
    config: TrainConfig | None = None,
    pretrained_dir: str | Path | None = None,
    rows: Sequence[Row] = EGO_TABLE_ROWS,
    relations: Sequence[Relation] = RELATIONS,
    workers: int | ExecutorConfig = 1,
    labels: LabelSource = "robot",
    on_reading: str = "labelled",
    on_trial: Callable[[str], None] | None = None,
    on_done: Callable[[str], None] | None = None,
    train_accuracy: bool = False,
    joint_with: str | Path | None = None,
) -> ResultsDocument:
    """Table II and all twelve rows of Table A2 on the RGB-D trials of a dataset.

    labels: "robot" (each pair's label is the real robot's, as in the paper) or "trials"
    (each trial is labelled by its own outcome, e.g. a simulator's physics, and a pair by the
    majority of its trials'; `SCORING` says how each is scored, and meta["scoring"] names it).

    ctx: data and object embeddings (default: `prepare(root)`); config: seeds, epochs, batch
    size, learning rates (default: the paper's); pretrained_dir: the All Pairs object layers
    for the "pre" rows (`inon experiment allpairs` writes OUT/pretrained). Rows run as parallel
    jobs (`workers` processes), all seeds of a row together. Returns its `ResultsDocument`:
    per row, relation and fold the paper protocol (best epoch on that fold) and the honest
    one (test at the best dev epoch), the paper's figure, and the MC / random baselines over
    the covered pairs; meta holds the coverage of the Robot Pairs. `train_accuracy`:
    the egocentric rows record their train accuracy too (`ego_row`). `joint_with`: a second
    trial set whose train trials every egocentric row trains on beside the Robot Pairs' own
    (`inon.experiments.tables.egocentric.joint`; meta["joint_with"] names it); the rows without
    egocentric input, the baselines and every dev and test figure keep to the Robot Pairs.
    """
    start = time.perf_counter()
    unknown = [relation for relation in relations if relation not in RELATIONS]
    if unknown:
        raise ExperimentError(f"unknown relations {unknown}; expected some of {RELATIONS}")
    ctx = ctx if ctx is not None else prepare(None if root is None else Path(root))
    config = config if config is not None else TrainConfig()
    pretrained = None if pretrained_dir is None else Path(pretrained_dir)
    check_pretrained(rows, relations, pretrained)
    if joint_with is not None:
        check_joint_rows(rows)
    dataset, prepared = labelled_examples(
        dataset_path, ctx, labels, relations, on_trial, on_reading
    )
    examples, coverage = prepared.examples, prepared.coverage
    joint = None if joint_with is None else load_joint_set(joint_with, ctx, prepared, relations)
    with tempfile.TemporaryDirectory(prefix="inon-ego-examples-") as folder:
        examples_dir = Path(folder)
        for relation, by_fold in examples.items():
            for fold, fold_examples in by_fold.items():
                if fold == "train" and joint is not None:
                    fold_examples = joint.joined_to(relation, fold_examples)
                save_examples(examples_file(examples_dir, relation, fold), fold_examples)
        # A row without egocentric input reads the same object data in every trial of a
        # pair: it is the paper's object-data model, trained on the covered pairs (one
        # example per pair, as in Table A2), with the labels in use.
        jobs = robot_no_ego_jobs(
            ctx.embeddings,
            prepared.covered,
            config,
            pretrained,
            rows,
            relations,
            suffix=" (no ego)",
            cost=COST_NO_EGO,
        )
        jobs += [
            Job(
                f"Robot Pairs ego {relation.upper()} {row.label}",
                partial(
                    ego_row,
                    examples_dir=examples_dir,
                    relation=relation,
                    row=row,
                    config=config,
                    pretrained_dir=pretrained,
                    embeddings=ctx.embeddings,
                    pairs={
                        fold: prepared.pairs[relation][fold]
                        for fold in (FOLDS if row.geometry else EVAL_FOLDS)
                    },
                    geometry=ctx.physical.geometry if row.geometry else None,
                    train_accuracy=train_accuracy,
                ),
                cost=COST_ATTENTION
                if row.detector == "attention"
                else COST_EGO_OBJECT
                if row.uses_object_data
                else COST_EGO,
            )
            for relation in relations
            for row in rows
            if row.ego
        ]
        records = run_jobs(jobs, workers, on_done)
    for relation in relations:
        records += baseline_records(
            "robotpairs",
            relation,
            examples[relation]["train"].group_labels().numpy(),
            {fold: examples[relation][fold].group_labels().numpy() for fold in EVAL_FOLDS},
            config.seeds,
        )
    meta = ctx.metadata() | {
        "labels": labels,
        "scoring": SCORING[labels],
        "on_reading": on_reading if labels == "robot" else None,
        "train_config": config.as_dict(),
        "dataset": str(Path(dataset_path)),
        "dataset_trials": len(dataset),
        "trials_used": len(prepared.trial_keys),
        "coverage": tuple(coverage[r][f] for r in relations for f in FOLDS),  # FoldCoverage
        "pretrained_dir": None if pretrained is None else str(pretrained),
        "rows": [row.label for row in rows],
        "seconds": time.perf_counter() - start,
    }
    if joint is not None:
        meta["joint_with"] = joint.metadata()
    return ResultsDocument(EXPERIMENT_NAME, meta, tuple(records))
