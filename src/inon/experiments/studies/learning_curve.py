"""Sim-to-real readiness: pretrain the egocentric model on a large (simulated) trial set, then
fine-tune it on a smaller one, and measure how test accuracy grows with the number of
fine-tuning pairs — against the same model trained from scratch on those pairs.

For each relation: M_ego is trained on every train pair of the pretraining set (each seed
keeps its best epoch on that set's dev fold, or, for a set of train pairs only, on the
fine-tuning set's dev fold; never on a test fold). Then, for each size n, the first n train pairs of
the fine-tuning set (in an order shuffled once, seed 0, so a larger n adds pairs to a smaller
one) train two models per seed: one from scratch, one starting from that seed's pretrained
weights. Reported: the honest test accuracy (epoch chosen on dev) of both, mean ± std.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from inon.choices import RELATIONS, Fold, LabelSource, Relation
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.keys import dataset_stamp
from inon.experiments.engine.models import row_model
from inon.experiments.engine.parts import Parts, seed_runs
from inon.experiments.engine.runner import expect_rows
from inon.experiments.engine.spec import ATTENTION_ROW, TABLE_II_ROWS, Row
from inon.experiments.studies.learning_curve_records import CurveFigures, CurvePoint, LearningCurve
from inon.experiments.tables.egocentric.examples import labelled_examples
from inon.experiments.tables.egocentric.joint import dataset_pair_examples, joined, shared_objects
from inon.records import RecordError
from inon.train.loop import Examples
from inon.train.protocol import SeedRuns
from inon.trials import TrialDataset

EGO_ROW = TABLE_II_ROWS[0]  # M_ego: the egocentric layers alone
# The models a curve can pretrain and fine-tune: the egocentric rows without object data.
CURVE_ROWS = {row.label: row for row in (EGO_ROW, ATTENTION_ROW)}


def curve_row(label: str) -> Row:
    """The egocentric row a learning curve trains ('Ego': M_ego, 'Ego att': M_att)."""
    if label not in CURVE_ROWS:
        raise ExperimentError(f"a learning curve trains one of {sorted(CURVE_ROWS)}, not {label!r}")
    return CURVE_ROWS[label]


DEFAULT_SIZES = (10, 25, 50, 100)
PRETRAIN_PAIRS = ("robot", "dataset")


def first_pairs(examples: Examples, n: int, order: np.ndarray) -> Examples:
    """The examples of the first `n` groups (pairs) in `order`."""
    chosen = torch.from_numpy(order[:n])
    mask = torch.isin(examples.groups, chosen)
    return Examples(
        {k: v[mask] for k, v in examples.inputs.items()},
        examples.labels[mask],
        examples.groups[mask],
    )


def majority_class(examples: dict[Fold, Examples]) -> dict[str, float]:
    """The accuracy on the dev and test pairs of always answering the train pairs' majority
    label (a tie is yes, as `inon experiment ego-diagnosis` reads it)."""
    answer = float(examples["train"].group_labels().float().mean() >= 0.5)
    return {
        fold: float((examples[fold].group_labels().float() == answer).float().mean())
        for fold in ("dev", "test")
    }


def _seed_figures(runs: SeedRuns) -> dict[str, list[Any]]:
    """Per seed: the test accuracy at the epoch chosen on dev, that dev accuracy, the epoch."""
    return {
        "test": runs.per_seed_honest("test", "dev"),
        "dev": runs.per_seed_honest("dev", "dev"),
        "epochs": runs.honest_epochs("dev"),
    }


def _mean_std(values: list[float]) -> tuple[float, float]:
    return float(np.mean(values)), float(np.std(values))


def run_learning_curve(
    pretrain_path: str | Path,
    finetune_path: str | Path,
    *,
    ctx: ExperimentContext,
    config: TrainConfig | None = None,
    sizes: Sequence[int] = DEFAULT_SIZES,
    pretrain_labels: LabelSource = "trials",
    finetune_labels: LabelSource = "robot",
    relations: Sequence[Relation] = RELATIONS,
    on_reading: str = "labelled",
    on_step: Callable[[str], None] | None = None,
    pretrain_pairs: str = "robot",
    seeds_per_run: int | None = None,
    parts: Path | None = None,
    joint: bool = False,
    row: str = EGO_ROW.label,
) -> LearningCurve:
    """row: the model pretrained and fine-tuned, 'Ego' (M_ego) or 'Ego att' (M_att, with its
    own batch and rate and, for ON, balanced classes: `spec.attention_training`).

    pretrain_pairs: "robot" (the pretraining set's trials of the Robot Pairs, labelled as
    `pretrain_labels` says) or "dataset" (every pair the set holds, e.g. simulated All Pairs,
    each labelled by its own trials: `pairs_of_dataset`).

    The seeds train in runs of `seeds_per_run` (None: all at once); each run pretrains, then
    fine-tunes at every size. With `parts` (a folder), each finished (relation, run of seeds)
    is written there at once (`inon.experiments.engine.parts`) and a rerun with the same inputs
    reads it instead of training it again.

    With `joint`, a third model per seed and size trains from scratch on the pretraining
    set's train trials and the n fine-tuning pairs together ("joint"). Every run also scores
    the pretrained model alone, not fine-tuned, on the fine-tuning set's test fold at its
    chosen epoch ("pretrain"."test")."""
    config = config or TrainConfig()
    if not sizes or min(sizes) < 1:
        raise ExperimentError("learning-curve sizes must be positive numbers of pairs")
    if pretrain_pairs not in PRETRAIN_PAIRS:
        raise ExperimentError(
            f"pretrain pairs must be one of {PRETRAIN_PAIRS}, got {pretrain_pairs!r}"
        )
    model_row = curve_row(row)
    runs_of_seeds = seed_runs(config.seeds, seeds_per_run)
    if pretrain_pairs == "dataset":
        pretrain = dataset_pair_examples(TrialDataset.open(pretrain_path), ctx, relations)
        pretrain_labels = "trials"
    else:
        _, pretrain = labelled_examples(
            pretrain_path, ctx, pretrain_labels, relations, on_reading=on_reading
        )
    _, finetune = labelled_examples(
        finetune_path, ctx, finetune_labels, relations, on_reading=on_reading
    )
    done = Parts(
        parts,
        {
            "experiment": "learning_curve",
            "pretrain": dataset_stamp(Path(pretrain_path)) if parts is not None else None,
            "finetune": dataset_stamp(Path(finetune_path)) if parts is not None else None,
            "embeddings": ctx.embeddings.encoders,
            "labels": [pretrain_labels, finetune_labels, on_reading, pretrain_pairs],
            "sizes": sorted(set(sizes)),
            "train_config": replace(config, seeds=()).as_dict(),
        }
        # Only a joint curve names it: an earlier curve's parts keep their key.
        | ({"joint": True} if joint else {})
        | ({"row": row} if row != EGO_ROW.label else {}),
    )
    kinds = ("scratch", "pretrained", "joint") if joint else ("scratch", "pretrained")
    points: list[CurvePoint] = []
    chosen_on: dict[str, str] = {}
    pretraining: dict[str, dict[str, list[Any]]] = {}
    for relation in relations:
        scratch = row_model(model_row, relation, ctx.embeddings, config)
        source = pretrain.examples[relation]
        # The pretraining epoch is chosen on a dev fold: the pretraining set's own, else the
        # fine-tuning set's (a set of train pairs only holds none).
        choose = source.get("dev")
        chosen_on[relation] = "pretraining set's dev fold"
        if choose is None:
            choose = finetune.examples[relation]["dev"]
            chosen_on[relation] = "fine-tuning set's dev fold"
        target = finetune.examples[relation]
        available = len(torch.unique(target["train"].groups))
        order = np.random.default_rng(0).permutation(torch.unique(target["train"].groups).numpy())
        evals = {"dev": target["dev"], "test": target["test"]}
        counts = sorted({min(s, available) for s in sizes})
        expect_rows(on_step, 1 + len(counts))  # the pretraining, then each size
        records = []
        for seeds in runs_of_seeds:
            name = f"{relation}-seeds-{'_'.join(map(str, seeds))}"
            unit = {"relation": relation, "seeds": list(seeds)}
            record = done.get(name, unit)
            if record is None:
                record = _curve_run(
                    replace(config, seeds=seeds),
                    scratch,
                    source["train"],
                    choose,
                    target,
                    evals,
                    counts,
                    order,
                    joint,
                )
                done.put(name, unit, record)
            records.append(record)
        if on_step is not None:
            on_step(f"pretrained {relation.upper()}")
        pretraining[relation] = {
            key: [v for r in records for v in r["pretrain"][key]]
            for key in ("epochs", "dev", "test")
            if all(key in r["pretrain"] for r in records)  # parts of older runs hold no test
        }
        for index, n in enumerate(counts):
            figures: dict[str, CurveFigures] = {}
            for kind in kinds:
                per_seed = {
                    key: [v for r in records for v in r["points"][index][kind][key]]
                    for key in ("test", "dev", "epochs")
                }
                mean, std = _mean_std(per_seed["test"])
                dev_mean, dev_std = _mean_std(per_seed["dev"])
                figures[kind] = CurveFigures(
                    mean,
                    std,
                    tuple(per_seed["test"]),
                    dev_mean,
                    dev_std,
                    tuple(per_seed["dev"]),
                    tuple(per_seed["epochs"]),
                )
            points.append(
                CurvePoint(
                    relation,
                    int(n),
                    figures["scratch"],
                    figures["pretrained"],
                    figures.get("joint"),
                )
            )
            if on_step is not None:
                on_step(f"{relation.upper()} {n} pairs")
    return LearningCurve(
        meta=ctx.metadata()
        | {
            "train_config": replace(config).as_dict(),
            "seeds_per_run": [list(run) for run in runs_of_seeds],
            "pretrain": {
                "dataset": str(pretrain_path),
                "labels": pretrain_labels,
                "pairs": pretrain_pairs,
                "train_pairs": {
                    relation: len(torch.unique(pretrain.examples[relation]["train"].groups))
                    for relation in relations
                },
                "train_trials": {
                    relation: len(pretrain.examples[relation]["train"].labels)
                    for relation in relations
                },
                "epoch_chosen_on": chosen_on,
                "best_epochs_and_dev": pretraining,
                "train_pairs_sharing_an_object_with_finetune_dev_or_test": {
                    relation: shared_objects(pretrain, finetune, relation) for relation in relations
                },
            },
            "finetune": {"dataset": str(finetune_path), "labels": finetune_labels},
            "on_reading": on_reading,
            "model": model_row.label,
            "protocol": "honest: test accuracy at the epoch with the best dev accuracy",
        },
        majority_class={
            relation: majority_class(finetune.examples[relation]) for relation in relations
        },
        points=tuple(points),
    )


def read_learning_curve(path: Path) -> LearningCurve:
    """A learning curve's results file, checked (an error names the file)."""
    try:
        return LearningCurve.from_json(json.loads(path.read_text(encoding="utf-8")))
    except RecordError as error:
        raise ExperimentError(str(error), path) from None
    except (OSError, ValueError) as error:
        raise ExperimentError(f"cannot read a learning curve: {error}", path) from error


def _curve_run(
    config: TrainConfig,
    scratch: Any,
    pretrain_train: Examples,
    choose: Examples,
    target: dict[Fold, Examples],
    evals: dict[str, Examples],
    counts: list[int],
    order: np.ndarray,
    joint: bool,
) -> dict[str, Any]:
    """One run of seeds: pretrain (the epoch chosen on `choose`), then fine-tune at every
    size from those weights and from scratch (and, `joint`, train on both sets together);
    per seed the figures of each."""
    runs = scratch.run(
        config, pretrain_train, {"dev": choose, "test": evals["test"]}, keep_state_for="dev"
    )
    states = {seed: h.best_state for seed, h in zip(runs.seeds, runs.histories, strict=True)}

    def from_pretrained(
        seed: int, states: dict = states, build: Callable = scratch.build
    ) -> torch.nn.Module:
        model = build(seed)
        model.load_state_dict(states[seed])
        return model

    pretrained = replace(scratch, build=from_pretrained)
    record: dict[str, Any] = {
        "pretrain": {
            "epochs": [h.best_epoch for h in runs.histories],
            "dev": runs.per_seed_honest("dev", "dev"),
            "test": runs.per_seed_honest("test", "dev"),
        },
        "points": [],
    }
    for n in counts:
        subset = first_pairs(target["train"], n, order)
        figures = {
            kind: _seed_figures(model.run(config, subset, evals, keep_state_for=None))
            for kind, model in (("scratch", scratch), ("pretrained", pretrained))
        }
        if joint:
            both = joined(pretrain_train, subset)
            figures["joint"] = _seed_figures(scratch.run(config, both, evals, keep_state_for=None))
        record["points"].append({"pairs": int(n)} | figures)
    return record
