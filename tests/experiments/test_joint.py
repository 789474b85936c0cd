"""Training the egocentric rows on a second trial set beside the Robot Pairs' own
(`--joint-with`): the same model as the learning curve's joint one, dev and test kept to the
Robot Pairs, rows with pair geometry refused, and the served model trained the same way."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from curvecases import dataset_curve
from inon.cli import app
from inon.data import load_all_pairs, load_robot_pairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.spec import EGO_GEOMETRY_ROWS, TABLE_II_ROWS
from inon.experiments.tables.egocentric import (
    render_markdown,
    run_egocentric_experiment,
    write_egocentric_results,
)
from inon.experiments.tables.egocentric.examples import labelled_examples
from inon.experiments.tables.egocentric.joint import load_joint_set, shared_objects
from inon.experiments.training.predictor import train_predictor
from inon.features import ObjectEmbeddings
from inon.models.ego import load_ego_models
from inon.objects import ObjectTable
from inon.report import build_report

EGO = TABLE_II_ROWS[0]
CONFIG = TrainConfig(seeds=(1, 2), epochs=2)


@pytest.fixture(scope="module")
def ctx(objects: ObjectTable, embeddings: ObjectEmbeddings, ycb_root: Path) -> ExperimentContext:
    return ExperimentContext(
        objects, load_all_pairs(ycb_root), load_robot_pairs(ycb_root), embeddings, "digest"
    )


def test_joint_rows_are_the_learning_curves_joint_model_with_the_robot_pairs_figures(
    small_trials: Path, ctx: ExperimentContext, ycb_root: Path, tmp_path: Path
) -> None:
    plain = run_egocentric_experiment(
        small_trials, ctx=ctx, config=CONFIG, rows=[EGO], relations=["in"], labels="trials"
    )
    joint = run_egocentric_experiment(
        small_trials,
        ctx=ctx,
        config=CONFIG,
        rows=[EGO],
        relations=["in"],
        labels="trials",
        joint_with=small_trials,
    )
    # Trained on both sets: the second set's train trials, then the Robot Pairs' own.
    _, robot = labelled_examples(small_trials, ctx, "trials", ["in"])
    robot_train = len(robot.examples["in"]["train"].labels)
    assert joint.meta["joint_with"]["train_trials"] == {"in": robot_train}
    assert joint.meta["joint_with"]["train_pairs_sharing_an_object_with_dev_or_test"] == {"in": 0}
    assert "joint_with" not in plain.meta
    # The learning curve's joint model on the same trials (every train pair, 2 seeds) gives
    # the same dev and test accuracy per seed, bit for bit.
    curve = dataset_curve(small_trials, small_trials, ctx, config=CONFIG, sizes=(1000,), joint=True)
    (point,) = curve.points
    assert point.joint is not None
    by_fold = {r.fold: r for r in joint.records if r.row == EGO.label}
    assert by_fold["test"].honest is not None and by_fold["dev"].honest is not None
    assert list(by_fold["test"].honest.per_seed or ()) == list(point.joint.per_seed)
    assert list(by_fold["dev"].honest.per_seed or ()) == list(point.joint.dev_per_seed)
    # The baselines keep to the Robot Pairs: the same with or without the second set.
    baselines = [r for r in joint.records if r.row in ("MC", "Random")]
    assert baselines == [r for r in plain.records if r.row in ("MC", "Random")]
    # The markdown and the report say what the rows trained on; a plain run's say nothing.
    said = f"also trained on the train trials of `{small_trials}` (IN {robot_train};"
    assert said in render_markdown(joint) and "also trained" not in render_markdown(plain)
    write_egocentric_results(tmp_path, joint)
    markdown, _ = build_report(tmp_path, trials=small_trials, data_root=ycb_root)
    assert said in markdown.read_text()


def test_rows_with_pair_geometry_and_leaking_sets_are_refused(
    small_trials: Path, ctx: ExperimentContext
) -> None:
    with pytest.raises(ExperimentError, match="pair geometry G"):
        run_egocentric_experiment(
            small_trials,
            ctx=ctx,
            config=CONFIG,
            rows=[EGO, EGO_GEOMETRY_ROWS[0]],
            labels="trials",
            joint_with=small_trials,
        )
    _, robot = labelled_examples(small_trials, ctx, "trials", ["in"])
    joint = load_joint_set(small_trials, ctx, robot, ["in"])
    assert joint.train_pairs["in"] == len({(g, t) for g, t, _ in robot.pairs["in"]["train"]})
    # A set whose train pairs name a dev or test object is counted (and `load_joint_set`
    # refuses it): here the Robot Pairs' dev and test pairs stand in as "train" pairs.
    leaking = type(robot)(
        robot.examples,
        robot.coverage,
        {"in": {"train": robot.pairs["in"]["dev"] + robot.pairs["in"]["test"]}},
        robot.trial_keys,
        robot.covered,
    )
    held_out = len(robot.pairs["in"]["dev"]) + len(robot.pairs["in"]["test"])
    assert shared_objects(leaking, robot, "in") == held_out > 0
    assert shared_objects(robot, robot, "in") == 0


def test_cli_joint_with_needs_trials_and_trains_the_served_model_jointly(
    small_trials: Path, ctx: ExperimentContext, tmp_path: Path
) -> None:
    runner = CliRunner()
    refused = runner.invoke(
        app,
        ["experiment", "robotpairs", "--no-ego", "--joint-with", str(small_trials)],
    )
    assert refused.exit_code == 2
    assert "--joint-with needs --trials" in refused.output
    model = tmp_path / "model"
    summary = train_predictor(
        small_trials,
        model,
        ctx=ctx,
        row_label=EGO.label,
        config=TrainConfig(seeds=(1,), epochs=1),
        labels="trials",
        relations=["in"],
        joint_with=small_trials,
    )
    assert summary.joint_with is not None
    assert summary.joint_with["dataset"] == str(small_trials)
    saved = load_ego_models(model).metadata
    assert saved["joint_with"]["train_trials"] == summary.joint_with["train_trials"]
