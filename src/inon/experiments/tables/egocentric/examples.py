"""Training examples from trials: each trial's RGB-D features computed once, one example per
trial (its pair's label, and the pair's index for the majority vote), per relation and fold;
and the examples as safetensors files, so worker processes read them instead of unpickling."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, save

from inon._io import write_bytes
from inon.choices import (
    FOLDS,
    LABEL_SOURCES,
    LOCATIONS,
    RELATIONS,
    Fold,
    LabelSource,
    Locations,
    Relation,
)
from inon.data import RobotPairs
from inon.data.readings import read_on
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.tables.egocentric.matching import (
    FoldCoverage,
    MatchedPair,
    match_robot_pairs,
    relabel_from_trials,
    trial_labels,
)
from inon.features.objects import ObjectEmbeddings
from inon.features.relief import RELIEF_CHANNELS, WINDOW, given_relief, trial_relief
from inon.features.rgbd import trial_features
from inon.models.inputs import ModelInputs, scan_inputs
from inon.train.loop import Examples
from inon.trials import TrialDataset

ListedPair = tuple[str, str, int]  # (grasped, target, label)


@dataclass(frozen=True)
class TrialFeatures:
    """The RGB-D features of a set of trials, computed once and shared by every row."""

    row_of: dict[str, int]
    color: np.ndarray  # (T, 4, 48, 64) float32
    depth: np.ndarray  # (T, 1, 48, 64) float32
    relief: np.ndarray  # (T, 5, 32, 32) float32: M_att's input (`inon.features.relief`)

    def take(self, keys: Sequence[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rows = [self.row_of[key] for key in keys]
        return self.color[rows], self.depth[rows], self.relief[rows]


def load_trial_features(
    dataset: TrialDataset,
    keys: Iterable[str],
    on_trial: Callable[[str], None] | None = None,
    locations: Locations = "found",
) -> TrialFeatures:
    """Read each trial (pooled to 64x48 as it is read) and compute its RGB-D features; M_att's
    window on O_T found in the pre scan ("found") or at the trial's recorded target location
    ("given": `inon.features.relief.given_relief`, as `inon predict` reads a located scan)."""
    if locations not in LOCATIONS:
        raise ExperimentError(f"locations must be one of {LOCATIONS}, got {locations!r}")
    relief_of = trial_relief if locations == "found" else given_relief
    unique = list(dict.fromkeys(keys))
    color = np.empty((len(unique), 4, 48, 64), np.float32)
    depth = np.empty((len(unique), 1, 48, 64), np.float32)
    relief = np.empty((len(unique), RELIEF_CHANNELS, WINDOW, WINDOW), np.float32)
    for row, key in enumerate(unique):
        trial = dataset.get(key, pooled=True)
        color[row], depth[row] = trial_features(trial)
        relief[row] = relief_of(trial)
        if on_trial is not None:
            on_trial(key)
    return TrialFeatures({key: row for row, key in enumerate(unique)}, color, depth, relief)


def example_arrays(
    matched: Sequence[MatchedPair],
    features: TrialFeatures,
    embeddings: ObjectEmbeddings,
    relation: Relation,
    own_labels: Mapping[str, Mapping[Relation, int | None]] | None = None,
) -> tuple[ModelInputs, torch.Tensor, torch.Tensor]:
    """One example per trial: inputs (color, depth, relief, vision_delta, language_delta), its
    label (the pair's, or with `own_labels` (key -> relation -> label) the trial's own), and
    the index of its pair (for the majority vote)."""
    keys = [key for m in matched for key in m.keys]
    color, depth, relief = features.take(keys)
    grasped = [m.pair.grasped for m in matched for _ in m.keys]
    target = [m.pair.target for m in matched for _ in m.keys]
    object_deltas = embeddings.pair_deltas(grasped, target)
    labels = [
        m.label(relation) if own_labels is None else _own_label(own_labels, key, relation)
        for m in matched
        for key in m.keys
    ]
    groups = [index for index, m in enumerate(matched) for _ in m.keys]
    inputs = scan_inputs(color, depth, relief, object_deltas)
    return inputs, torch.tensor(labels, dtype=torch.int64), torch.tensor(groups, dtype=torch.int64)


def _own_label(
    own_labels: Mapping[str, Mapping[Relation, int | None]], key: str, relation: Relation
) -> int:
    label = own_labels.get(key, {}).get(relation)
    if label is None:
        raise ExperimentError(f"trial {key} has no {relation.upper()} label of its own")
    return int(label)


@dataclass
class PreparedTrials:
    """What the rows train and evaluate on, per relation and fold."""

    examples: dict[Relation, dict[Fold, Examples]]  # one example per trial; groups index `pairs`
    coverage: dict[Relation, dict[Fold, FoldCoverage]]
    pairs: dict[Relation, dict[Fold, list[ListedPair]]]
    trial_keys: set[str]  # every trial used
    covered: RobotPairs  # the Robot Pairs with trials, with the labels in use


def prepare_examples(
    dataset: TrialDataset,
    robot_pairs: RobotPairs,
    embeddings: ObjectEmbeddings,
    relations: Sequence[Relation] = RELATIONS,
    on_trial: Callable[[str], None] | None = None,
    own_labels: Mapping[str, Mapping[Relation, int | None]] | None = None,
    required_folds: Sequence[Fold] = FOLDS,
    locations: Locations = "found",
) -> PreparedTrials:
    """Examples per relation and fold (features of each trial computed once for all), the
    coverage of the Robot Pairs, and the pairs in group order. With `own_labels` (key ->
    relation -> label) each trial is labelled by its own outcome (`example_arrays`).

    Each of `required_folds` must hold a pair (else an error naming the dataset); a fold
    outside them that holds none has no examples (e.g. a pretraining set of train pairs
    only). `locations`: where M_att's window goes (`load_trial_features`)."""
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
    features = load_trial_features(dataset, keys, on_trial, locations)
    examples: dict[Relation, dict[Fold, Examples]] = {}
    for relation, (pairs, coverage) in matched.items():
        for fold in required_folds:
            if not pairs[fold]:
                raise ExperimentError(
                    f"the dataset holds no trial of any {fold} Robot Pair for "
                    f"{relation.upper()} ({coverage[fold].expected} expected)",
                    dataset.path,
                )
        examples[relation] = {
            fold: Examples(*example_arrays(pairs[fold], features, embeddings, relation, own_labels))
            for fold in FOLDS
            if pairs[fold]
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


def labelled_examples(
    dataset_path: str | Path,
    ctx: ExperimentContext,
    labels: LabelSource,
    relations: Sequence[Relation],
    on_trial: Callable[[str], None] | None = None,
    on_reading: str = "labelled",
    locations: Locations = "found",
) -> tuple[TrialDataset, PreparedTrials]:
    """The dataset and its examples, each pair labelled by the robot (its ON labels read as
    `on_reading`, `inon.data.readings`; every trial of a pair takes its label) or by its own
    trials ("trials": each trial takes its own label, a pair the majority of its trials',
    `relabel_from_trials`, so that a pair's truth and its voted prediction are aggregated
    alike)."""
    if labels not in LABEL_SOURCES:
        raise ExperimentError(f"labels must be one of {LABEL_SOURCES}, got {labels!r}")
    dataset = TrialDataset.open(dataset_path)
    robot_pairs = (
        relabel_from_trials(dataset, ctx.robot_pairs)
        if labels == "trials"
        else read_on(ctx.robot_pairs, on_reading)
    )
    own = trial_labels(dataset) if labels == "trials" else None
    return dataset, prepare_examples(
        dataset, robot_pairs, ctx.embeddings, relations, on_trial, own, locations=locations
    )


def examples_file(folder: Path, relation: Relation, fold: Fold) -> Path:
    return folder / f"{relation}-{fold}.safetensors"


def save_examples(path: Path, examples: Examples) -> None:
    """Examples as one safetensors file (see the module doc)."""
    tensors = {f"input.{k}": v.contiguous() for k, v in examples.inputs.items()}
    tensors |= {"labels": examples.labels, "groups": examples.groups}
    write_bytes(path, save(tensors))


def load_examples(path: Path) -> Examples:
    tensors = load_file(path)
    inputs = {k[len("input.") :]: v for k, v in tensors.items() if k.startswith("input.")}
    return Examples(inputs, tensors["labels"], tensors["groups"])
