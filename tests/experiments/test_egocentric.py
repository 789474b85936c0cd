"""The Robot Pairs experiment on a small synthetic trial dataset (2 seeds, 2 epochs)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch

from inon.data import RobotPair, load_objects, load_robot_pairs
from inon.experiments.egocentric import (
    TABLE_A2,
    TABLE_I,
    ExperimentError,
    match_robot_pairs,
    paper_numbers,
    prepare_relations,
    render_markdown,
    run_egocentric_experiment,
)
from inon.features.objects import ObjectEmbeddings, encode_objects
from inon.trials import Trial, TrialDataset

PAIRS_PER_FOLD = {"train": 6, "dev": 3, "test": 3}
TRIALS_PER_PAIR = 2


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread() -> Iterator[None]:
    # These models are tiny: a second intra-op thread gains little, and on a busy machine its
    # spin-waiting makes training many times slower.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def ycb_root() -> Path:
    return Path(__file__).resolve().parents[3] / "shared" / "ycblanguage"


@pytest.fixture(scope="module")
def embeddings(ycb_root: Path) -> ObjectEmbeddings:
    return encode_objects(load_objects(ycb_root))


def synthetic_trial(pair: RobotPair, trial: int, seed: int) -> Trial:
    """A pooled trial whose depth change shows the outcome: the grasped object raises the
    target's top when ON, lands lower inside it when IN, and beside it otherwise."""
    rng = np.random.default_rng(seed)
    pre_rgb = rng.integers(90, 110, size=(48, 64, 3), dtype=np.uint8)
    post_rgb = pre_rgb.copy()
    pre_depth = np.full((48, 64), 0.60, np.float32) + rng.normal(0, 0.002, (48, 64)).astype(
        np.float32)
    post_depth = pre_depth.copy()
    if pair.label_in:
        post_depth[20:28, 28:36] -= 0.02
        post_rgb[20:28, 28:36] = (200, 40, 40)
    elif pair.label_on:
        post_depth[16:30, 24:40] -= 0.06
        post_rgb[16:30, 24:40] = (40, 40, 200)
    else:
        post_depth[5:12, 50:60] -= 0.04
        post_rgb[5:12, 50:60] = (40, 200, 40)
    post_depth[0, :] = np.nan  # a row without returns
    return Trial(grasped=pair.grasped, target=pair.target, trial=trial, pre_rgb=pre_rgb,
                 post_rgb=post_rgb, pre_depth=pre_depth, post_depth=post_depth,
                 intrinsics=None, label_in=pair.label_in, label_on=pair.label_on,
                 source=f"test:seed={seed}")


def _chosen_pairs(ycb_root: Path) -> list[RobotPair]:
    robot_pairs = load_robot_pairs(ycb_root)
    chosen: list[RobotPair] = []
    for fold, count in PAIRS_PER_FOLD.items():
        # Both yes and no outcomes for IN (container targets) and a few ON-only pairs.
        inside = robot_pairs.get(fold, "in")
        yes = [p for p in inside if p.label_in == 1][: count // 2 + 1]
        no = [p for p in inside if p.label_in == 0][: count // 2 + 1]
        on_only = [p for p in robot_pairs.get(fold, "on") if p.label_in is None][:2]
        chosen += yes + no + on_only
    return chosen


@pytest.fixture(scope="module")
def dataset_path(tmp_path_factory: pytest.TempPathFactory, ycb_root: Path) -> Path:
    path = tmp_path_factory.mktemp("trials") / "robot"
    dataset = TrialDataset.create(path, resolution="pooled")
    trials = [synthetic_trial(pair, trial, seed=100 * index + trial)
              for index, pair in enumerate(_chosen_pairs(ycb_root))
              for trial in range(TRIALS_PER_PAIR)]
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
    for fold in ("train", "dev", "test"):
        on_only = sum(1 for p in chosen if p.fold == fold and p.label_in is None)
        assert len(on_matched[fold]) == len(matched[fold]) + on_only
    assert any(p.label_in is None for p in chosen)  # some ON-only pairs are in the dataset


def test_examples_are_one_per_trial_with_the_robot_pair_label(
    dataset_path: Path, ycb_root: Path, embeddings: ObjectEmbeddings
) -> None:
    prepared = prepare_relations(TrialDataset.open(dataset_path), load_robot_pairs(ycb_root),
                                 embeddings)
    train = prepared["on"].examples["train"]
    matched, _ = match_robot_pairs(TrialDataset.open(dataset_path),
                                   load_robot_pairs(ycb_root), "on")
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


def test_rows_zero_the_ablated_inputs() -> None:
    by_label = {row.label: row for row in TABLE_A2}
    assert by_label["L"].zeroed == ("color", "depth", "vision_delta")
    assert by_label["Ego+V pre"].zeroed == ("language_delta",)
    assert by_label["Ego+L+V"].zeroed == ()
    assert TABLE_I[0].zeroed == () and not TABLE_I[0].object_data
    assert len(TABLE_A2) == 12 and {r.label for r in TABLE_I} <= {r.label for r in TABLE_A2} | {
        "Ego"}


def test_experiment_runs_both_tables_and_reports_coverage_baselines_and_paper(
    dataset_path: Path, ycb_root: Path, embeddings: ObjectEmbeddings
) -> None:
    progress: list[tuple[int, int, str]] = []
    result = run_egocentric_experiment(
        dataset_path, root=ycb_root, embeddings=embeddings, seeds=[1, 2], epochs=2,
        pretrain_epochs=1,
        on_progress=lambda done, total, what: progress.append((done, total, what)),
    )
    json.dumps(result)  # JSON-able
    results = result["results"]
    assert len(results) == (len(TABLE_I) + len(TABLE_A2)) * 2 * 2  # rows x relations x folds
    for entry in results:
        assert 0.0 <= entry["paper"]["mean"] <= 1.0
        assert len(entry["per_seed_paper"]) == 2
        assert (entry["honest"] is None) == (entry["fold"] == "dev")
        reported = paper_numbers()["robotpairs"][entry["fold"]][entry["label"]][entry["relation"]]
        assert entry["paper_reported"] == {"mean": reported[0], "std": reported[1]}
    # The paper protocol's best-over-epochs is never below the honest pick on test.
    for entry in results:
        if entry["honest"] is not None:
            assert entry["paper"]["mean"] >= entry["honest"]["mean"] - 1e-9
    # Table I's Ego+L+V and Table A2's are one run, reported twice.
    same = [e for e in results if e["label"] == "Ego+L+V" and e["relation"] == "in"
            and e["fold"] == "test"]
    assert len(same) == 2 and same[0]["paper"] == same[1]["paper"]
    assert progress[-1][0] == progress[-1][1] == 13 * 2 * 2  # distinct rows x relations x epochs

    # Majority class by hand: the train pairs' majority label scored on the dev pairs.
    robot_pairs = load_robot_pairs(ycb_root)
    matched, _ = match_robot_pairs(TrialDataset.open(dataset_path), robot_pairs, "in")
    train_labels = [m.pair.label_in for m in matched["train"]]
    majority = int(2 * sum(train_labels) > len(train_labels))  # type: ignore[arg-type]
    dev_labels = [m.pair.label_in for m in matched["dev"]]
    expected = np.mean([label == majority for label in dev_labels])
    mc = [b for b in result["baselines"] if b["label"] == "MC" and b["relation"] == "in"
          and b["fold"] == "dev"]
    assert mc[0]["paper"]["mean"] == pytest.approx(expected, abs=1e-4)

    coverage = {(c["relation"], c["fold"]): c for c in result["coverage"]}
    assert coverage[("in", "test")]["found"] == len(matched["test"])
    assert coverage[("in", "test")]["missing"]
    assert result["trials_used"] == result["dataset_trials"] - 1  # the stray pair's trial

    markdown = render_markdown(result)
    assert "## Table I" in markdown and "## Table A2" in markdown
    assert "| test | Ego+L+V pre |" in markdown and "| dev | MC |" in markdown
    assert "0.77 ± 0.05" in markdown  # the paper's Ego IN test number beside ours


def test_same_seeds_give_the_same_results(
    dataset_path: Path, ycb_root: Path, embeddings: ObjectEmbeddings
) -> None:
    runs = [run_egocentric_experiment(dataset_path, root=ycb_root, embeddings=embeddings,
                                      seeds=[3], epochs=1, pretrain_epochs=1, tables=["I"],
                                      relations=["in"])
            for _ in range(2)]
    assert runs[0]["results"] == runs[1]["results"]


def test_a_fold_without_trials_is_a_clear_error(tmp_path: Path, ycb_root: Path,
                                                embeddings: ObjectEmbeddings) -> None:
    dataset = TrialDataset.create(tmp_path / "train-only", resolution="pooled")
    pairs = [p for p in _chosen_pairs(ycb_root) if p.fold == "train"]
    dataset.add_many(synthetic_trial(p, 0, seed=i) for i, p in enumerate(pairs))
    with pytest.raises(ExperimentError, match="no trial of any dev Robot Pair"):
        run_egocentric_experiment(tmp_path / "train-only", root=ycb_root,
                                  embeddings=embeddings, seeds=[1], epochs=1, tables=["I"])
