"""Why a detector does (not) learn from the trials: training curves per fold with the train
accuracy, a data-size curve (the first n trials of every train pair) and augmentation
(`inon.train.augment`), for one row (the paper's M_ego by default).

Each setting trains `config.seeds` seeds; per setting the record holds, per seed and epoch,
the training loss and the pair accuracy on train (every train pair, on its first
`train_eval_trials` trials, the same for every setting), dev and test. Sizes beyond the
dataset's default 5 trials per pair need a set with more trials of the train pairs (`inon
sim run --pairs CSV --trials N` resumes a copy of the default set); a size some train pair
lacks is an error, never a smaller set silently. The setting chosen is the one with the best
mean dev accuracy (best epoch on dev, per seed); only for it is the test accuracy at each
seed's dev-chosen epoch the reported figure (the honest protocol). Test never chooses anything.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
import torch

from inon.choices import FOLDS, RELATIONS, LabelSource, Relation
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext, prepare
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.keys import dataset_stamp
from inon.experiments.engine.models import row_model
from inon.experiments.engine.parts import Parts, seed_runs
from inon.experiments.engine.record_json import record_json
from inon.experiments.tables.egocentric.examples import labelled_examples
from inon.experiments.tables.egocentric.tables import MODEL_ROWS
from inon.records import Stats, TrainConfigJSON
from inon.train.augment import Augmentation
from inon.train.loop import Examples, History

DEFAULT_SIZES = (1, 2, 3, 5)
DEFAULT_AUGMENTATIONS = (
    Augmentation(),
    Augmentation(flip=True),
    Augmentation(shift=2),
    Augmentation(color_jitter=0.1),
    Augmentation(flip=True, shift=2, color_jitter=0.1),
)


class SeedCurves(TypedDict):
    """What a part keeps of one seed's run: its training loss and accuracy per epoch."""

    train_loss: list[float]
    accuracy: dict[str, list[float]]


@dataclass(frozen=True)
class DiagnosisSetting:
    """One setting (trials per pair, augmentation) of a relation: its train trials, the
    mean / std over seeds of the best dev accuracy, the mean last-epoch train accuracy,
    each seed's test at its dev-chosen epoch, and the curves (train loss; train, dev and
    test accuracy; per seed and epoch)."""

    trials_per_pair: int
    train_trials: int
    augmentation: str
    dev: float
    dev_std: float
    train_final: float
    test_honest_per_seed: tuple[float, ...]
    curves: dict[str, list[list[float]]]  # JSON as written: name -> per seed, per epoch


@dataclass(frozen=True)
class DiagnosisRelation:
    """One relation's settings, the one chosen on dev (its index), that one's honest test
    (mean and std over seeds) and the majority class's test accuracy."""

    settings: tuple[DiagnosisSetting, ...]
    chosen: int
    test_honest: Stats
    majority_class_test: float


@dataclass(frozen=True)
class EgoDiagnosis:
    """What `inon experiment ego-diagnosis` writes (ego_diagnosis.json, by `to_json`)."""

    row: str
    labels: str
    train_config: TrainConfigJSON
    train_eval_trials: int
    seeds_per_run: tuple[tuple[int, ...], ...]
    relations: dict[str, DiagnosisRelation]

    def to_json(self) -> dict[str, Any]:
        """The experiment's name, then every field, each record key for key in its fields'
        order (`record_json`)."""
        return {"experiment": "ego_diagnosis", **record_json(self)}


def first_trials(examples: Examples, n: int) -> Examples:
    """The first n examples (trials) of every group (pair), in their order."""
    if n < 1:
        raise ExperimentError(f"trials per pair must be at least 1, got {n}")
    groups = examples.groups.tolist()
    seen: dict[int, int] = {}
    keep = []
    for position, group in enumerate(groups):
        seen[group] = seen.get(group, 0) + 1
        if seen[group] <= n:
            keep.append(position)
    index = torch.tensor(keep, dtype=torch.int64)
    return Examples(examples.take(index), examples.labels[index], examples.groups[index])


def trials_per_group(examples: Examples) -> int:
    """The fewest trials any group (pair) has."""
    return int(torch.bincount(examples.groups)[torch.unique(examples.groups)].min())


def _setting_record(
    histories: Sequence[History],
    trials_per_pair: int,
    augmentation: Augmentation,
    train_trials: int,
) -> DiagnosisSetting:
    dev_best = [max(h.accuracy["dev"]) for h in histories]
    epochs = [int(np.argmax(h.accuracy["dev"])) for h in histories]
    return DiagnosisSetting(
        trials_per_pair=trials_per_pair,
        train_trials=train_trials,
        augmentation=augmentation.describe(),
        dev=float(np.mean(dev_best)),
        dev_std=float(np.std(dev_best)),
        train_final=float(np.mean([h.accuracy["train"][-1] for h in histories])),
        test_honest_per_seed=tuple(
            h.accuracy["test"][e] for h, e in zip(histories, epochs, strict=True)
        ),
        curves={
            "train_loss": [h.train_loss for h in histories],
            **{fold: [h.accuracy[fold] for h in histories] for fold in FOLDS},
        },
    )


def _curves(history: History) -> SeedCurves:
    """What a part keeps of one seed's run: its training loss and accuracy per epoch."""
    return {"train_loss": history.train_loss, "accuracy": history.accuracy}


def _history(curves: SeedCurves) -> History:
    return History(accuracy=curves["accuracy"], train_loss=curves["train_loss"])


def run_ego_diagnosis(
    dataset_path: str | Path,
    *,
    ctx: ExperimentContext | None = None,
    root: str | Path | None = None,
    config: TrainConfig | None = None,
    row_label: str = "Ego",
    labels: LabelSource = "trials",
    relations: Sequence[Relation] = RELATIONS,
    sizes: Sequence[int] = DEFAULT_SIZES,
    augmentations: Sequence[Augmentation] = DEFAULT_AUGMENTATIONS,
    augment_size: int | None = None,
    train_eval_trials: int = 5,
    on_step: Callable[[str], None] | None = None,
    parts: Path | None = None,
    seeds_per_run: int | None = None,
) -> EgoDiagnosis:
    """Every data size without augmentation, and every augmentation at `augment_size` trials
    per pair (default: the largest size); per relation the settings, the one chosen on dev
    and its honest test accuracy.

    With `parts` (a folder), each finished (relation, setting, run of seeds) is written there
    at once (`inon.experiments.engine.parts`) and a rerun with the same inputs reads it back instead
    of training it again; `seeds_per_run` splits the seeds into runs (None: all at once)."""
    rows = {row.label: row for row in MODEL_ROWS}
    if row_label not in rows or not rows[row_label].ego:
        raise ExperimentError(f"unknown egocentric row {row_label!r}")
    if not sizes or min(sizes) < 1:
        raise ExperimentError(f"sizes must be trials per pair >= 1, got {list(sizes)}")
    if augment_size is not None and augment_size not in sizes:
        raise ExperimentError(f"augment_size {augment_size} is not one of the sizes {list(sizes)}")
    if train_eval_trials < 1:
        raise ExperimentError(f"train_eval_trials must be at least 1, got {train_eval_trials}")
    row = rows[row_label]
    ctx = ctx if ctx is not None else prepare(None if root is None else Path(root))
    config = config if config is not None else TrainConfig(seeds=(1, 2, 3))
    runs_of_seeds = seed_runs(config.seeds, seeds_per_run)
    done = Parts(
        parts,
        {
            "experiment": "ego_diagnosis",
            "trials": dataset_stamp(Path(dataset_path)) if parts is not None else None,
            "embeddings": ctx.embeddings.encoders,
            "row": row.label,
            "labels": labels,
            "train_config": replace(config, seeds=()).as_dict(),
            "train_eval_trials": train_eval_trials,
        },
    )
    _, prepared = labelled_examples(dataset_path, ctx, labels, relations)
    largest = max(sizes)
    at = largest if augment_size is None else augment_size
    settings = [(n, Augmentation()) for n in sorted(set(sizes))]
    settings += [(at, a) for a in augmentations if a.active]
    by_relation: dict[str, DiagnosisRelation] = {}
    for relation in relations:
        examples = {f: e.zeroed(row.zeroed_inputs) for f, e in prepared.examples[relation].items()}
        have = trials_per_group(examples["train"])
        if largest > have:
            raise ExperimentError(
                f"{largest} trials per train pair asked, but some {relation.upper()} train pair "
                f"has only {have}: simulate more (`inon sim run --pairs CSV --trials "
                f"{largest} --out` a copy of this set)",
                Path(dataset_path),
            )
        model = row_model(row, relation, ctx.embeddings, config)
        train_eval = first_trials(examples["train"], min(train_eval_trials, have))
        records: list[DiagnosisSetting] = []
        evals = {"train": train_eval, "dev": examples["dev"], "test": examples["test"]}
        for n, augmentation in settings:
            train = first_trials(examples["train"], n)
            histories: list[History] = []
            for seeds in runs_of_seeds:
                name = f"{relation}-{n}-{augmentation.describe()}-seeds-{'_'.join(map(str, seeds))}"
                unit = {
                    "relation": relation,
                    "trials_per_pair": n,
                    "augmentation": augmentation.describe(),
                    "seeds": list(seeds),
                }
                found = done.get(name, unit)
                if found is None:
                    runs = model.run(
                        replace(config, seeds=seeds),
                        train,
                        evals,
                        keep_state_for=None,
                        augment=augmentation if augmentation.active else None,
                    )
                    found = [_curves(h) for h in runs.histories]
                    done.put(name, unit, found)
                histories += [_history(curves) for curves in found]
            records.append(_setting_record(histories, n, augmentation, len(train)))
            if on_step is not None:
                on_step(f"{relation} {n} {augmentation.describe()}")
        chosen = int(np.argmax([r.dev for r in records]))
        test = records[chosen].test_honest_per_seed
        labels_test = examples["test"].group_labels().float()
        labels_train = examples["train"].group_labels().float()
        majority = float(labels_train.mean() >= 0.5)
        by_relation[relation] = DiagnosisRelation(
            tuple(records),
            chosen,
            Stats(float(np.mean(test)), float(np.std(test))),
            float((labels_test == majority).float().mean()),
        )
    return EgoDiagnosis(
        row=row.label,
        labels=labels,
        train_config=config.as_dict(),
        train_eval_trials=train_eval_trials,
        seeds_per_run=tuple(tuple(run) for run in runs_of_seeds),
        relations=by_relation,
    )


def render_markdown(result: EgoDiagnosis) -> str:
    lines = [
        f"{result.row} on the trials ({result.labels} labels), "
        f"{len(result.train_config['seeds'])} seeds x {result.train_config['epochs']} "
        "epochs; chosen on dev (*), its test at each seed's dev-chosen epoch:",
        "",
        "| relation | trials/pair | augmentation | train acc (last epoch) | dev (best epoch) "
        "| test, honest |",
        "|---|---:|---|---:|---:|---:|",
    ]
    for relation, found in result.relations.items():
        honest = found.test_honest
        for index, r in enumerate(found.settings):
            star = " *" if index == found.chosen else ""
            test = f"{honest.mean:.3f} ± {honest.std:.3f}" if index == found.chosen else ""
            lines.append(
                f"| {relation} | {r.trials_per_pair} | {r.augmentation}{star} | "
                f"{r.train_final:.3f} | {r.dev:.3f} ± {r.dev_std:.3f} | {test} |"
            )
        lines.append(
            f"| {relation} | | majority class (test) | | | {found.majority_class_test:.3f} |"
        )
    return "\n".join(lines) + "\n"
