"""Choosing a linear row's setting without the test fold: on dev, or by cross-validation over
train+dev grouped by object; the correction rows on P's logit; the ablation under both
selections. Real Robot Pairs, real simulator drops (one per pair, a few targets)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from inon.choices import FOLDS
from inon.data import RobotPair, RobotPairs, load_robot_pairs
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.physical import PhysicalData
from inon.experiments.engine.selection import CVConfig, check_selection, object_splits
from inon.experiments.tables.linear import (
    CORRECTION_L2_GRID,
    EXTRA_LINEAR_ROWS,
    FeatureMaker,
    extra_linear_records,
    linear_records,
    prior_logits,
)
from inon.features import ObjectEmbeddings
from inon.features.geometry import GEOMETRY_DIM
from inon.objects import ObjectTable

TARGETS = ("065-j_cups", "027-skillet")  # train targets: a cup and a flat one


def _flip_in(pair: RobotPair) -> RobotPair:
    """The pair with its IN label flipped (every IN pair has one)."""
    assert pair.label_in is not None
    return replace(pair, label_in=1 - pair.label_in)


@pytest.fixture(scope="module")
def robot(ycb_root: Path, objects: ObjectTable) -> RobotPairs:
    return load_robot_pairs(ycb_root, objects=objects)


@pytest.fixture(scope="module")
def prior_pairs(robot: RobotPairs) -> RobotPairs:
    """The Robot Pairs onto a few targets of every fold (a prior of every pair is a minute)."""
    targets = set(TARGETS)
    for fold in ("dev", "test"):  # and the first two targets of dev and test
        targets |= set(list(dict.fromkeys(p.target for p in robot.pairs if p.fold == fold))[:2])
    kept = [p for p in robot.pairs if p.target in targets and p.label_in is not None]
    return RobotPairs(kept, [], robot.keep_maybe)


def test_object_splits_share_no_object_and_depend_on_names_and_seed_only(
    robot: RobotPairs,
) -> None:
    pairs = [(p.grasped, p.target) for p in robot.pairs if p.fold in ("train", "dev")]
    config = CVConfig(k=5, repeats=3, seed=7)
    splits = object_splits(pairs, config)
    assert {s.repeat for s in splits} == {0, 1, 2} and len(splits) <= 15
    for split in splits:
        fit = {o for i in split.fit for o in pairs[i]}
        held = {o for i in split.held_out for o in pairs[i]}
        assert fit and held and not fit & held  # no object on both sides
        assert not set(split.fit.tolist()) & set(split.held_out.tolist())
    # The same names and seed deal the same folds; another seed deals others.
    again = object_splits(list(pairs), config)
    assert all(np.array_equal(a.held_out, b.held_out) for a, b in zip(splits, again, strict=True))
    other = object_splits(pairs, CVConfig(k=5, repeats=3, seed=8))
    assert any(
        not np.array_equal(a.held_out, b.held_out) for a, b in zip(splits, other, strict=False)
    )
    with pytest.raises(ExperimentError, match="k >= 2"):
        CVConfig(k=1)
    with pytest.raises(ExperimentError, match="3 objects cannot make 5 object groups"):
        object_splits([("a", "b"), ("c", "b")], CVConfig(k=5))
    with pytest.raises(ExperimentError, match="selection must be one of dev, cv"):
        check_selection("test")


def test_correction_features_are_the_smoothed_logits_of_the_prior(
    prior_pairs: RobotPairs, physical: PhysicalData, embeddings: ObjectEmbeddings
) -> None:
    pairs = prior_pairs.get("train", "in")
    logits = prior_logits(physical, [(p.grasped, p.target) for p in pairs])
    assert physical.prior is not None
    for pair, row in zip(pairs, logits, strict=True):
        yes_in, _, drops = physical.prior.counts[(pair.grasped, pair.target)]
        share = (yes_in + 0.5) / (drops + 1)
        assert row[0] == pytest.approx(np.log(share / (1 - share)))
    fitted = FeatureMaker(physical, "G+P", correction=True).fit(pairs)
    x = fitted(pairs)
    assert x.shape == (len(pairs), GEOMETRY_DIM + 2)
    assert np.array_equal(x[:, -2:], logits) and fitted.unpenalised(x.shape[1]) == (33, 34)
    full = FeatureMaker(physical, "L+V+G+P", True, embeddings, components=4).fit(pairs)
    wide = full(pairs)
    assert wide.shape == (len(pairs), 4 * 4 + GEOMETRY_DIM + 2)
    # The embeddings' components are standardised over the fitting pairs' objects.
    assert np.all(np.abs(wide[:, :16]) < 10)
    with pytest.raises(ExperimentError, match="needs the objects' embeddings"):
        FeatureMaker(physical, "L+V+G+P", True)


def test_cv_selection_chooses_on_train_dev_folds_and_never_on_test(
    prior_pairs: RobotPairs, physical: PhysicalData, embeddings: ObjectEmbeddings
) -> None:
    folds = {f: prior_pairs.get(f, "in") for f in FOLDS}
    cv = CVConfig(k=3, repeats=4)
    records = linear_records(
        "robotpairs", physical, "in", folds, correction=True, select="cv", cv=cv
    )
    dev, test = records
    assert dev.row == test.row == "G+P correction cv"
    chosen = dev.details["linear"]
    assert chosen["chosen_on"] == "cv over train+dev" and chosen["fitted_on"] == ["train", "dev"]
    scores = chosen["cv_accuracy_by_l2"] | {
        f"b{k}": v for k, v in chosen["cv_accuracy_by_l2_balanced"].items()
    }
    assert len(scores) == 2 * len(CORRECTION_L2_GRID)
    assert dev.honest is not None and test.honest is not None
    assert dev.honest.mean == max(scores.values())  # the dev cell: the CV figure
    assert dev.pairs is None and dev.details["linear"]["cv"]["k"] == 3
    assert dev.details["linear"]["cv"]["held_out_evaluations"] > 0
    # Changing the test fold's labels changes no choice: only test's own figure.
    flipped = {**folds, "test": [_flip_in(p) for p in folds["test"]]}
    again = linear_records(
        "robotpairs", physical, "in", flipped, correction=True, select="cv", cv=cv
    )
    assert again[0] == dev
    assert again[1].details["linear"]["l2"] == chosen["l2"]
    assert again[1].honest is not None
    assert again[1].honest.mean == pytest.approx(1 - test.honest.mean)
    # The dev-chosen row of the same inputs fits train only.
    on_dev = linear_records("robotpairs", physical, "in", folds, correction=True)
    assert on_dev[0].row == "G+P correction" and on_dev[0].details["linear"]["fitted_on"] == [
        "train"
    ]
    rows = extra_linear_records("robotpairs", physical, "in", folds, embeddings)
    assert [r.row for r in rows[::2]] == [r.name for r in EXTRA_LINEAR_ROWS]
