"""The Robot Pairs experiment on a small synthetic trial dataset (2 seeds, 2 epochs)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from inon.choices import FOLDS, RELATIONS
from inon.data import RobotPair, load_robot_pairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.spec import TABLE_II_ROWS, paper_numbers
from inon.experiments.tables.egocentric import (
    EGO_TABLE_ROWS,
    TABLE_A2_LABELS,
    TABLE_II_LABELS,
    labelled_examples,
    match_robot_pairs,
    prepare_examples,
    run_egocentric_experiment,
    write_egocentric_results,
)
from inon.experiments.tables.objectdata import robot_no_ego_row
from inon.experiments.tables.objectdata_jobs import run_allpairs_table
from inon.experiments.training.predictor import train_predictor
from inon.features.objects import ObjectEmbeddings
from inon.predict import Prediction, Predictor
from inon.trials import Trial, TrialDataset
from trialcases import outcome_pairs, outcome_trial, table_scene

PAIRS_PER_FOLD = {"train": 6, "dev": 3, "test": 3}
TRIALS_PER_PAIR = 2


pytestmark = pytest.mark.usefixtures("one_torch_thread")


# The grasped object raises the target's top when ON, lands lower inside it when IN, and
# beside it otherwise.
SCENE = table_scene((90, 110), 0.60, on_top_change=-0.06, target=False)


def synthetic_trial(pair: RobotPair, trial: int, seed: int) -> Trial:
    """A pooled trial whose depth change shows the outcome (`SCENE`)."""
    return outcome_trial(pair, trial, seed, SCENE)


def _p_in(prediction: Prediction) -> float:
    """The IN probability of a model folder that has an IN model."""
    assert prediction.p_in is not None
    return prediction.p_in


def _chosen_pairs(ycb_root: Path) -> list[RobotPair]:
    # Both yes and no outcomes for IN (container targets) and a few ON-only pairs.
    in_each = {fold: count // 2 + 1 for fold, count in PAIRS_PER_FOLD.items()}
    return outcome_pairs(load_robot_pairs(ycb_root), in_each, on_only=2)


@pytest.fixture(scope="module")
def dataset_path(tmp_path_factory: pytest.TempPathFactory, ycb_root: Path) -> Path:
    path = tmp_path_factory.mktemp("trials") / "robot"
    dataset = TrialDataset.create(path, resolution="pooled")
    trials = [
        synthetic_trial(pair, trial, seed=100 * index + trial)
        for index, pair in enumerate(_chosen_pairs(ycb_root))
        for trial in range(TRIALS_PER_PAIR)
    ]
    # A pair that is not a Robot Pair: its trials must be ignored.
    stray = RobotPair("065-a_cups", "065-b_cups", "train", 1, 1, "y", "y")
    trials.append(synthetic_trial(stray, 0, seed=9999))
    dataset.add_many(trials)
    return path


def test_matching_counts_found_and_missing_pairs_and_ignores_strays(
    dataset_path: Path, ycb_root: Path
) -> None:
    robot_pairs = load_robot_pairs(ycb_root)
    chosen = _chosen_pairs(ycb_root)
    matched, coverage = match_robot_pairs(TrialDataset.open(dataset_path), robot_pairs, "in")
    for fold in ("train", "dev", "test"):
        expected_found = sum(1 for p in chosen if p.fold == fold and p.label_in is not None)
        assert coverage[fold].found == expected_found == len(matched[fold])
        assert coverage[fold].expected == len(robot_pairs.get(fold, "in"))
        assert len(coverage[fold].missing) == coverage[fold].expected - expected_found
        assert coverage[fold].trials == expected_found * TRIALS_PER_PAIR
    names = {(m.pair.grasped, m.pair.target) for fold in matched.values() for m in fold}
    assert ("065-a_cups", "065-b_cups") not in names
    on_matched, _ = match_robot_pairs(TrialDataset.open(dataset_path), robot_pairs, "on")
    for fold in FOLDS:
        on_only = sum(1 for p in chosen if p.fold == fold and p.label_in is None)
        assert len(on_matched[fold]) == len(matched[fold]) + on_only
    assert any(p.label_in is None for p in chosen)  # some ON-only pairs are in the dataset


def test_examples_are_one_per_trial_with_the_robot_pair_label(
    dataset_path: Path, ycb_root: Path, embeddings: ObjectEmbeddings
) -> None:
    prepared = prepare_examples(
        TrialDataset.open(dataset_path), load_robot_pairs(ycb_root), embeddings
    )
    train = prepared.examples["on"]["train"]
    matched, _ = match_robot_pairs(
        TrialDataset.open(dataset_path), load_robot_pairs(ycb_root), "on"
    )
    assert len(train) == len(matched["train"]) * TRIALS_PER_PAIR
    assert train.inputs["color"].shape[1:] == (4, 48, 64)
    assert train.inputs["depth"].shape[1:] == (1, 48, 64)
    assert train.inputs["vision_delta"].shape[1] == embeddings.vision.shape[1]
    for index, pair in enumerate(m.pair for m in matched["train"]):
        rows = (train.groups == index).nonzero().flatten()
        assert len(rows) == TRIALS_PER_PAIR
        assert set(train.labels[rows].tolist()) == {pair.label_on}
    # The grasped-minus-target deltas, from the embedding table itself.
    first = matched["train"][0].pair
    vision_delta, _ = embeddings.pair_deltas([first.grasped], [first.target])
    np.testing.assert_allclose(train.inputs["vision_delta"][0].numpy(), vision_delta[0])


def test_rows_cover_table_i_and_all_of_table_a2_once() -> None:
    labels = [row.label for row in EGO_TABLE_ROWS]
    assert len(labels) == len(set(labels)) == 14  # Ego, Ego att + the twelve A2 rows
    assert set(TABLE_II_LABELS) - {"MC", "Random"} <= set(labels)
    assert len(TABLE_A2_LABELS) == 12 + 1 + 2  # the paper's twelve, Ego att, MC, random


@pytest.fixture(scope="module")
def pretrained_dir(tmp_path_factory: pytest.TempPathFactory, ctx: ExperimentContext) -> Path:
    folder = tmp_path_factory.mktemp("pretrained")
    run_allpairs_table(ctx, TrainConfig(seeds=(1, 2), epochs=1), folder)
    return folder


def test_experiment_runs_both_tables_and_reports_coverage_baselines_and_paper(
    dataset_path: Path,
    ycb_root: Path,
    ctx: ExperimentContext,
    pretrained_dir: Path,
    tmp_path: Path,
) -> None:
    done: list[str] = []
    result = run_egocentric_experiment(
        dataset_path,
        ctx=ctx,
        config=TrainConfig(seeds=(1, 2), epochs=2),
        pretrained_dir=pretrained_dir,
        on_done=done.append,
    )
    json.dumps(result.to_json())  # JSON-able
    assert "the robot's label" in result.meta["scoring"]  # the protocol is named
    records = [r for r in result.records if r.row not in ("MC", "Random")]
    assert len(records) == 14 * 2 * 2  # rows x relations x folds
    assert len(done) == 14 * 2
    for record in records:
        protocol = record.paper_protocol
        assert protocol.per_seed is not None and record.honest is not None
        assert record.pairs is not None and record.predictions is not None
        assert 0.0 <= protocol.mean <= 1.0 and len(protocol.per_seed) == 2
        assert len(record.details["curves"]["dev"][0]) == 2  # one accuracy per epoch
        # Every seed's voted prediction per pair, in the order of the listed pairs.
        assert len(record.predictions) == 2
        assert all(len(seed) == len(record.pairs) for seed in record.predictions)
        correct = [
            np.mean([p == pair[2] for p, pair in zip(seed, record.pairs, strict=True)])
            for seed in record.predictions
        ]
        assert correct == pytest.approx(record.honest.per_seed)
        reported = paper_numbers()["robotpairs"][record.fold].get(record.row)
        if reported is None:  # M_att is not the paper's
            assert record.row == "Ego att" and record.paper is None
        else:
            assert record.paper == tuple(reported[record.relation])
        # The paper protocol's best-over-epochs is never below the honest pick.
        assert protocol.mean >= record.honest.mean - 1e-9

    # Majority class by hand: the train pairs' majority label scored on the dev pairs.
    robot_pairs = load_robot_pairs(ycb_root)
    matched, _ = match_robot_pairs(TrialDataset.open(dataset_path), robot_pairs, "in")
    train_labels = [m.pair.label_in for m in matched["train"]]
    known = [label for label in train_labels if label is not None]
    assert len(known) == len(train_labels)  # every IN pair has an IN label
    majority = int(2 * sum(known) > len(known))
    dev_labels = [m.pair.label_in for m in matched["dev"]]
    expected = np.mean([label == majority for label in dev_labels])
    mc = [r for r in result.records if r.row == "MC" and r.relation == "in" and r.fold == "dev"]
    assert mc[0].paper_protocol.mean == pytest.approx(expected)

    coverage = {(c.relation, c.fold): c for c in result.meta["coverage"]}
    assert coverage[("in", "test")].found == len(matched["test"])
    assert coverage[("in", "test")].missing
    assert result.meta["trials_used"] == result.meta["dataset_trials"] - 1  # the stray

    json_path, md_path = write_egocentric_results(tmp_path, result)
    environment = json.loads(json_path.read_text())["meta"]["environment"]
    assert environment["torch"] and environment["conv_backend"] in ("c", "torch")
    markdown = md_path.read_text()
    assert "Table II" in markdown and "Table A2" in markdown
    assert "| test | Ego+L+V pre |" in markdown and "| dev | MC |" in markdown
    assert "0.77 ± 0.05" in markdown  # the paper's Ego IN test figure beside ours


def test_same_seeds_give_the_same_results(
    dataset_path: Path, ctx: ExperimentContext, pretrained_dir: Path
) -> None:
    runs = [
        run_egocentric_experiment(
            dataset_path,
            ctx=ctx,
            config=TrainConfig(seeds=(2,), epochs=1),
            pretrained_dir=pretrained_dir,
            rows=TABLE_II_ROWS,
            relations=["on"],
        ).records
        for _ in range(2)
    ]
    assert runs[0] == runs[1]


def test_rows_without_ego_are_the_object_data_model_on_the_covered_pairs(
    dataset_path: Path, ctx: ExperimentContext, pretrained_dir: Path
) -> None:
    """Their input is the same in every trial of a pair: they train the paper's object-data
    model on one example per covered pair, exactly as Table A2 without trials does."""
    config = TrainConfig(seeds=(1, 2), epochs=2)
    rows = [row for row in EGO_TABLE_ROWS if row.label in ("L+V", "V pre")]
    result = run_egocentric_experiment(
        dataset_path, ctx=ctx, config=config, pretrained_dir=pretrained_dir, rows=rows
    )
    dataset = TrialDataset.open(dataset_path)
    covered = prepare_examples(dataset, ctx.robot_pairs, ctx.embeddings).covered
    assert {(p.grasped, p.target) for p in covered.pairs} <= set(dataset.pairs())
    trained = [r for r in result.records if r.row not in ("MC", "Random")]
    expected = [
        record
        for relation in ("in", "on")
        for row in rows
        for record in robot_no_ego_row(
            ctx.embeddings, covered, relation, row, config, pretrained_dir
        )
    ]
    assert trained == expected
    train_pairs = {relation: len(covered.get("train", relation)) for relation in ("in", "on")}
    assert all(len(r.details["curves"]["train_loss"][0]) == 2 for r in trained)
    assert train_pairs["in"] == len(match_robot_pairs(dataset, ctx.robot_pairs, "in")[0]["train"])


def test_missing_trials_or_pretraining_are_clear_errors(
    tmp_path: Path, ycb_root: Path, ctx: ExperimentContext, dataset_path: Path
) -> None:
    dataset = TrialDataset.create(tmp_path / "train-only", resolution="pooled")
    pairs = [p for p in _chosen_pairs(ycb_root) if p.fold == "train"]
    dataset.add_many(synthetic_trial(p, 0, seed=i) for i, p in enumerate(pairs))
    config = TrainConfig(seeds=(1,), epochs=1)
    with pytest.raises(ExperimentError, match="no trial of any dev Robot Pair"):
        run_egocentric_experiment(
            tmp_path / "train-only", ctx=ctx, config=config, rows=TABLE_II_ROWS[:1]
        )
    with pytest.raises(ExperimentError, match="inon experiment allpairs"):
        run_egocentric_experiment(dataset_path, ctx=ctx, config=config, rows=TABLE_II_ROWS)
    with pytest.raises(ExperimentError, match="no All Pairs pretraining for IN"):
        run_egocentric_experiment(
            dataset_path,
            ctx=ctx,
            config=config,
            rows=TABLE_II_ROWS,
            pretrained_dir=tmp_path / "empty",
        )


def test_trained_predictor_reloads_with_its_recorded_dev_accuracy(
    dataset_path: Path,
    ycb_root: Path,
    ctx: ExperimentContext,
    pretrained_dir: Path,
    tmp_path: Path,
) -> None:
    summary = train_predictor(
        dataset_path,
        tmp_path / "model",
        ctx=ctx,
        config=TrainConfig(seeds=(1,), epochs=3),
        pretrained_dir=pretrained_dir,
        seed=1,
    )
    assert summary.row == "Ego+L+V pre"
    predictor = Predictor.load(tmp_path / "model", root=ycb_root)
    dataset = TrialDataset.open(dataset_path)
    for relation in ("in", "on"):
        matched, _ = match_robot_pairs(dataset, load_robot_pairs(ycb_root), relation)
        correct = []
        for found in matched["dev"]:
            trials = [dataset.get(key) for key in found.keys]
            predictions = [predictor.predict_trial(trial) for trial in trials]
            yes = [getattr(p, f"p_{relation}") > 0.5 for p in predictions]
            voted = int(2 * sum(yes) > len(yes))  # ties -> no
            correct.append(voted == found.label(relation))
        recorded = summary.relations[relation]
        assert recorded.kept.best_epoch is not None
        assert 0 <= recorded.kept.best_epoch < 3
        # temperature scaling never changes a prediction, only its confidence
        assert np.mean(correct) == pytest.approx(recorded.kept.dev_accuracy)
        calibration = recorded.calibration
        assert calibration.ece_test_after is not None and calibration.ece_test_before is not None
        assert calibration.abstention_test is not None
        assert calibration.temperature > 0
        if calibration.fitted_on is None:  # not scaled: no temperature is applied
            assert relation not in summary.temperature and calibration.temperature == 1.0
        else:
            assert summary.temperature[relation] == calibration.temperature
        assert 0 <= calibration.ece_test_after <= 1 and 0 <= calibration.ece_test_before <= 1
        coverage = [row.coverage for row in calibration.abstention_test]
        assert coverage[0] == 1.0 and coverage == sorted(coverage, reverse=True)
        # Scaled only where a temperature fitted on dev (not at its clamp); the note says why not.
        assert calibration.fitted_on == "dev trials" or calibration.note
        fitted = all(summary.relations[r].calibration.fitted_on is not None for r in RELATIONS)
        assert predictions[0].calibrated is fitted
        stats = predictor.abstention_stats(0.72)[relation]
        assert stats is not None and stats.threshold == 0.7
    certain = predictions[0]
    assert certain.decision("on", 0.5) in ("yes", "no")
    assert certain.decision("on", 1.0) == "abstain"
    # the object-data prior saved beside: no scan, its own dev accuracy reproduced
    prior = summary.prior
    assert prior.row == "L+V pre"
    for relation in RELATIONS:
        matched, _ = match_robot_pairs(dataset, load_robot_pairs(ycb_root), relation)
        dev = [found.pair for found in matched["dev"]]
        answers = predictor.predict_prior_many([p.grasped for p in dev], [p.target for p in dev])
        assert all(not a.scan_used for a in answers)
        correct = [
            int(getattr(a, f"p_{relation}") > 0.5) == p.label(relation)
            for a, p in zip(answers, dev, strict=True)
        ]
        assert np.mean(correct) == pytest.approx(prior.relations[relation].kept.dev_accuracy)


def test_labels_from_trials_replace_the_robots(tmp_path: Path, ycb_root: Path) -> None:
    """--labels trials: a pair is yes when most of its trials say yes; a tie is no."""
    from inon.experiments.tables.egocentric import relabel_from_trials

    robot_pairs = load_robot_pairs(ycb_root)
    inside = next(p for p in robot_pairs.get("dev", "in") if p.label_in == 0)
    beside = next(
        p for p in robot_pairs.get("dev", "on") if p.label_on == 1 and p.target != inside.target
    )
    dataset = TrialDataset.create(tmp_path / "sim", resolution="pooled")
    flipped = RobotPair(inside.grasped, inside.target, "dev", 1, 1, "y", "y")
    mixed = [RobotPair(beside.grasped, beside.target, "dev", 0, on, "", "") for on in (1, 0)]
    dataset.add_many(
        [synthetic_trial(flipped, t, seed=t) for t in range(3)]
        + [synthetic_trial(pair, t, seed=10 + t) for t, pair in enumerate(mixed)]
    )
    relabelled = {(p.grasped, p.target): p for p in relabel_from_trials(dataset, robot_pairs).pairs}
    assert relabelled[(inside.grasped, inside.target)].label_in == 1  # all three trials: IN
    assert relabelled[(beside.grasped, beside.target)].label_on == 0  # one of two: a tie, no
    untouched = next(p for p in robot_pairs.pairs if p.fold == "test")
    assert relabelled[(untouched.grasped, untouched.target)] == untouched


def test_labels_from_trials_label_each_trial_and_pairs_by_their_majority(
    tmp_path: Path, ycb_root: Path, ctx: ExperimentContext
) -> None:
    """--labels trials: every trial is an example with its own label, and a pair's truth is
    the majority of its trials' (as its prediction is the majority vote): two ON trials and
    one not make an ON pair, which the paper's all-trials rule would call no."""
    robot_pairs = load_robot_pairs(ycb_root)
    beside = next(p for p in robot_pairs.get("dev", "on") if p.label_on == 1)
    others = [robot_pairs.get(fold, "on")[0] for fold in ("train", "test")]
    outcomes = (1, 0, 1)
    dataset = TrialDataset.create(tmp_path / "sim", resolution="pooled")
    dataset.add_many(
        [
            synthetic_trial(RobotPair(beside.grasped, beside.target, "dev", 0, on, "", ""), t, t)
            for t, on in enumerate(outcomes)
        ]
        + [synthetic_trial(pair, 0, seed=7 + i) for i, pair in enumerate(others)]
    )
    _, prepared = labelled_examples(dataset.path, ctx, "trials", ("on",))
    dev = prepared.examples["on"]["dev"]
    assert dev.labels.tolist() == list(outcomes)
    assert dev.groups.tolist() == [0, 0, 0]
    assert dev.group_labels().tolist() == [1]
    assert prepared.pairs["on"]["dev"] == [(beside.grasped, beside.target, 1)]
    _, robot = labelled_examples(dataset.path, ctx, "robot", ("on",))
    assert robot.examples["on"]["dev"].labels.tolist() == [beside.label_on] * 3


def test_attention_model_serves_predict_as_it_was_evaluated(
    dataset_path: Path, ycb_root: Path, ctx: ExperimentContext, tmp_path: Path
) -> None:
    summary = train_predictor(
        dataset_path,
        tmp_path / "att",
        ctx=ctx,
        row_label="Ego att",
        config=TrainConfig(seeds=(1,), epochs=3),
        seed=1,
    )
    assert summary.row == "Ego att"
    predictor = Predictor.load(tmp_path / "att", root=ycb_root)
    assert predictor.saved.config.detector == "attention"
    # M_att reads no object data; the embeddings are kept for the object-data prior beside it
    assert predictor.prior is not None and predictor.embeddings is not None
    dataset = TrialDataset.open(dataset_path)
    matched, _ = match_robot_pairs(dataset, load_robot_pairs(ycb_root), "in")
    correct = []
    for found in matched["dev"]:
        yes = [_p_in(predictor.predict_trial(dataset.get(key))) > 0.5 for key in found.keys]
        correct.append(int(2 * sum(yes) > len(yes)) == found.label("in"))
    assert np.mean(correct) == pytest.approx(summary.relations["in"].kept.dev_accuracy)


def test_rows_with_geometry_train_on_the_trials_and_log_train_accuracy(
    dataset_path: Path, ctx: ExperimentContext, pretrained_dir: Path
) -> None:
    """M_ego+obj with G (not in the default tables), from scratch and from the All Pairs
    L+V+G layers; with train_accuracy the egocentric rows record the paper's footnote."""
    from inon.experiments.engine.spec import EGO_GEOMETRY_ROWS

    result = run_egocentric_experiment(
        dataset_path,
        ctx=ctx,
        config=TrainConfig(seeds=(1,), epochs=1),
        pretrained_dir=pretrained_dir,
        rows=EGO_GEOMETRY_ROWS,
        relations=("in",),
        train_accuracy=True,
    )
    trained = [r for r in result.records if r.row not in ("MC", "Random")]
    assert sorted({r.row for r in trained}) == ["Ego+L+V+G", "Ego+L+V+G pre"]
    for record in trained:
        train = record.details["train_accuracy"]["at_dev_epoch"]
        assert 0 <= train["mean"] <= 1 and len(train["per_seed"]) == 1
    plain = run_egocentric_experiment(
        dataset_path,
        ctx=ctx,
        config=TrainConfig(seeds=(1,), epochs=1),
        rows=[r for r in EGO_TABLE_ROWS if r.label == "Ego+L+V"],
        relations=("in",),
    )
    assert all("train_accuracy" not in r.details for r in plain.records)


def test_an_augmented_config_trains_the_ego_rows_on_augmented_scans(
    dataset_path: Path, ctx: ExperimentContext, pretrained_dir: Path
) -> None:
    """The same seeds with and without augmentation: the meta names it, the curves differ."""
    from dataclasses import replace

    from inon.train.augment import Augmentation

    ego = tuple(r for r in TABLE_II_ROWS if r.label == "Ego")
    plain = TrainConfig(seeds=(1,), epochs=2)
    runs = {
        name: run_egocentric_experiment(
            dataset_path,
            ctx=ctx,
            config=config,
            pretrained_dir=pretrained_dir,
            rows=ego,
            relations=["in"],
        )
        for name, config in (
            ("plain", plain),
            ("augmented", replace(plain, augmentation=Augmentation(flip=True, shift=2))),
        )
    }
    assert "augmentation" not in runs["plain"].meta["train_config"]
    assert runs["augmented"].meta["train_config"]["augmentation"] == "flip, shift 2"
    curves = {
        name: [r.details.get("curves") for r in run.records if r.row == "Ego"]
        for name, run in runs.items()
    }
    assert curves["plain"][0] is not None and curves["plain"] != curves["augmented"]
