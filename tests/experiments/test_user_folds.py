"""Experiments on the user's folds file: the paper's folds written as a folds file give exactly
what the paper's Robot Pairs give with the trials' labels."""

from __future__ import annotations

from pathlib import Path

import pytest

from inon.data import load_robot_pairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext, with_folds
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.training.predictor import train_predictor
from inon.trials import TrialDataset
from inon.trials.folds import Folds, write_folds

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _paper_folds_file(small_trials: Path, ycb_root: Path, path: Path) -> Path:
    """The dataset's Robot Pairs with the paper's folds, as a folds file (paper order)."""
    present = set(TrialDataset.open(small_trials).pairs())
    robot = load_robot_pairs(ycb_root)
    pairs = tuple(
        (p.grasped, p.target, p.fold) for p in robot.pairs if (p.grasped, p.target) in present
    )
    objects = {name: fold for g, t, fold in pairs for name in (g, t)}
    write_folds(path, Folds(objects, pairs, ()))
    return path


def test_a_folds_file_replaces_the_papers_robot_pairs(
    small_trials: Path, ycb_root: Path, ctx: ExperimentContext, tmp_path: Path
) -> None:
    folds_file = _paper_folds_file(small_trials, ycb_root, tmp_path / "folds.json")
    mine = with_folds(ctx, small_trials, folds_file)
    assert mine.metadata()["folds"]["path"] == str(folds_file)
    config = TrainConfig(seeds=(1,), epochs=2)
    ours = train_predictor(
        small_trials, tmp_path / "ours", ctx=mine, config=config, row_label="Ego+L+V"
    )
    paper = train_predictor(
        small_trials,
        tmp_path / "paper",
        ctx=ctx,
        config=config,
        row_label="Ego+L+V",
        labels="trials",
    )
    for relation in ("in", "on"):
        a, b = ours.relations[relation], paper.relations[relation]
        assert a.kept.best_epoch == b.kept.best_epoch
        assert a.kept.dev_accuracy == pytest.approx(b.kept.dev_accuracy)
        assert a.kept.test_accuracy == pytest.approx(b.kept.test_accuracy)
        assert a.coverage is not None and b.coverage is not None
        found = [c.found for c in a.coverage]
        assert found == [c.found for c in b.coverage] and all(found)
        assert all(c.found == c.expected for c in a.coverage)  # nothing missing


def test_folds_naming_unknown_objects_are_refused(
    small_trials: Path, ctx: ExperimentContext, tmp_path: Path
) -> None:
    write_folds(
        tmp_path / "folds.json",
        Folds({"nobody": "train"}, (), ()),
    )
    from inon.objects import UnknownObjectError

    with pytest.raises(UnknownObjectError, match="nobody"):
        with_folds(ctx, small_trials, tmp_path / "folds.json")
    with pytest.raises(ExperimentError):
        from inon.experiments.engine.options import experiment_context as _context

        _context(None, folds=tmp_path)
