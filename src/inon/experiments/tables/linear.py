"""The "G+P linear" row and its kin: logistic regressions on geometry G, the physics prior P
and (for "L+V+G+P linear") the objects' language and vision embeddings.

Why rows of their own: with 196 train Robot Pairs the paper's two-layer encoders reach .99 on
train and fall back to about the majority class on ON, while P read as an answer (no training)
already beats them on dev. These rows keep the physical inputs and drop the capacity: one
weight per feature (the pair's 33 geometry columns, `inon.features.geometry`, and the two
shares of the prior, centred to [-1, 1]), with an L2 penalty from `L2_GRID` and the class
weighting (none, or balanced: the train folds' yes shares differ from dev's) chosen together
(best accuracy; on ties the stronger penalty, then no weighting). No seeds and no epochs, so
both protocols give one figure; test is read once, at the chosen setting.

Beyond G+P:
- a "correction" row takes P as the logit of each share ((k + 1/2) / (n + 1) of n drops),
  unpenalised, and G penalised: a learned correction on top of the physics prior (with a
  strong penalty it is P with a threshold calibrated on the fitting pairs);
- "L+V+G+P" adds, per object of the pair, the first `EMBEDDING_COMPONENTS` principal
  components of its language and of its vision embedding (fitted on the objects of the
  fitting pairs only, standardised there): the paper's object data in a model small enough
  for 196 pairs.

Where the setting is chosen (`inon.experiments.engine.selection`): `select="dev"` fits on train and
chooses on dev (the honest protocol, rows named as before); `select="cv"` chooses by
cross-validation over train+dev grouped by object, fits the chosen setting on train+dev, and
names the row with " cv" (its dev record holds the cross-validated accuracy, not a dev fit).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal, ParamSpec, TypeVar

import numpy as np

from inon.choices import EVAL_FOLDS, Fold, Relation
from inon.data.pairs import LabelledPair, RobotPair
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.physical import PhysicalData, PhysicalDataError
from inon.experiments.engine.selection import (
    CVConfig,
    Selection,
    check_selection,
    held_out_coverage,
    object_splits,
)
from inon.experiments.engine.spec import LINEAR_ROW, paper_value
from inon.features.objects import ObjectEmbeddings
from inon.models.linear import LogisticModel, fit_logistic
from inon.records import Record, Stats

L2_GRID = (0.001, 0.01, 0.03, 0.1, 0.3, 1.0)
WEIGHTINGS = (False, True)  # balanced class weights or not: chosen with the penalty
LINEAR_FEATURES = ("geometry (33)", "physics prior, 2 x share - 1 (2)")
# The inputs a linear row may take (the ablation, `inon experiment ablation`, fits each).
FeatureSet = Literal["G", "P", "G+P", "L+V+G+P"]
FEATURE_SETS: tuple[FeatureSet, ...] = ("G", "P", "G+P")
EMBEDDING_FEATURE_SETS: tuple[FeatureSet, ...] = ("L+V+G+P",)
EMBEDDING_COMPONENTS = 8  # principal components per modality and object

# A correction row's penalty reaches further: at its strongest it is the prior alone with a
# threshold calibrated on the fitting pairs.
CORRECTION_L2_GRID = (*L2_GRID, 3.0, 10.0)

Pairs = Sequence[LabelledPair | RobotPair]


@dataclass(frozen=True)
class LinearRow:
    """One linear row of Tables A1 / A2 beyond "G+P linear" (which is `LinearRow()` chosen on
    dev): its inputs, whether P enters as a corrected logit, and where it is chosen."""

    features: FeatureSet = "G+P"
    correction: bool = False
    select: Selection = "dev"

    @property
    def name(self) -> str:
        return linear_row_name(self.features, correction=self.correction, select=self.select)


# The tables' linear rows beyond "G+P linear" (with their learned physical rows: `inon
# experiment allpairs / robotpairs-no-ego`, `inon reproduce --full`), named before any run.
EXTRA_LINEAR_ROWS = (
    LinearRow("G+P", select="cv"),
    LinearRow("G+P", correction=True),
    LinearRow("G+P", correction=True, select="cv"),
    LinearRow("L+V+G+P", correction=True),
    LinearRow("L+V+G+P", correction=True, select="cv"),
)
# Cross-validation per table: Robot Pairs' dev fold is small, so its folds are dealt 10 times;
# All Pairs' dev fold holds 100 IN and 400 ON pairs and its fits are 10x larger: twice.
CV_BY_TABLE = {"robotpairs": CVConfig(k=5, repeats=10), "allpairs": CVConfig(k=5, repeats=2)}


def linear_row_name(
    features: FeatureSet = "G+P",
    soft: bool = False,
    *,
    correction: bool = False,
    select: Selection = "dev",
) -> str:
    """ "G+P linear" (the row of Tables A1 and A2), "G linear", "P linear", "... soft";
    "G+P correction" (P as an unpenalised logit); " cv" when chosen by cross-validation."""
    if correction:
        name = f"{features} correction"
    else:
        name = LINEAR_ROW if features == "G+P" else f"{features} linear"
    return name + (" soft" if soft else "") + (" cv" if select == "cv" else "")


def _needs(physical: PhysicalData, features: FeatureSet, correction: bool) -> None:
    need_g, need_p = "G" in features, "P" in features or correction
    if (need_g and physical.geometry is None) or (need_p and physical.prior is None):
        name = linear_row_name(features, correction=correction)
        raise PhysicalDataError(f"row {name!r} needs geometry features and the prior")


def linear_features(
    physical: PhysicalData, pairs: Pairs, features: FeatureSet = "G+P"
) -> np.ndarray:
    """(N, 35) for G+P: G of each pair, then its prior's IN and ON shares as 2 * share - 1;
    (N, 33) for G alone, (N, 2) for P alone (the rows that fit nothing to make features)."""
    if features not in FEATURE_SETS:
        raise ExperimentError(f"features must be one of {FEATURE_SETS}, got {features!r}")
    _needs(physical, features, False)
    grasped, target = [p.grasped for p in pairs], [p.target for p in pairs]
    parts = []
    if "G" in features:
        parts.append(physical.needed_geometry().pairs(grasped, target).astype(np.float64))
    if "P" in features:
        prior = physical.needed_prior().features(grasped, target).astype(np.float64)
        parts.append(prior * 2.0 - 1.0)
    return np.concatenate(parts, axis=1)


def prior_logits(physical: PhysicalData, pairs: Sequence[tuple[str, str]]) -> np.ndarray:
    """(N, 2): the logit of each prior share, smoothed as (k + 1/2) / (n + 1) of n drops, per
    (grasped, target)."""
    if physical.prior is None:
        raise PhysicalDataError("the prior's logits need the physics prior")
    counts = [physical.prior.counts[pair] for pair in pairs]
    found = np.array(counts, dtype=np.float64).reshape(len(pairs), 3)
    shares = (found[:, :2] + 0.5) / (found[:, 2:3] + 1.0)
    return np.log(shares) - np.log1p(-shares)


@dataclass(frozen=True)
class _Embedding:
    """Per modality, the principal axes of the fitting objects' embeddings and the scale of
    their components there."""

    mean: np.ndarray
    axes: np.ndarray  # (components, dim)
    scale: np.ndarray  # (components,)

    @classmethod
    def fit(cls, table: np.ndarray, components: int) -> _Embedding:
        mean = table.mean(axis=0)
        _, _, vt = np.linalg.svd(table - mean, full_matrices=False)
        axes = vt[: min(components, len(vt))]
        projected = (table - mean) @ axes.T
        return cls(mean, axes, np.maximum(projected.std(axis=0), 1e-8))

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        return ((rows - self.mean) @ self.axes.T) / self.scale


@dataclass(frozen=True)
class FeatureMaker:
    """The features of one linear row; `fit` on the fitting pairs (the embeddings' components
    are fitted there), then `__call__` on any pairs."""

    physical: PhysicalData
    features: FeatureSet = "G+P"
    correction: bool = False
    embeddings: ObjectEmbeddings | None = None
    components: int = EMBEDDING_COMPONENTS
    # The features that need no fitting (G, P), per pair, computed once.
    _static: dict[tuple[str, str], np.ndarray] = field(
        default_factory=dict, compare=False, repr=False
    )

    def static(self, pairs: Pairs) -> np.ndarray:
        """(N, width) of the features fitted on nothing: G, then P (shares or logits)."""
        missing = list(
            dict.fromkeys(k for p in pairs if (k := (p.grasped, p.target)) not in self._static)
        )
        if missing:
            grasped, target = [g for g, _ in missing], [t for _, t in missing]
            parts = [np.zeros((len(missing), 0))]
            if "G" in self.features:
                geometry = self.physical.needed_geometry()
                parts.append(geometry.pairs(grasped, target).astype(np.float64))
            if self.correction:
                parts.append(prior_logits(self.physical, missing))
            elif "P" in self.features:
                prior = self.physical.needed_prior().features(grasped, target).astype(np.float64)
                parts.append(prior.reshape(len(missing), 2) * 2.0 - 1.0)
            for key, row in zip(missing, np.concatenate(parts, axis=1), strict=True):
                self._static[key] = row
        rows = [self._static[(p.grasped, p.target)] for p in pairs]
        if not rows:
            raise ExperimentError("no pairs to make features of")
        return np.array(rows, dtype=np.float64)

    def __post_init__(self) -> None:
        if self.features not in (*FEATURE_SETS, *EMBEDDING_FEATURE_SETS):
            raise ExperimentError(f"unknown linear features {self.features!r}")
        _needs(self.physical, self.features, self.correction)
        if self.features in EMBEDDING_FEATURE_SETS and self.embeddings is None:
            raise ExperimentError(f"row {self.features!r} needs the objects' embeddings")

    def fit(self, pairs: Pairs) -> _FittedFeatures:
        parts: dict[str, _Embedding] = {}
        if self.embeddings is not None and self.features in EMBEDDING_FEATURE_SETS:
            names = sorted({n for p in pairs for n in (p.grasped, p.target)})
            rows = [self.embeddings.row(n) for n in names]
            for modality in ("language", "vision"):
                table = np.asarray(getattr(self.embeddings, modality), dtype=np.float64)[rows]
                parts[modality] = _Embedding.fit(table, self.components)
        return _FittedFeatures(self, parts)


@dataclass(frozen=True)
class _FittedFeatures:
    maker: FeatureMaker
    embedding: dict[str, _Embedding]

    def unpenalised(self, width: int) -> tuple[int, ...]:
        """The prior's logit columns of a correction row (the last two of `width`)."""
        return (width - 2, width - 1) if self.maker.correction else ()

    def __call__(self, pairs: Pairs) -> np.ndarray:
        m = self.maker
        grasped, target = [p.grasped for p in pairs], [p.target for p in pairs]
        parts = [np.zeros((len(pairs), 0))]
        if m.embeddings is not None and self.embedding:
            for modality, fitted in self.embedding.items():
                table = np.asarray(getattr(m.embeddings, modality), dtype=np.float64)
                for names in (grasped, target):
                    rows = [m.embeddings.row(n) for n in names]
                    parts.append(fitted(table[rows].reshape(len(rows), -1)))
        parts.append(m.static(pairs))
        return np.concatenate(parts, axis=1)


def _labels(pairs: Pairs, relation: str) -> np.ndarray:
    values = [p.label if isinstance(p, LabelledPair) else p.label(relation) for p in pairs]
    return np.array([int(v or 0) for v in values], dtype=np.int64)


def _targets(physical: PhysicalData, pairs: Pairs, relation: str, soft: bool) -> np.ndarray:
    if not soft:
        return _labels(pairs, relation).astype(np.float64)
    if not all(isinstance(p, LabelledPair) for p in pairs):
        raise ExperimentError("soft targets are the crowd's votes of All Pairs pairs")
    return physical.soft_targets(pairs, relation).numpy().astype(np.float64)  # type: ignore[arg-type]


Setting = tuple[bool, float]  # (balanced, l2)
_P = ParamSpec("_P")
_R = TypeVar("_R")


def _one_blas_thread(function: Callable[_P, _R]) -> Callable[_P, _R]:
    """`function` with BLAS held to one thread: the linear rows' fits are small (at most
    2900 x 67), where OpenBLAS' threads only cost (5-20x slower on 2 busy cores)."""

    @functools.wraps(function)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"):
            return function(*args, **kwargs)

    return wrapper


def _fit(
    fitted: _FittedFeatures, x: np.ndarray, targets: np.ndarray, setting: Setting
) -> LogisticModel:
    balanced, l2 = setting
    unpenalised = fitted.unpenalised(x.shape[1])
    return fit_logistic(x, targets, l2, balanced=balanced, unpenalised=unpenalised)


def _choose(scores: dict[Setting, float]) -> Setting:
    """Best score; on ties the stronger penalty (the simpler model), then no weighting."""
    return max(scores, key=lambda s: (scores[s], s[1], not s[0]))


def _cv_scores(
    maker: FeatureMaker,
    pairs: Pairs,
    relation: str,
    targets: np.ndarray,
    settings: Sequence[Setting],
    cv: CVConfig,
) -> tuple[dict[Setting, float], dict[str, object]]:
    """Each setting's accuracy pooled over the held-out parts of grouped cross-validation."""
    splits = object_splits([(p.grasped, p.target) for p in pairs], cv)
    labels = _labels(pairs, relation)
    hits = dict.fromkeys(settings, 0)
    total = 0
    for split in splits:
        fit_pairs = [pairs[i] for i in split.fit]
        held_pairs = [pairs[i] for i in split.held_out]
        if len(set(labels[split.fit].tolist())) < 2:
            continue  # a fitting part of one class says nothing about a weighting
        total += len(held_pairs)
        fitted = maker.fit(fit_pairs)
        x, held_x = fitted(fit_pairs), fitted(held_pairs)
        for setting in settings:
            predicted = _fit(fitted, x, targets[split.fit], setting).predict(held_x)
            hits[setting] += int(np.sum(predicted == labels[split.held_out]))
    if total == 0:
        raise ExperimentError("no cross-validation fold has both classes in its fitting part")
    return {s: hits[s] / total for s in settings}, held_out_coverage(splits, len(pairs))


@_one_blas_thread
def linear_records(
    table: str,
    physical: PhysicalData,
    relation: Relation,
    folds: Mapping[Fold, Pairs],
    l2_grid: Sequence[float] | None = None,
    weightings: Sequence[bool] = WEIGHTINGS,
    *,
    features: FeatureSet = "G+P",
    soft: bool = False,
    correction: bool = False,
    embeddings: ObjectEmbeddings | None = None,
    select: Selection = "dev",
    cv: CVConfig | None = None,
) -> list[Record]:
    """The "G+P linear" row of `table` for `relation` (or the row of other `features`, or a
    correction row on the prior's logits, its penalties from `CORRECTION_L2_GRID` unless
    `l2_grid` is given). With `select="dev"`: fitted on `folds["train"]`,
    its penalty and class weighting chosen on `folds["dev"]`, then read on dev and test. With
    `select="cv"`: chosen by cross-validation over train+dev grouped by object, fitted on
    train+dev, read on test (its dev record holds the cross-validated accuracy). With `soft`
    (All Pairs), it fits the crowd's vote shares (`physical.votes`) instead of the rounded
    labels; accuracy is always on the labels."""
    if l2_grid is None:
        l2_grid = CORRECTION_L2_GRID if correction else L2_GRID
    if not l2_grid or not weightings:
        raise ExperimentError("at least one L2 penalty and one weighting to choose from")
    select = check_selection(select)
    cv = cv or CV_BY_TABLE.get(table, CVConfig())
    maker = FeatureMaker(physical, features, correction, embeddings)
    settings = [(balanced, float(l2)) for balanced in weightings for l2 in l2_grid]
    row = linear_row_name(features, soft, correction=correction, select=select)
    train, dev = list(folds["train"]), list(folds["dev"])
    coverage: dict[str, object] | None = None
    if select == "dev":
        fit_pairs = train
        targets = _targets(physical, train, relation, soft)
        dev_labels = _labels(dev, relation)
        fitted = maker.fit(train)
        x, dev_x = fitted(train), fitted(dev)
        scores = {}
        for setting in settings:
            predicted = _fit(fitted, x, targets, setting).predict(dev_x)
            scores[setting] = float(np.mean(predicted == dev_labels))
    else:
        fit_pairs = train + dev
        targets = _targets(physical, fit_pairs, relation, soft)
        scores, coverage = _cv_scores(maker, fit_pairs, relation, targets, settings, cv)
    chosen = _choose(scores)
    fitted = maker.fit(fit_pairs)
    fit_x = fitted(fit_pairs)
    model = _fit(fitted, fit_x, targets, chosen)
    fit_accuracy = float(np.mean(model.predict(fit_x) == _labels(fit_pairs, relation)))
    out = []
    for fold in EVAL_FOLDS:
        pairs = folds[fold]
        y = _labels(pairs, relation)
        listed = tuple((p.grasped, p.target, int(v)) for p, v in zip(pairs, y, strict=True))
        predicted = model.predict(fitted(pairs))
        accuracy = float(np.mean(predicted == y))
        if select == "cv" and fold == "dev":
            accuracy = scores[chosen]  # held out by cross-validation, never a fitted pair
        stats = Stats.single(accuracy)
        details: dict[str, object] = {
            "features": _feature_names(maker),
            "targets": "crowd vote shares" if soft else "labels",
            "l2": chosen[1],
            "balanced": chosen[0],
            "chosen_on": "dev" if select == "dev" else "cv over train+dev",
            "fitted_on": ["train"] if select == "dev" else ["train", "dev"],
            "yes_rate": float(predicted.mean()),
        }
        key = "dev_accuracy_by_l2" if select == "dev" else "cv_accuracy_by_l2"
        details[key] = {str(l2): v for (b, l2), v in scores.items() if not b}
        details[key + "_balanced"] = {str(l2): v for (b, l2), v in scores.items() if b}
        if coverage is not None:
            details["cv"] = cv.as_dict() | coverage
            if fold == "dev":
                details["dev_figure"] = "cross-validated accuracy over train+dev (held-out pairs)"
        cv_dev = select == "cv" and fold == "dev"
        record = Record(
            table,
            fold,
            row,
            relation,
            stats,
            stats,
            paper_value(table, fold, row, relation),
            pairs=None if cv_dev else listed,
            predictions=None if cv_dev else (tuple(predicted.tolist()),),
            details={"train_accuracy": fit_accuracy, "linear": details},
        )
        out.append(record)
    return out


def _feature_names(maker: FeatureMaker) -> list[str]:
    names = []
    if maker.features in EMBEDDING_FEATURE_SETS:
        c = maker.components
        names += [f"language and vision embeddings, {c} components per object (4 x {c})"]
    if "G" in maker.features:
        names.append(LINEAR_FEATURES[0])
    if maker.correction:
        names.append("physics prior, logit of (k + 1/2) / (n + 1), unpenalised (2)")
    elif "P" in maker.features:
        names.append(LINEAR_FEATURES[1])
    return names


def extra_linear_records(
    table: str,
    physical: PhysicalData,
    relation: Relation,
    folds: Mapping[Fold, Pairs],
    embeddings: ObjectEmbeddings,
    rows: Sequence[LinearRow] = EXTRA_LINEAR_ROWS,
) -> list[Record]:
    """The records of `rows` (the tables' linear rows beyond "G+P linear")."""
    out: list[Record] = []
    for row in rows:
        out += linear_records(
            table,
            physical,
            relation,
            folds,
            features=row.features,
            correction=row.correction,
            embeddings=embeddings,
            select=row.select,
        )
    return out
