"""Object-data experiments: Table A1 (All Pairs) and Table A2 without egocentric input.

Pretraining ("pre" rows) reuses the All Pairs runs: seed s of a Robot Pairs model starts from
the object layers of seed s's All Pairs model of the same modalities, taken at its best All
Pairs dev epoch. Those layers are saved as checkpoints.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from inon.data.pairs import AllPairs, LabelledPair, RobotPair, RobotPairs
from inon.experiments.spec import ALLPAIRS_ROWS, Row, paper_value
from inon.features.objects import ObjectEmbeddings
from inon.models.baselines import majority_accuracy, random_accuracies
from inon.models.checkpoint import load_checkpoint, save_checkpoint
from inon.models.object_data import ObjectDataClassifier
from inon.train.loop import Examples
from inon.train.protocol import PAPER_SEEDS, SeedRuns, run_seeds

EVAL_FOLDS = ("dev", "test")
RELATIONS = ("in", "on")


@dataclass(frozen=True)
class TrainConfig:
    seeds: tuple[int, ...] = PAPER_SEEDS
    epochs: int = 30
    batch_size: int = 8
    lr: float = 0.01
    object_lr_on: float = 0.001  # the paper's rate for the object-data layers on `on`

    def lr_overrides(self, relation: str, object_prefix: str = "encoder.") -> dict[str, float]:
        return {object_prefix: self.object_lr_on} if relation == "on" else {}

    def run(
        self,
        build: Callable[[int], torch.nn.Module],
        train: Examples,
        evals: dict[str, Examples],
        relation: str,
        constant: tuple[str, ...] = (),
        **options: Any,
    ) -> SeedRuns:
        """`run_seeds` with these settings (the paper's protocol)."""
        return run_seeds(
            build,
            train,
            evals,
            self.seeds,
            epochs=self.epochs,
            batch_size=self.batch_size,
            lr=self.lr,
            lr_overrides=options.pop("lr_overrides", self.lr_overrides(relation)),
            constant=constant,
            **options,
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "seeds": list(self.seeds),
            "epochs": self.epochs,
            "batch_size": self.batch_size,
            "lr": self.lr,
            "object_lr_on": self.object_lr_on,
        }


def constant_parameters(row: Row) -> tuple[str, ...]:
    """Object-layer weights that see only zeros in this row's ablation (see run_seeds)."""
    out = []
    if not row.vision:
        out.append("encoder.vision.0.weight")
    if not row.language:
        out.append("encoder.language.0.weight")
    return tuple(out)


def pair_examples(
    pairs: list[LabelledPair] | list[RobotPair], emb: ObjectEmbeddings, relation: str, row: Row
) -> Examples:
    """One example per pair (O_G minus O_T per modality), ablated inputs zeroed."""
    labels = [p.label if isinstance(p, LabelledPair) else p.label(relation) for p in pairs]
    vision, language = emb.pair_deltas([p.grasped for p in pairs], [p.target for p in pairs])
    examples = Examples(
        {"vision_delta": torch.from_numpy(vision), "language_delta": torch.from_numpy(language)},
        torch.tensor(labels, dtype=torch.int64),
        torch.arange(len(pairs)),
    )
    return examples.zeroed(row.zeroed_inputs)


def summarise(
    table: str,
    row_label: str,
    relation: str,
    runs: SeedRuns,
    pairs: dict[str, list[tuple[str, str, int]]] | None = None,
    curves: bool = True,
) -> list[dict[str, Any]]:
    """JSON-able records of one row and relation: per fold, both protocols and the paper.

    With `pairs` (fold -> (grasped, target, label) in group order), each record also holds the
    pairs and every seed's predictions at its dev-chosen epoch (for confusion matrices and
    per-pair comparisons)."""
    out = []
    for fold in EVAL_FOLDS:
        mean, std = runs.paper(fold)
        record: dict[str, Any] = {
            "table": table,
            "fold": fold,
            "row": row_label,
            "relation": relation,
            "paper_protocol": {"mean": mean, "std": std, "per_seed": runs.per_seed_paper(fold)},
            "paper": paper_value(table, fold, row_label, relation),
        }
        if fold == "test":
            h_mean, h_std = runs.honest("test", "dev")
            record["honest"] = {
                "mean": h_mean,
                "std": h_std,
                "per_seed": runs.per_seed_honest("test", "dev"),
                "epochs": runs.honest_epochs("dev"),
            }
        else:
            record["honest"] = {"mean": mean, "std": std, "per_seed": runs.per_seed_paper(fold)}
        if pairs is not None:
            record["pairs"] = [list(p) for p in pairs[fold]]
            record["predictions"] = runs.honest_predictions(fold, "dev")
        if curves:
            record["curves"] = {"train_loss": [h.train_loss for h in runs.histories]} | {
                f: runs.curves(f) for f in EVAL_FOLDS
            }
        out.append(record)
    return out


def baseline_records(
    table: str,
    relation: str,
    train_labels: np.ndarray,
    fold_labels: dict[str, np.ndarray],
    seeds: tuple[int, ...],
) -> list[dict[str, Any]]:
    out = []
    for fold, labels in fold_labels.items():
        mc = majority_accuracy(train_labels, labels)
        rand = random_accuracies(labels, list(seeds))
        for name, values in (("MC", [mc]), ("Random", rand)):
            mean, std = float(np.mean(values)), float(np.std(values))
            stats = {"mean": mean, "std": std, "per_seed": values}
            out.append(
                {
                    "table": table,
                    "fold": fold,
                    "row": name,
                    "relation": relation,
                    "paper_protocol": stats,
                    "honest": stats,
                    "paper": paper_value(table, fold, name, relation),
                }
            )
    return out


def _build(emb: ObjectEmbeddings) -> Callable[[int], ObjectDataClassifier]:
    vision_dim, language_dim = emb.vision.shape[1], emb.language.shape[1]
    return lambda seed: ObjectDataClassifier(vision_dim, language_dim)


def pretrained_path(directory: Path, relation: str, row: Row) -> Path:
    name = row.label.replace("+", "").replace(" ", "-")
    return directory / f"allpairs-{relation}-{name}.safetensors"


def allpairs_row(
    emb: ObjectEmbeddings,
    all_pairs: AllPairs,
    relation: str,
    row: Row,
    config: TrainConfig,
    pretrained_dir: Path | None = None,
    metadata: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """One row of Table A1 for one relation; with `pretrained_dir`, saves its object layers."""
    train = pair_examples(all_pairs.get("train", relation), emb, relation, row)
    evals = {f: pair_examples(all_pairs.get(f, relation), emb, relation, row) for f in EVAL_FOLDS}
    runs = config.run(
        _build(emb), train, evals, relation, constant_parameters(row), keep_state_for="dev"
    )
    if pretrained_dir is not None:
        path = pretrained_path(pretrained_dir, relation, row)
        save_pretrained(path, runs, row, relation, emb, metadata or {})
    listed = {
        f: [(p.grasped, p.target, p.label) for p in all_pairs.get(f, relation)] for f in EVAL_FOLDS
    }
    return summarise("allpairs", row.label, relation, runs, listed)


def allpairs_baselines(all_pairs: AllPairs, config: TrainConfig) -> list[dict[str, Any]]:
    records = []
    for relation in RELATIONS:
        records += baseline_records(
            "allpairs",
            relation,
            np.array([p.label for p in all_pairs.get("train", relation)]),
            {f: np.array([p.label for p in all_pairs.get(f, relation)]) for f in EVAL_FOLDS},
            config.seeds,
        )
    return records


def save_pretrained(
    path: Path,
    runs: SeedRuns,
    row: Row,
    relation: str,
    emb: ObjectEmbeddings,
    metadata: dict[str, Any],
) -> None:
    """The object layers (`encoder.*`) of every seed at its best All Pairs dev epoch."""
    state = {}
    for seed, history in zip(runs.seeds, runs.histories, strict=True):
        assert history.best_state is not None
        for key, value in history.best_state.items():
            if key.startswith("encoder."):
                state[f"seed{seed}.{key}"] = value
    meta = metadata | {
        "kind": "allpairs-pretrained-object-layers",
        "relation": relation,
        "row": row.label,
        "seeds": runs.seeds,
        "best_epochs": [h.best_epoch for h in runs.histories],
        "encoders": emb.encoders,
    }
    save_checkpoint(path, state, meta)


def load_pretrained(path: Path, seed: int, emb: ObjectEmbeddings) -> dict[str, torch.Tensor]:
    """Seed `seed`'s pretrained object layers, named as in ObjectPairEncoder (no prefix)."""
    tensors, meta = load_checkpoint(path, expect={"encoders": emb.encoders})
    prefix = f"seed{seed}.encoder."
    state = {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}
    if not state:
        from inon.models.checkpoint import CheckpointError

        raise CheckpointError(
            f"no pretrained layers for seed {seed} (has {meta.get('seeds')})", path
        )
    return state


def robot_no_ego_row(
    emb: ObjectEmbeddings,
    robot_pairs: RobotPairs,
    relation: str,
    row: Row,
    config: TrainConfig,
    pretrained_dir: Path | None = None,
) -> list[dict[str, Any]]:
    """One Table A2 row without egocentric input, on the robot's labels."""
    train = pair_examples(robot_pairs.get("train", relation), emb, relation, row)
    evals = {f: pair_examples(robot_pairs.get(f, relation), emb, relation, row) for f in EVAL_FOLDS}
    source = None
    if row.pretrained:
        if pretrained_dir is None:
            raise ValueError(f"row {row.label} needs pretrained All Pairs layers")
        source = pretrained_path(pretrained_dir, relation, _allpairs_row(row))

    def build(seed: int) -> ObjectDataClassifier:
        model = _build(emb)(seed)
        if source is not None:
            model.encoder.load_state_dict(load_pretrained(source, seed, emb))
        return model

    runs = config.run(build, train, evals, relation, constant_parameters(row), keep_state_for="dev")
    listed = {
        f: [
            (p.grasped, p.target, int(p.label(relation) or 0)) for p in robot_pairs.get(f, relation)
        ]
        for f in EVAL_FOLDS
    }
    return summarise("robotpairs", row.label, relation, runs, listed)


def robot_baselines(robot_pairs: RobotPairs, config: TrainConfig) -> list[dict[str, Any]]:
    records = []
    for relation in RELATIONS:
        records += baseline_records(
            "robotpairs",
            relation,
            np.array([p.label(relation) for p in robot_pairs.get("train", relation)]),
            {
                f: np.array([p.label(relation) for p in robot_pairs.get(f, relation)])
                for f in EVAL_FOLDS
            },
            config.seeds,
        )
    return records


def _allpairs_row(row: Row) -> Row:
    """The All Pairs row whose layers pretrain `row` (same modalities)."""
    for candidate in ALLPAIRS_ROWS:
        if (candidate.language, candidate.vision) == (row.language, row.vision):
            return candidate
    raise ValueError(f"no All Pairs row has the modalities of {row.label}")
