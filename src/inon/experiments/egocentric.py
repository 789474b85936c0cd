"""The egocentric experiments on Robot Pairs: Table I (M_ego, M_ego+obj, M_ego+pre, majority
class, random) and the twelve ablation rows of Table A2, on the dev and test folds.

Works on any trial dataset that covers the Robot Pairs (the simulator's or a user's): each
Robot Pair's label (the robot's outcome, `inon.data.load_robot_pairs`) is given to every trial
of that pair found in the dataset; dataset pairs that are not Robot Pairs are ignored, and
Robot Pairs absent from the dataset are counted and reported. Each trial is one training
example; a pair's prediction is the majority vote over its trials (ties -> no).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import load_file, save

from inon._io import write_bytes, write_json, write_text
from inon.data import RobotPair, RobotPairs
from inon.errors import InonError
from inon.experiments.context import ExperimentContext, prepare
from inon.experiments.objectdata import (
    TrainConfig,
    _allpairs_row,
    baseline_records,
    load_pretrained,
    pretrained_path,
    robot_no_ego_row,
    summarise,
)
from inon.experiments.results import environment, markdown_table
from inon.experiments.runner import Job, run_jobs
from inon.experiments.spec import ROBOT_EGO_ROWS, ROBOT_NO_EGO_ROWS, TABLE_I_ROWS, Row
from inon.features.objects import ObjectEmbeddings
from inon.features.rgbd import trial_features
from inon.models.ego import EgoConfig, EgoModel, build_ego_model, load_pretrained_encoder
from inon.train.calibration import abstain, expected_calibration_error, fit_temperature, softmax
from inon.train.loop import Examples
from inon.trials import TrialDataset

FOLDS = ("train", "dev", "test")
EVAL_FOLDS = ("dev", "test")
RELATIONS = ("in", "on")


class ExperimentError(InonError):
    """An experiment that cannot run on the data it was given."""


@dataclass(frozen=True)
class MatchedPair:
    """A Robot Pair and the keys of its trials in the dataset (in trial order)."""

    pair: RobotPair
    keys: tuple[str, ...]

    def label(self, relation: str) -> int:
        label = self.pair.label(relation)
        if label is None:
            raise ExperimentError(
                f"{self.pair.grasped} + {self.pair.target} is not an {relation.upper()} pair"
            )
        return label


@dataclass(frozen=True)
class FoldCoverage:
    """How much of one fold's Robot Pairs (for one relation) the dataset holds."""

    relation: str
    fold: str
    expected: int  # Robot Pairs of this fold and relation
    found: int  # of them, pairs with at least one trial in the dataset
    trials: int  # trials of the found pairs
    missing: tuple[str, ...]  # "grasped + target" of the pairs with no trial

    def to_json(self) -> dict[str, Any]:
        return {
            "relation": self.relation,
            "fold": self.fold,
            "expected": self.expected,
            "found": self.found,
            "trials": self.trials,
            "missing": list(self.missing),
        }


def match_robot_pairs(
    dataset: TrialDataset, robot_pairs: RobotPairs, relation: str
) -> tuple[dict[str, list[MatchedPair]], dict[str, FoldCoverage]]:
    """The dataset's trials of each fold's Robot Pairs for `relation`, and the coverage."""
    if relation not in RELATIONS:
        raise ExperimentError(f"unknown relation {relation!r}; expected one of {RELATIONS}")
    trials_of_pair = dataset.pairs()
    matched: dict[str, list[MatchedPair]] = {}
    coverage: dict[str, FoldCoverage] = {}
    for fold in FOLDS:
        found: list[MatchedPair] = []
        missing: list[str] = []
        for pair in robot_pairs.get(fold, relation):
            keys = trials_of_pair.get((pair.grasped, pair.target))
            if keys:
                found.append(MatchedPair(pair, tuple(keys)))
            else:
                missing.append(f"{pair.grasped} + {pair.target}")
        matched[fold] = found
        coverage[fold] = FoldCoverage(
            relation=relation,
            fold=fold,
            expected=len(found) + len(missing),
            found=len(found),
            trials=sum(len(m.keys) for m in found),
            missing=tuple(missing),
        )
    return matched, coverage


LABEL_SOURCES = ("robot", "trials")


def relabel_from_trials(dataset: TrialDataset, robot_pairs: RobotPairs) -> RobotPairs:
    """The Robot Pairs with each pair's labels taken from its trials in the dataset (a
    simulator's outcomes, or a user's per-trial annotations) instead of the robot's: yes when
    every trial says yes, else no (mixed outcomes round to no, as the paper's). Pairs the
    dataset lacks keep the robot's label (they are reported missing and not used anyway)."""
    rows_of_pair: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in dataset.index:
        rows_of_pair.setdefault((row["grasped"], row["target"]), []).append(row)
    relabelled = []
    for pair in robot_pairs.pairs:
        rows = rows_of_pair.get((pair.grasped, pair.target))
        if not rows:
            relabelled.append(pair)
            continue
        labels = {}
        for relation in RELATIONS:
            if pair.label(relation) is None:
                continue  # not an IN pair (the target is no container)
            values = [row[f"label_{relation}"] for row in rows]
            if any(v is None for v in values):
                raise ExperimentError(
                    f"--labels trials: a trial of {pair.grasped} + {pair.target} has no "
                    f"{relation.upper()} label",
                    dataset.path,
                )
            labels[relation] = int(all(v == 1 for v in values))
        relabelled.append(
            replace(
                pair,
                label_in=labels.get("in"),
                label_on=labels["on"],
            )
        )
    return RobotPairs(relabelled, list(robot_pairs.skipped), robot_pairs.keep_maybe)


@dataclass(frozen=True)
class TrialFeatures:
    """The RGB-D features of a set of trials, computed once and shared by every row."""

    row_of: dict[str, int]
    color: np.ndarray  # (T, 4, 48, 64) float32
    depth: np.ndarray  # (T, 1, 48, 64) float32

    def take(self, keys: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        rows = [self.row_of[key] for key in keys]
        return self.color[rows], self.depth[rows]


def load_trial_features(
    dataset: TrialDataset, keys: Iterable[str], on_trial: Callable[[str], None] | None = None
) -> TrialFeatures:
    """Read each trial (pooled to 64x48 as it is read) and compute its RGB-D features."""
    unique = list(dict.fromkeys(keys))
    color = np.empty((len(unique), 4, 48, 64), np.float32)
    depth = np.empty((len(unique), 1, 48, 64), np.float32)
    for row, key in enumerate(unique):
        color[row], depth[row] = trial_features(dataset.get(key, pooled=True))
        if on_trial is not None:
            on_trial(key)
    return TrialFeatures({key: row for row, key in enumerate(unique)}, color, depth)


def example_arrays(
    matched: Sequence[MatchedPair],
    features: TrialFeatures,
    embeddings: ObjectEmbeddings,
    relation: str,
) -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor]:
    """One example per trial: inputs (color, depth, vision_delta, language_delta), the pair's
    label, and the index of its pair (for the majority vote)."""
    keys = [key for m in matched for key in m.keys]
    color, depth = features.take(keys)
    grasped = [m.pair.grasped for m in matched for _ in m.keys]
    target = [m.pair.target for m in matched for _ in m.keys]
    vision_delta, language_delta = embeddings.pair_deltas(grasped, target)
    labels = [m.label(relation) for m in matched for _ in m.keys]
    groups = [index for index, m in enumerate(matched) for _ in m.keys]
    inputs = {
        "color": torch.from_numpy(color),
        "depth": torch.from_numpy(depth),
        "vision_delta": torch.from_numpy(np.ascontiguousarray(vision_delta, np.float32)),
        "language_delta": torch.from_numpy(np.ascontiguousarray(language_delta, np.float32)),
    }
    return inputs, torch.tensor(labels, dtype=torch.int64), torch.tensor(groups, dtype=torch.int64)


# Every row of Table I and Table A2, once (Table I's Ego+L+V and Ego+L+V pre are A2 rows too).
EGO_TABLE_ROWS: tuple[Row, ...] = tuple(
    dict.fromkeys((*TABLE_I_ROWS, *ROBOT_NO_EGO_ROWS, *ROBOT_EGO_ROWS))
)
TABLE_I_LABELS = (*(row.label for row in TABLE_I_ROWS), "MC", "Random")
TABLE_A2_LABELS = (*(row.label for row in (*ROBOT_NO_EGO_ROWS, *ROBOT_EGO_ROWS)), "MC", "Random")
OBJECT_LAYER_PREFIX = "object_encoder."  # EgoModel's name for its ObjectPairEncoder
EXPERIMENT_NAME = "robotpairs_ego"


def lr_overrides(row: Row, relation: str, config: TrainConfig) -> dict[str, float]:
    """The paper's lr for the object-data layers of ON models (config.object_lr_on)."""
    if relation == "on" and row.uses_object_data:
        return {OBJECT_LAYER_PREFIX: config.object_lr_on}
    return {}


def constant_parameters(row: Row) -> tuple[str, ...]:
    """First-layer weights that only ever see zeros in this row's ablation (`run_seeds` leaves
    them out of the optimiser; results are unchanged)."""
    out: list[str] = []
    if not row.ego:
        out += ["color_net.conv.0.weight", "depth_net.conv.0.weight"]
    if row.uses_object_data and not row.vision:
        out.append(f"{OBJECT_LAYER_PREFIX}vision.0.weight")
    if row.uses_object_data and not row.language:
        out.append(f"{OBJECT_LAYER_PREFIX}language.0.weight")
    return tuple(out)


@dataclass
class PreparedTrials:
    """What the rows train and evaluate on, per relation and fold."""

    examples: dict[str, dict[str, Examples]]  # one example per trial; groups index `pairs`
    coverage: dict[str, dict[str, FoldCoverage]]
    pairs: dict[str, dict[str, list[tuple[str, str, int]]]]  # (grasped, target, label)
    trial_keys: set[str]  # every trial used
    covered: RobotPairs  # the Robot Pairs with trials, with the labels in use


def prepare_examples(
    dataset: TrialDataset,
    robot_pairs: RobotPairs,
    embeddings: ObjectEmbeddings,
    relations: Sequence[str] = RELATIONS,
    on_trial: Callable[[str], None] | None = None,
) -> PreparedTrials:
    """Examples per relation and fold (features of each trial computed once for all), the
    coverage of the Robot Pairs, and the pairs in group order."""
    matched = {
        relation: match_robot_pairs(dataset, robot_pairs, relation) for relation in relations
    }
    keys = [
        key
        for pairs, _ in matched.values()
        for fold in FOLDS
        for found in pairs[fold]
        for key in found.keys
    ]
    features = load_trial_features(dataset, keys, on_trial)
    examples: dict[str, dict[str, Examples]] = {}
    for relation, (pairs, coverage) in matched.items():
        for fold in FOLDS:
            if not pairs[fold]:
                raise ExperimentError(
                    f"the dataset holds no trial of any {fold} Robot Pair for "
                    f"{relation.upper()} ({coverage[fold].expected} expected)",
                    dataset.path,
                )
        examples[relation] = {
            fold: Examples(*example_arrays(pairs[fold], features, embeddings, relation))
            for fold in FOLDS
        }
    return PreparedTrials(
        examples=examples,
        coverage={relation: coverage for relation, (_, coverage) in matched.items()},
        pairs={
            relation: {
                fold: [(m.pair.grasped, m.pair.target, m.label(relation)) for m in found[fold]]
                for fold in FOLDS
            }
            for relation, (found, _) in matched.items()
        },
        trial_keys=set(keys),
        covered=RobotPairs(
            list(
                {
                    (m.pair.grasped, m.pair.target, m.pair.fold): m.pair
                    for found, _ in matched.values()
                    for fold in FOLDS
                    for m in found[fold]
                }.values()
            ),
            list(robot_pairs.skipped),
            robot_pairs.keep_maybe,
        ),
    )


def save_examples(path: Path, examples: Examples) -> None:
    """Examples as one safetensors file, so worker processes read them instead of unpickling."""
    tensors = {f"input.{k}": v.contiguous() for k, v in examples.inputs.items()}
    tensors |= {"labels": examples.labels, "groups": examples.groups}
    write_bytes(path, save(tensors))


def load_examples(path: Path) -> Examples:
    tensors = load_file(path)
    inputs = {k[len("input.") :]: v for k, v in tensors.items() if k.startswith("input.")}
    return Examples(inputs, tensors["labels"], tensors["groups"])


def model_builder(
    row: Row, relation: str, embeddings: ObjectEmbeddings, pretrained_dir: Path | None
) -> Callable[[int], EgoModel]:
    """build(seed) for one row: M_ego for a row without object data, else M_ego+obj; for a
    "pre" row the object layers start from seed `seed`'s All Pairs model of the same
    modalities (its best All Pairs dev epoch; `inon experiment allpairs` writes them)."""
    config = EgoConfig(
        object_data=row.uses_object_data,
        vision_dim=int(embeddings.vision.shape[1]) if row.uses_object_data else 0,
        language_dim=int(embeddings.language.shape[1]) if row.uses_object_data else 0,
    )
    source = None
    if row.pretrained:
        if pretrained_dir is None:
            raise ExperimentError(f"row {row.label!r} needs All Pairs pretrained object layers")
        source = pretrained_path(pretrained_dir, relation, _allpairs_row(row))

    def build(seed: int) -> EgoModel:
        model = build_ego_model(config, seed)
        if source is not None:
            load_pretrained_encoder(model, load_pretrained(source, seed, embeddings))
        return model

    return build


def ego_row(
    examples_dir: Path,
    relation: str,
    row: Row,
    config: TrainConfig,
    pretrained_dir: Path | None,
    embeddings: ObjectEmbeddings,
    pairs: dict[str, list[tuple[str, str, int]]],
) -> list[dict[str, Any]]:
    """One row and relation of Table I / A2 on the trials (a worker job): all seeds trained
    together; the records of both protocols on dev and test, with every seed's per-pair
    predictions at its dev-chosen epoch (`pairs`: fold -> pairs in group order)."""
    examples = {
        fold: load_examples(examples_dir / f"{relation}-{fold}.safetensors").zeroed(
            row.zeroed_inputs
        )
        for fold in FOLDS
    }
    runs = config.run(
        model_builder(row, relation, embeddings, pretrained_dir),
        examples["train"],
        {fold: examples[fold] for fold in EVAL_FOLDS},
        relation,
        constant_parameters(row),
        lr_overrides=lr_overrides(row, relation, config),
        keep_state_for=None,  # the protocols need the accuracies only
    )
    return summarise("robotpairs", row.label, relation, runs, pairs)


def _check_pretrained(
    rows: Sequence[Row], relations: Sequence[str], pretrained_dir: Path | None
) -> None:
    needed = [(relation, row) for relation in relations for row in rows if row.pretrained]
    if not needed:
        return
    if pretrained_dir is None:
        raise ExperimentError(
            "the 'pre' rows need All Pairs pretraining: run `inon experiment allpairs` and pass "
            "its pretrained/ folder"
        )
    for relation, row in needed:
        path = pretrained_path(pretrained_dir, relation, _allpairs_row(row))
        if not path.is_file():
            raise ExperimentError(
                f"no All Pairs pretraining for {relation.upper()} {row.label} (run "
                "`inon experiment allpairs` first)",
                path,
            )


def _labelled_examples(
    dataset_path: str | Path,
    ctx: ExperimentContext,
    labels: str,
    relations: Sequence[str],
    on_trial: Callable[[str], None] | None,
) -> tuple[TrialDataset, PreparedTrials]:
    """The dataset and its examples, each pair labelled by the robot or by its own trials."""
    if labels not in LABEL_SOURCES:
        raise ExperimentError(f"labels must be one of {LABEL_SOURCES}, got {labels!r}")
    dataset = TrialDataset.open(dataset_path)
    robot_pairs = (
        relabel_from_trials(dataset, ctx.robot_pairs) if labels == "trials" else ctx.robot_pairs
    )
    return dataset, prepare_examples(dataset, robot_pairs, ctx.embeddings, relations, on_trial)


def run_egocentric_experiment(
    dataset_path: str | Path,
    *,
    ctx: ExperimentContext | None = None,
    root: str | Path | None = None,
    config: TrainConfig | None = None,
    pretrained_dir: str | Path | None = None,
    rows: Sequence[Row] = EGO_TABLE_ROWS,
    relations: Sequence[str] = RELATIONS,
    workers: int = 1,
    labels: str = "robot",
    on_trial: Callable[[str], None] | None = None,
    on_done: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Table I and all twelve rows of Table A2 on the RGB-D trials of a dataset.

    labels: "robot" (each pair's label is the real robot's, as in the paper) or "trials"
    (each pair's label comes from its trials' own labels, e.g. a simulator's physics).

    ctx: data and object embeddings (default: `prepare(root)`); config: seeds, epochs, batch
    size, learning rates (default: the paper's); pretrained_dir: the All Pairs object layers
    for the "pre" rows (`inon experiment allpairs` writes OUT/pretrained). Rows run as parallel
    jobs (`workers` processes), all seeds of a row together. Returns {"experiment", "meta",
    "records"}: per row, relation and fold the paper protocol (best epoch on that fold) and the
    honest one (test at the best dev epoch), the paper's figure, and the MC / random baselines
    over the covered pairs; meta holds the coverage of the Robot Pairs.
    """
    start = time.perf_counter()
    unknown = [relation for relation in relations if relation not in RELATIONS]
    if unknown:
        raise ExperimentError(f"unknown relations {unknown}; expected some of {RELATIONS}")
    ctx = ctx if ctx is not None else prepare(None if root is None else Path(root))
    config = config if config is not None else TrainConfig()
    pretrained = None if pretrained_dir is None else Path(pretrained_dir)
    _check_pretrained(rows, relations, pretrained)
    dataset, prepared = _labelled_examples(dataset_path, ctx, labels, relations, on_trial)
    examples, coverage = prepared.examples, prepared.coverage
    with tempfile.TemporaryDirectory(prefix="inon-ego-examples-") as folder:
        examples_dir = Path(folder)
        for relation, by_fold in examples.items():
            for fold, fold_examples in by_fold.items():
                save_examples(examples_dir / f"{relation}-{fold}.safetensors", fold_examples)
        # A row without egocentric input reads the same object data in every trial of a
        # pair: it is the paper's object-data model, trained on the covered pairs (one
        # example per pair, as in Table A2), with the labels in use.
        jobs = [
            Job(
                f"Robot Pairs {relation.upper()} {row.label} (no ego)",
                robot_no_ego_row,
                (ctx.embeddings, prepared.covered, relation, row, config, pretrained),
                cost=0.1,
            )
            for relation in relations
            for row in rows
            if not row.ego
        ]
        jobs += [
            Job(
                f"Robot Pairs ego {relation.upper()} {row.label}",
                ego_row,
                (
                    examples_dir,
                    relation,
                    row,
                    config,
                    pretrained,
                    ctx.embeddings,
                    {fold: prepared.pairs[relation][fold] for fold in EVAL_FOLDS},
                ),
                cost=1.3 if row.uses_object_data else 1.0,  # measured: ~85 s and ~65 s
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
        "train_config": config.as_dict(),
        "dataset": str(Path(dataset_path)),
        "dataset_trials": len(dataset),
        "trials_used": len(prepared.trial_keys),
        "coverage": [coverage[r][f].to_json() for r in relations for f in FOLDS],
        "pretrained_dir": None if pretrained is None else str(pretrained),
        "seconds": time.perf_counter() - start,
    }
    return {"experiment": EXPERIMENT_NAME, "meta": meta, "records": records}


def render_markdown(result: dict[str, Any]) -> str:
    """Coverage of the Robot Pairs, then Table I and Table A2 beside the paper's numbers."""
    meta = result["meta"]
    lines = [
        f"Trials: `{meta['dataset']}` ({meta['trials_used']} of {meta['dataset_trials']} "
        "trials belong to Robot Pairs).",
        "",
        "| relation | fold | Robot Pairs found | trials | missing (first 5) |",
        "|---|---|---:|---:|---|",
    ]
    for row in meta["coverage"]:
        missing = ", ".join(row["missing"][:5]) + (" …" if len(row["missing"]) > 5 else "")
        lines.append(
            f"| {row['relation']} | {row['fold']} | {row['found']}/{row['expected']} "
            f"| {row['trials']} | {missing or '—'} |"
        )
    records = result["records"]
    tables = (
        ("Table I — egocentric models on Robot Pairs (RGB-D trials)", TABLE_I_LABELS),
        ("Table A2 — ablations on Robot Pairs (RGB-D trials)", TABLE_A2_LABELS),
    )
    for title, labels in tables:
        chosen = [record for record in records if record["row"] in labels]
        if chosen:
            lines += ["", markdown_table(chosen, title)]
    return "\n".join(lines) + "\n"


def write_egocentric_results(out_dir: str | Path, result: dict[str, Any]) -> tuple[Path, Path]:
    """`<out>/robotpairs_ego.json` (every number, with the environment) and `.md`."""
    out_dir = Path(out_dir)
    json_path = out_dir / f"{EXPERIMENT_NAME}.json"
    md_path = out_dir / f"{EXPERIMENT_NAME}.md"
    document = dict(result) | {"meta": result["meta"] | {"environment": environment()}}
    write_json(json_path, document)
    write_text(md_path, render_markdown(result))
    return json_path, md_path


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
    relations: Sequence[str] = RELATIONS,
    labels: str = "robot",
    on_trial: Callable[[str], None] | None = None,
    on_epoch: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Train one row's IN and ON models on the dataset's train Robot Pairs and save them as a
    model folder for `inon predict` (`inon.predict.Predictor`).

    The weights kept are those of the epoch with the best dev accuracy (the honest choice);
    returns what was saved: row, seed, per relation that epoch and its dev and test accuracy.
    """
    from inon.predict import save_predictor  # predict imports the models, not experiments

    rows = {row.label: row for row in EGO_TABLE_ROWS}
    if row_label not in rows:
        raise ExperimentError(f"unknown row {row_label!r}; choose from {', '.join(rows)}")
    row = rows[row_label]
    ctx = ctx if ctx is not None else prepare(None if root is None else Path(root))
    config = config if config is not None else TrainConfig()
    pretrained = None if pretrained_dir is None else Path(pretrained_dir)
    _check_pretrained([row], relations, pretrained)
    dataset, prepared = _labelled_examples(dataset_path, ctx, labels, relations, on_trial)
    examples, coverage = prepared.examples, prepared.coverage
    models: dict[str, EgoModel] = {}
    summary: dict[str, Any] = {}
    for relation in relations:
        by_fold = {fold: e.zeroed(row.zeroed_inputs) for fold, e in examples[relation].items()}
        build = model_builder(row, relation, ctx.embeddings, pretrained)
        runs = replace(config, seeds=(seed,)).run(
            build,
            by_fold["train"],
            {fold: by_fold[fold] for fold in EVAL_FOLDS},
            relation,
            constant_parameters(row),
            lr_overrides=lr_overrides(row, relation, config),
            keep_state_for="dev",
            on_epoch=on_epoch,
        )
        history = runs.histories[0]
        model = build(seed)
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
    metadata = {
        "temperature": {r: summary[r]["calibration"]["temperature"] for r in summary},
        "row": row.label,
        "labels": labels,
        "seed": seed,
        "train_config": config.as_dict(),
        "dataset": str(Path(dataset_path)),
        "relations": summary,
    }
    save_predictor(
        out_dir,
        models,
        embeddings=ctx.embeddings if row.uses_object_data else None,
        metadata=metadata,
    )
    return metadata
