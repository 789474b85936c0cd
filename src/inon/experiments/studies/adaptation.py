"""Adapting a detector to a lab's robot with a few labelled trials (`inon experiment
adaptation`).

A trial dataset of one domain stands in for the lab's robot (e.g. simulated with `inon sim run`
and domain options held out of the detector's training: another sensor, camera pose,
clutter). For each n of the sizes, n labelled trials are drawn from its train fold (per seed,
a larger n adding trials to a smaller one) and train two models of the detector's row: one
fine-tuned from the detector's weights (`inon.experiments.training.finetune`), one from a random
initialisation. A third, the in-domain detector, is trained from scratch on up to
`in_domain_trials` of the train fold's trials (seed 0's draw, every seed the same trials).
Every model keeps the epoch with the best accuracy on the dataset's dev fold (the honest
protocol); the test fold's pairs (objects no model trained on or chose an epoch on) are
scored: pair accuracy, each pair's answer the majority vote of its trials'. n = 0 is the
detector as loaded.

The share of the gap recovered at n: (fine-tuned - detector) / (in-domain - detector), on the
test fold, means over seeds; there is none to recover where the in-domain detector is not
above the detector as loaded.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypedDict, cast

import numpy as np
import torch

from inon.choices import RELATIONS, LabelSource, Relation
from inon.data.readings import read_on
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.models import RowModel, row_model
from inon.experiments.tables.egocentric.examples import labelled_examples
from inon.experiments.tables.egocentric.matching import match_robot_pairs, relabel_from_trials
from inon.experiments.tables.egocentric.tables import MODEL_ROWS
from inon.experiments.training.finetune import (
    FoldMajorityJSON,
    Start,
    fold_majority,
    start_row,
)
from inon.train.loop import Examples
from inon.train.protocol import SeedRuns
from inon.trials import TrialDataset

RESULTS_NAME = "adaptation"
DEFAULT_SIZES = (0, 5, 10, 20, 50, 100)
IN_DOMAIN_TRIALS = 1000
GOAL_SIZE, GOAL_SHARE = 20, 0.8  # 20 labelled trials recover >= 80% of the gap
ONE_CLASS_RULE = (
    "a draw whose train trials hold one class only trains without class balancing (there is "
    "no other class to weigh)"
)


class ArmJSON(TypedDict):
    mean: float
    std: float
    test: list[float]
    dev: list[float]
    epochs: list[int | None]


class InDomainJSON(ArmJSON):
    trials: int


class PointJSON(TypedDict):
    n: int
    finetuned: ArmJSON
    scratch: ArmJSON | None


class CurveJSON(TypedDict):
    relation: Relation
    majority_class: dict[str, FoldMajorityJSON]
    before: dict[str, float]
    in_domain: InDomainJSON
    points: list[PointJSON]
    recovered: dict[str, float | None]


class AdaptationJSON(TypedDict):
    meta: dict[str, object]
    curves: list[CurveJSON]


@dataclass(frozen=True)
class Arm:
    """One model's figures per seed: test accuracy at the epoch chosen on dev, that dev
    accuracy, the epoch (None: not trained, the detector as loaded)."""

    test: tuple[float, ...]
    dev: tuple[float, ...]
    epochs: tuple[int | None, ...]

    @property
    def mean(self) -> float:
        return float(np.mean(self.test))

    @property
    def std(self) -> float:
        return float(np.std(self.test))

    def to_json(self) -> ArmJSON:
        return {
            "mean": self.mean,
            "std": self.std,
            "test": list(self.test),
            "dev": list(self.dev),
            "epochs": list(self.epochs),
        }

    @classmethod
    def from_json(cls, value: Mapping[str, Any]) -> Arm:
        return cls(
            tuple(float(v) for v in value["test"]),
            tuple(float(v) for v in value["dev"]),
            tuple(None if v is None else int(v) for v in value["epochs"]),
        )


@dataclass(frozen=True)
class Point:
    """n labelled trials: the fine-tuned and the from-scratch models (None at n = 0)."""

    n: int
    finetuned: Arm
    scratch: Arm | None

    def to_json(self) -> PointJSON:
        return {
            "n": self.n,
            "finetuned": self.finetuned.to_json(),
            "scratch": None if self.scratch is None else self.scratch.to_json(),
        }

    @classmethod
    def from_json(cls, value: Mapping[str, Any]) -> Point:
        scratch = value.get("scratch")
        return cls(
            int(value["n"]),
            Arm.from_json(value["finetuned"]),
            None if scratch is None else Arm.from_json(scratch),
        )


@dataclass(frozen=True)
class Curve:
    """One relation: the folds' majority class, the detector as loaded, the in-domain
    detector and each size's point."""

    relation: Relation
    majority_class: dict[str, FoldMajorityJSON]
    before: dict[str, float]
    in_domain: Arm
    in_domain_trials: int
    points: tuple[Point, ...]

    def recovered(self, point: Point) -> float | None:
        """The share of the detector's gap to the in-domain detector that fine-tuning on
        `point.n` trials recovers (None when there is no gap to recover: the in-domain
        detector is not above the detector as loaded)."""
        gap = self.in_domain.mean - self.before["test"]
        if gap < 1e-9:
            return None
        return (point.finetuned.mean - self.before["test"]) / gap

    def point(self, n: int) -> Point | None:
        return next((p for p in self.points if p.n == n), None)

    def to_json(self) -> CurveJSON:
        return {
            "relation": self.relation,
            "majority_class": self.majority_class,
            "before": self.before,
            "in_domain": {**self.in_domain.to_json(), "trials": self.in_domain_trials},
            "points": [p.to_json() for p in self.points],
            "recovered": {str(p.n): self.recovered(p) for p in self.points},
        }

    @classmethod
    def from_json(cls, value: Mapping[str, Any]) -> Curve:
        relation = str(value["relation"])
        if relation not in RELATIONS:
            raise ValueError(f"unknown relation {relation!r}")
        return cls(
            relation,
            {str(k): cast(FoldMajorityJSON, dict(v)) for k, v in value["majority_class"].items()},
            {str(k): float(v) for k, v in value["before"].items()},
            Arm.from_json(value["in_domain"]),
            int(value["in_domain"]["trials"]),
            tuple(Point.from_json(p) for p in value["points"]),
        )


@dataclass(frozen=True)
class AdaptationResults:
    meta: dict[str, Any]
    curves: tuple[Curve, ...]

    def to_json(self) -> AdaptationJSON:
        return {"meta": self.meta, "curves": [c.to_json() for c in self.curves]}

    @classmethod
    def from_json(cls, value: Any) -> AdaptationResults:
        if not isinstance(value, dict):
            raise ValueError("not an object")
        return cls(dict(value["meta"]), tuple(Curve.from_json(c) for c in value["curves"]))


def read_adaptation(path: Path) -> AdaptationResults:
    """An adaptation results file, checked (an error names the file)."""
    try:
        return AdaptationResults.from_json(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
        raise ExperimentError(f"not adaptation results: {error!r}", path) from None


def subset(examples: Examples, keys: Sequence[str], chosen: set[str]) -> Examples:
    """The examples whose trial key is in `chosen` (`keys`: each example's key)."""
    mask = torch.tensor([key in chosen for key in keys], dtype=torch.bool)
    return Examples(
        {k: v[mask] for k, v in examples.inputs.items()},
        examples.labels[mask],
        examples.groups[mask],
    )


def train_keys(
    dataset: TrialDataset, ctx: ExperimentContext, labels: LabelSource, relation: Relation
) -> list[str]:
    """Each train example's trial key, in the order `labelled_examples` lays them out."""
    robot = (
        relabel_from_trials(dataset, ctx.robot_pairs)
        if labels == "trials"
        else read_on(ctx.robot_pairs, "labelled")
    )
    matched, _ = match_robot_pairs(dataset, robot, relation)
    return [key for found in matched["train"] for key in found.keys]


def _arm(runs: SeedRuns) -> Arm:
    return Arm(
        tuple(runs.per_seed_honest("test", "dev")),
        tuple(runs.per_seed_honest("dev", "dev")),
        tuple(runs.honest_epochs("dev")),
    )


def _joined(arms: Sequence[Arm]) -> Arm:
    return Arm(
        tuple(v for a in arms for v in a.test),
        tuple(v for a in arms for v in a.dev),
        tuple(v for a in arms for v in a.epochs),
    )


def _fit(spec: RowModel, config: TrainConfig, train: Examples, evals: dict[str, Examples]) -> Arm:
    if len(torch.unique(train.labels)) < 2 and spec.training.get("balance_classes"):
        spec = replace(spec, training=spec.training | {"balance_classes": False})
    return _arm(spec.run(config, train, evals, keep_state_for=None))


def run_adaptation(
    dataset_path: str | Path,
    start: Start,
    *,
    ctx: ExperimentContext,
    config: TrainConfig | None = None,
    sizes: Sequence[int] = DEFAULT_SIZES,
    in_domain_trials: int = IN_DOMAIN_TRIALS,
    labels: LabelSource = "trials",
    relations: Sequence[Relation] = RELATIONS,
    on_step: Callable[[str], None] | None = None,
) -> AdaptationResults:
    """The detector `start` adapted to the dataset's domain with n of its train trials for
    each n of `sizes`, beside training from scratch on the same n and the in-domain detector
    (see the module doc); seeds from `config`."""
    config = config or TrainConfig()
    counts = sorted(set(sizes))
    if not counts or counts[0] < 0:
        raise ExperimentError("adaptation sizes must be numbers of trials, 0 or more")
    if in_domain_trials < 1:
        raise ExperimentError("the in-domain detector needs at least one trial")
    label = start.folder.manifest.row
    rows = {row.label: row for row in MODEL_ROWS}
    if label not in rows:
        raise ExperimentError(
            f"its row {label!r} is not an egocentric row ({', '.join(rows)})", start.folder.path
        )
    row = start_row(rows[label])
    specs = {r: row_model(row, r, ctx.embeddings, config, egocentric=True) for r in relations}
    start.check(rows[label], specs[relations[0]], ctx.embeddings)
    step = on_step or (lambda _: None)
    dataset, prepared = labelled_examples(dataset_path, ctx, labels, relations)
    keys = {r: train_keys(dataset, ctx, labels, r) for r in relations}
    pool = sorted({key for ks in keys.values() for key in ks})
    largest = max(counts)
    if largest > len(pool):
        raise ExperimentError(
            f"the train fold holds {len(pool)} trials, fewer than the largest size {largest}",
            Path(dataset_path),
        )
    orders = {seed: list(np.random.default_rng(seed).permutation(pool)) for seed in config.seeds}
    in_domain_keys = set(np.random.default_rng(0).permutation(pool)[:in_domain_trials].tolist())
    curves = []
    for relation in relations:
        by_fold = {f: e.zeroed(row.zeroed_inputs) for f, e in prepared.examples[relation].items()}
        evals = {"dev": by_fold["dev"], "test": by_fold["test"]}
        scratch = specs[relation]
        tuned = start.spec_for(scratch, relation)
        before = start.before(relation, by_fold)
        at_start = Arm(
            (before["test"],) * len(config.seeds),
            (before["dev"],) * len(config.seeds),
            (None,) * len(config.seeds),
        )
        train = by_fold["train"]
        domain_train = subset(train, keys[relation], in_domain_keys)
        in_domain = _fit(scratch, config, domain_train, evals)
        step(f"{relation.upper()} in-domain")
        points = []
        for n in counts:
            if n == 0:
                points.append(Point(0, at_start, None))
                continue
            finetuned, fresh = [], []
            for seed in config.seeds:
                one = replace(config, seeds=(seed,))
                chosen = subset(train, keys[relation], set(orders[seed][:n]))
                if len(chosen) == 0:
                    raise ExperimentError(
                        f"seed {seed}'s {n} trials hold no {relation.upper()} train pair's trial",
                        Path(dataset_path),
                    )
                finetuned.append(_fit(tuned, one, chosen, evals))
                fresh.append(_fit(scratch, one, chosen, evals))
            points.append(Point(n, _joined(finetuned), _joined(fresh)))
            step(f"{relation.upper()} {n} trials")
        curves.append(
            Curve(
                relation,
                {f: fold_majority(by_fold[f]) for f in ("dev", "test")},
                before,
                in_domain,
                len(domain_train),
                tuple(points),
            )
        )
    stats = {
        r: {
            f: {
                "pairs": len(torch.unique(e.groups)),
                "trials": len(e),
            }
            for f, e in prepared.examples[r].items()
        }
        for r in relations
    }
    meta = ctx.metadata() | {
        "dataset": str(dataset_path),
        "producer": dataset.producer if isinstance(dataset.producer, dict) else None,
        "labels": labels,
        "start": {
            "from": start.source,
            "model": start.folder.name,
            "model_id": start.folder.manifest.id,
            "row": label,
            "trained_by": start.folder.manifest.provenance.command,
        },
        "sizes": counts,
        "in_domain_trials": in_domain_trials,
        "train_trials": len(pool),
        "folds": stats,
        "train_config": config.as_dict(),
        # What each relation's models trained with: the row's own settings over the shared
        # ones (M_att's batch and rate, its ON's class balancing).
        "training": {r: replace(config, **specs[r].training).as_dict() for r in relations},
        "protocol": "honest: each model's weights from the epoch with the best dev-fold "
        "accuracy; test-fold pairs scored (pair accuracy, majority vote of trials); n = 0: "
        "the detector as loaded",
        "draws": "per seed s, the first n of the train fold's trials in an order drawn with "
        "seed s; the in-domain detector: the first in_domain_trials in seed 0's order",
        "rules": [ONE_CLASS_RULE],
    }
    return AdaptationResults(meta, tuple(curves))


def _settings(settings: Mapping[str, Any]) -> str:
    shown = [
        f"batch {settings.get('batch_size')}",
        f"rate {settings.get('lr')}",
        f"{settings.get('epochs')} epochs",
    ]
    if settings.get("balance_classes"):
        shown.append("classes balanced")
    return ", ".join(shown)


def _fmt(arm: Arm | None) -> str:
    return "—" if arm is None else f"{arm.mean:.3f} ± {arm.std:.3f}"


def goal_lines(results: AdaptationResults) -> list[str]:
    """Whether GOAL_SIZE trials recover GOAL_SHARE of the gap, per relation."""
    lines = []
    for curve in results.curves:
        point = curve.point(GOAL_SIZE)
        if point is None:
            lines.append(f"{curve.relation.upper()}: no point at n = {GOAL_SIZE}")
            continue
        share = curve.recovered(point)
        gap = curve.in_domain.mean - curve.before["test"]
        if share is None:
            verdict = "no gap to recover" + (
                " (the detector as loaded is above the in-domain detector)" if gap < 0 else ""
            )
        else:
            met = "met" if share >= GOAL_SHARE else "not met"
            verdict = f"recovers {share:.0%} of the gap ({gap:+.3f}): goal {met}"
        lines.append(
            f"{curve.relation.upper()}: detector {curve.before['test']:.3f}, fine-tuned on "
            f"{GOAL_SIZE} trials {point.finetuned.mean:.3f}, in-domain "
            f"{curve.in_domain.mean:.3f}: {verdict}"
        )
    return lines


def render_markdown(results: AdaptationResults) -> str:
    """One table per relation: per n, the fine-tuned and the from-scratch test accuracy and
    the share of the gap recovered; the detector as loaded, the in-domain detector and the
    test fold's majority class beside them."""
    meta = results.meta
    start = meta.get("start", {})
    seeds = len(meta.get("train_config", {}).get("seeds", []))
    out = [
        f"Detector `{start.get('model')}` ({start.get('row')}, from {start.get('from')}) "
        f"adapted to `{meta.get('dataset')}`; test-fold pair accuracy, mean ± std over "
        f"{seeds} seeds, each model's epoch chosen on the dev fold.",
        "",
    ]
    for relation, settings in (meta.get("training") or {}).items():
        out += [f"{relation.upper()} models trained with: {_settings(settings)}.", ""]
    for curve in results.curves:
        majority = curve.majority_class["test"]
        out += [
            f"**{curve.relation.upper()}**: detector as loaded {curve.before['test']:.3f}; "
            f"in-domain ({curve.in_domain_trials} trials) {_fmt(curve.in_domain)}; test "
            f"majority class {majority['accuracy']:.3f} ({majority['answer']})",
            "",
            "| n trials | fine-tuned | from scratch | gap recovered |",
            "|---|---|---|---|",
        ]
        for point in curve.points:
            share = curve.recovered(point)
            out.append(
                f"| {point.n} | {_fmt(point.finetuned)} | {_fmt(point.scratch)} | "
                + ("—" if share is None else f"{share:.0%}")
                + " |"
            )
        out.append("")
    out += [f"- {line}" for line in goal_lines(results)]
    return "\n".join(out) + "\n"
