"""The egocentric experiments on Robot Pairs: Table I (M_ego, M_ego+obj, M_ego+pre, majority
class, random) and the twelve ablation rows of Table A2, on the dev and test folds.

Works on any trial dataset that covers the Robot Pairs (the simulator's or a user's): each
Robot Pair's label (the robot's outcome, `inon.data.load_robot_pairs`) is given to every trial
of that pair found in the dataset; dataset pairs that are not Robot Pairs are ignored, and
Robot Pairs absent from the dataset are counted and reported. Each trial is one training
example; a pair's prediction is the majority vote over its trials (ties -> no).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import torch

from inon.data import (
    RobotPair,
    RobotPairs,
    load_all_pairs,
    load_manifest,
    load_objects,
    load_robot_pairs,
)
from inon.errors import InonError
from inon.features.objects import ObjectEmbeddings, encode_objects
from inon.features.rgbd import trial_features
from inon.models.baselines import majority_accuracy, random_accuracies
from inon.models.ego import EgoConfig, EgoModel, build_ego_model, load_pretrained_encoder
from inon.models.object_data import ObjectDataClassifier
from inon.train.loop import Examples
from inon.train.protocol import PAPER_SEEDS, SeedRuns, run_seeds, unstack_state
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


@dataclass(frozen=True)
class EgoRow:
    """One model row: which inputs it sees. language/vision: "on" (trained from scratch),
    "pre" (object layers initialised from All Pairs pretraining) or None (zeroed)."""

    label: str  # the paper's row name, as in paper_numbers.json
    ego: bool
    language: str | None
    vision: str | None

    @property
    def object_data(self) -> bool:
        return self.language is not None or self.vision is not None

    @property
    def pretrained(self) -> bool:
        return "pre" in (self.language, self.vision)

    @property
    def zeroed(self) -> tuple[str, ...]:
        """The inputs this row sets to zeros at train and test time (the ablation)."""
        keys: list[str] = []
        if not self.ego:
            keys += ["color", "depth"]
        if self.object_data and self.language is None:
            keys.append("language_delta")
        if self.object_data and self.vision is None:
            keys.append("vision_delta")
        return tuple(keys)


# Table I of the paper (model rows; MC and Random are added as baselines).
TABLE_I = (
    EgoRow("Ego", ego=True, language=None, vision=None),
    EgoRow("Ego+L+V", ego=True, language="on", vision="on"),
    EgoRow("Ego+L+V pre", ego=True, language="pre", vision="pre"),
)
# Table A2: the twelve ablations of M_ego+obj / M_ego+pre on Robot Pairs.
TABLE_A2 = (
    EgoRow("L", ego=False, language="on", vision=None),
    EgoRow("L pre", ego=False, language="pre", vision=None),
    EgoRow("V", ego=False, language=None, vision="on"),
    EgoRow("V pre", ego=False, language=None, vision="pre"),
    EgoRow("L+V", ego=False, language="on", vision="on"),
    EgoRow("L+V pre", ego=False, language="pre", vision="pre"),
    EgoRow("Ego+L", ego=True, language="on", vision=None),
    EgoRow("Ego+L pre", ego=True, language="pre", vision=None),
    EgoRow("Ego+V", ego=True, language=None, vision="on"),
    EgoRow("Ego+V pre", ego=True, language=None, vision="pre"),
    EgoRow("Ego+L+V", ego=True, language="on", vision="on"),
    EgoRow("Ego+L+V pre", ego=True, language="pre", vision="pre"),
)
TABLES: dict[str, tuple[EgoRow, ...]] = {"I": TABLE_I, "A2": TABLE_A2}
BASELINES = ("MC", "Random")
OBJECT_LAYER_PREFIX = "object_encoder."
# The paper's learning rates: 0.01, and 0.001 for the object-data layers of ON models.
LEARNING_RATE = 0.01
OBJECT_LEARNING_RATE_ON = 0.001

# (relation, use_language, use_vision, seed) -> ObjectPairEncoder state pretrained on All Pairs
PretrainedEncoders = Callable[[str, bool, bool, int], Mapping[str, torch.Tensor]]
Progress = Callable[[int, int, str], None]  # (done, total, what is running)


@dataclass
class RelationData:
    """The train/dev/test Examples of one relation, and its coverage of the Robot Pairs."""

    relation: str
    examples: dict[str, Examples]
    coverage: dict[str, FoldCoverage]


def prepare_relations(
    dataset: TrialDataset,
    robot_pairs: RobotPairs,
    embeddings: ObjectEmbeddings,
    relations: Sequence[str] = RELATIONS,
    on_trial: Callable[[str], None] | None = None,
) -> dict[str, RelationData]:
    """Examples per relation and fold, with each trial's features computed once for all."""
    matched = {
        relation: match_robot_pairs(dataset, robot_pairs, relation) for relation in relations
    }
    keys = [
        key
        for pairs, _ in matched.values()
        for fold in FOLDS
        for m in pairs[fold]
        for key in m.keys
    ]
    features = load_trial_features(dataset, keys, on_trial)
    prepared: dict[str, RelationData] = {}
    for relation, (pairs, coverage) in matched.items():
        for fold in FOLDS:
            if not pairs[fold]:
                raise ExperimentError(
                    f"the dataset holds no trial of any {fold} Robot Pair for "
                    f"{relation.upper()} ({coverage[fold].expected} expected)",
                    dataset.path,
                )
        examples = {
            fold: Examples(*example_arrays(pairs[fold], features, embeddings, relation))
            for fold in FOLDS
        }
        prepared[relation] = RelationData(relation, examples, coverage)
    return prepared


def model_builder(
    row: EgoRow,
    relation: str,
    embeddings: ObjectEmbeddings,
    pretrained: PretrainedEncoders | None,
) -> Callable[[int], EgoModel]:
    """build(seed) for one row: M_ego for a row without object data, else M_ego+obj, with the
    object layers copied from pretraining for a "pre" row."""
    config = EgoConfig(
        object_data=row.object_data,
        vision_dim=int(embeddings.vision.shape[1]) if row.object_data else 0,
        language_dim=int(embeddings.language.shape[1]) if row.object_data else 0,
    )
    if row.pretrained and pretrained is None:
        raise ExperimentError(f"row {row.label!r} needs All Pairs pretrained object layers")

    def build(seed: int) -> EgoModel:
        model = build_ego_model(config, seed)
        if row.pretrained and pretrained is not None:
            state = pretrained(relation, row.language is not None, row.vision is not None, seed)
            load_pretrained_encoder(model, state)
        return model

    return build


def fit_options(row: EgoRow, relation: str) -> dict[str, Any]:
    """lr and per-layer overrides of the paper's protocol for one row and relation."""
    overrides = (
        {OBJECT_LAYER_PREFIX: OBJECT_LEARNING_RATE_ON}
        if row.object_data and relation == "on"
        else None
    )
    return {"lr": LEARNING_RATE, "lr_overrides": overrides}


def default_pretrained_encoders(
    root: str | Path | None,
    embeddings: ObjectEmbeddings,
    seeds: Sequence[int],
    *,
    epochs: int = 30,
    batch_size: int = 8,
) -> PretrainedEncoders:
    """All Pairs pretraining of the object layers, as the paper's M_ego+pre uses.

    For a relation and an ablation (which of language and vision are kept), M_obj classifiers
    (`ObjectDataClassifier`, one per seed, trained together) learn the All Pairs train fold with
    the same inputs zeroed, for `epochs` epochs at lr 0.01; each seed's encoder state at its
    epoch of best All Pairs dev accuracy is kept (chosen on All Pairs dev: no Robot Pair is
    seen). Each combination trains once, on its first request.
    """
    all_pairs = load_all_pairs(root)
    seeds = list(seeds)
    cache: dict[tuple[str, bool, bool], dict[int, dict[str, torch.Tensor]]] = {}

    def examples(fold: str, relation: str, zeroed: Sequence[str]) -> Examples:
        pairs = all_pairs.get(fold, relation)
        vision_delta, language_delta = embeddings.pair_deltas(
            [p.grasped for p in pairs], [p.target for p in pairs])
        return Examples(
            {"vision_delta": torch.from_numpy(np.ascontiguousarray(vision_delta, np.float32)),
             "language_delta": torch.from_numpy(np.ascontiguousarray(language_delta,
                                                                     np.float32))},
            torch.tensor([p.label for p in pairs], dtype=torch.int64),
            torch.arange(len(pairs)),
        ).zeroed(zeroed)

    def pretrained(relation: str, language: bool, vision: bool, seed: int
                   ) -> Mapping[str, torch.Tensor]:
        key = (relation, language, vision)
        if key not in cache:
            zeroed = [name for name, kept in (("language_delta", language),
                                              ("vision_delta", vision)) if not kept]
            vision_dim, language_dim = embeddings.vision.shape[1], embeddings.language.shape[1]
            runs = run_seeds(
                lambda _: ObjectDataClassifier(int(vision_dim), int(language_dim)),
                examples("train", relation, zeroed), {"dev": examples("dev", relation, zeroed)},
                seeds, epochs=epochs, batch_size=batch_size, lr=LEARNING_RATE,
                keep_state_for="dev",
            )
            prefix = "encoder."
            cache[key] = {
                run_seed: {name[len(prefix):]: value for name, value in
                           unstack_state(runs, run_seed).items() if name.startswith(prefix)}
                for run_seed in seeds
            }
        if seed not in cache[key]:
            raise ExperimentError(f"no pretraining for seed {seed}; pretrained seeds: {seeds}")
        return cache[key][seed]

    return pretrained


def _rounded(values: tuple[float, float]) -> dict[str, float]:
    return {"mean": round(values[0], 4), "std": round(values[1], 4)}


def _paper_reported(label: str, fold: str, relation: str) -> dict[str, float] | None:
    entry = paper_numbers().get("robotpairs", {}).get(fold, {}).get(label, {}).get(relation)
    return None if entry is None else {"mean": float(entry[0]), "std": float(entry[1])}


def paper_numbers() -> dict[str, Any]:
    """The paper's own accuracies (Tables I, A1, A2), shipped as data with the package."""
    text = resources.files("inon.experiments").joinpath("paper_numbers.json").read_text("utf-8")
    return dict(json.loads(text))


def run_egocentric_experiment(
    dataset_path: str | Path,
    *,
    root: str | Path | None = None,
    embeddings: ObjectEmbeddings | None = None,
    pretrained: PretrainedEncoders | None = None,
    seeds: Iterable[int] = PAPER_SEEDS,
    epochs: int = 30,
    batch_size: int = 8,
    relations: Sequence[str] = RELATIONS,
    tables: Sequence[str] = ("I", "A2"),
    pretrain_epochs: int | None = None,
    on_progress: Progress | None = None,
) -> dict[str, Any]:
    """Run Table I and Table A2 on the Robot Pairs of a trial dataset; returns JSON-able results.

    root: the paper's data (default: the installed copy). embeddings: object embeddings
    (default: `encode_objects` with the default encoders). pretrained: All Pairs pretrained
    object layers for the "pre" rows (default: `default_pretrained_encoders`, for
    `pretrain_epochs` epochs, default `epochs`).
    Each distinct model configuration runs once per relation (all seeds together), even when it
    appears in both tables; on_progress(done, total, what) counts its epochs. Reported per row,
    relation and fold: "paper" (best accuracy over the epochs on that fold, what the paper
    reports) and, for test, "honest" (test accuracy at the epoch of best dev accuracy).
    """
    seeds = list(seeds)
    if not seeds or epochs < 1:
        raise ExperimentError("need at least one seed and one epoch")
    unknown = [t for t in tables if t not in TABLES]
    if unknown:
        raise ExperimentError(f"unknown tables {unknown}; choose from {sorted(TABLES)}")
    dataset = TrialDataset.open(dataset_path)
    robot_pairs = load_robot_pairs(root)
    if embeddings is None:
        embeddings = encode_objects(load_objects(root))
    rows = list(dict.fromkeys(row for table in tables for row in TABLES[table]))
    if pretrained is None and any(row.pretrained for row in rows):
        pretrained = default_pretrained_encoders(
            root, embeddings, seeds, epochs=epochs if pretrain_epochs is None else pretrain_epochs,
            batch_size=batch_size)

    runs_total = len(rows) * len(relations) * epochs  # seeds train together
    trial_count = 0
    done = 0

    def report(what: str) -> None:
        if on_progress is not None:
            on_progress(done, runs_total, what)

    def count_trial(_: str) -> None:
        nonlocal trial_count
        trial_count += 1
        report(f"features of trial {trial_count}")

    prepared = prepare_relations(dataset, robot_pairs, embeddings, relations, count_trial)
    results: list[dict[str, Any]] = []
    runs: dict[tuple[EgoRow, str], SeedRuns] = {}
    for relation in relations:
        data = prepared[relation]
        for row in rows:
            train = data.examples["train"].zeroed(row.zeroed)
            evals = {fold: data.examples[fold].zeroed(row.zeroed) for fold in EVAL_FOLDS}

            def epoch_done(epoch: int, row: EgoRow = row, relation: str = relation) -> None:
                nonlocal done
                done += 1
                report(f"{row.label} {relation.upper()} epoch {epoch + 1}/{epochs}")

            report(f"{row.label} {relation.upper()}")
            runs[(row, relation)] = run_seeds(
                model_builder(row, relation, embeddings, pretrained),
                train,
                evals,
                seeds,
                on_epoch=epoch_done,
                epochs=epochs,
                batch_size=batch_size,
                keep_state_for=None,
                **fit_options(row, relation),
            )
    for table in tables:
        for row in TABLES[table]:
            for relation in relations:
                seed_runs = runs[(row, relation)]
                for fold in EVAL_FOLDS:
                    results.append(
                        {
                            "table": table,
                            "label": row.label,
                            "ego": row.ego,
                            "language": row.language,
                            "vision": row.vision,
                            "relation": relation,
                            "fold": fold,
                            "paper": _rounded(seed_runs.paper(fold)),
                            "honest": (
                                _rounded(seed_runs.honest(fold, select="dev"))
                                if fold != "dev"
                                else None
                            ),
                            "per_seed_paper": [round(v, 4) for v in seed_runs.per_seed_paper(fold)],
                            "paper_reported": _paper_reported(row.label, fold, relation),
                        }
                    )
    baselines = []
    for relation in relations:
        data = prepared[relation]
        train_labels = data.examples["train"].group_labels().numpy()
        for fold in EVAL_FOLDS:
            labels = data.examples[fold].group_labels().numpy()
            majority = majority_accuracy(train_labels, labels)
            random_scores = random_accuracies(labels, seeds)
            for label, values in (
                ("MC", (majority, 0.0)),
                ("Random", (float(np.mean(random_scores)), float(np.std(random_scores)))),
            ):
                baselines.append(
                    {
                        "table": "I",
                        "label": label,
                        "relation": relation,
                        "fold": fold,
                        "paper": _rounded(values),
                        "honest": _rounded(values) if fold != "dev" else None,
                        "paper_reported": _paper_reported(label, fold, relation),
                    }
                )
    return {
        "experiment": "robotpairs-egocentric",
        "dataset": str(Path(dataset_path)),
        "dataset_trials": len(dataset),
        "trials_used": trial_count,
        "seeds": seeds,
        "epochs": epochs,
        "pretrain_epochs": epochs if pretrain_epochs is None else pretrain_epochs,
        "batch_size": batch_size,
        "encoders": embeddings.encoders,
        "manifest_sha256": _manifest_digest(),
        "coverage": [prepared[r].coverage[f].to_json() for r in relations for f in FOLDS],
        "results": results,
        "baselines": baselines,
    }


def _manifest_digest() -> str | None:
    try:
        return load_manifest().digest
    except InonError:
        return None


def _cell(value: Mapping[str, float] | None) -> str:
    return "–" if value is None else f"{value['mean']:.2f} ± {value['std']:.2f}"


def render_markdown(result: Mapping[str, Any]) -> str:
    """The results of `run_egocentric_experiment` as Markdown tables beside the paper's."""
    relations = sorted({r["relation"] for r in result["results"]}, key=RELATIONS.index)
    lines = [
        "# Robot Pairs: egocentric models (Table I, Table A2)",
        "",
        f"Dataset `{result['dataset']}` ({result['trials_used']} trials used of "
        f"{result['dataset_trials']}); seeds {result['seeds']}, {result['epochs']} epochs, "
        f"batch {result['batch_size']}; encoders {result['encoders']}.",
        "",
        "*paper*: best accuracy over the epochs on the fold reported (the paper's protocol); "
        "*honest*: test accuracy at the epoch with the best dev accuracy; *reported*: the "
        "paper's number. Mean ± std over seeds; pair accuracy by majority vote of its trials.",
        "",
        "## Coverage of the Robot Pairs",
        "",
        "| relation | fold | pairs found | trials | missing (first 5) |",
        "|---|---|---|---|---|",
    ]
    for row in result["coverage"]:
        missing = ", ".join(row["missing"][:5]) + (" …" if len(row["missing"]) > 5 else "")
        lines.append(
            f"| {row['relation']} | {row['fold']} | {row['found']}/{row['expected']} "
            f"| {row['trials']} | {missing or '–'} |"
        )
    tables = list(dict.fromkeys(r["table"] for r in result["results"]))
    for table in tables:
        entries = [r for r in result["results"] if r["table"] == table]
        if table == "I":
            entries += result["baselines"]
        header = "| fold | model |" + "".join(
            f" {rel.upper()} paper | {rel.upper()} honest | {rel.upper()} reported |"
            for rel in relations
        )
        lines += [
            "",
            f"## Table {table}",
            "",
            header,
            "|---|---|" + "---|---|---|" * len(relations),
        ]
        for fold in EVAL_FOLDS:
            labels = list(dict.fromkeys(e["label"] for e in entries if e["fold"] == fold))
            for label in labels:
                cells = []
                for relation in relations:
                    found = [
                        e
                        for e in entries
                        if e["label"] == label and e["fold"] == fold and e["relation"] == relation
                    ]
                    entry = found[0] if found else None
                    cells += [
                        _cell(entry and entry["paper"]),
                        _cell(entry and entry["honest"]),
                        _cell(entry and entry["paper_reported"]),
                    ]
                lines.append(f"| {fold} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
