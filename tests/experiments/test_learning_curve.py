"""The sim-to-real learning curve: pretrain M_ego on one trial set, fine-tune on n pairs of
another, beside training from scratch; and its report section."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TypedDict

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from curvecases import dataset_curve
from inon.choices import Relation
from inon.cli import app
from inon.data import load_all_pairs, load_robot_pairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.studies.learning_curve import (
    first_pairs,
    read_learning_curve,
    run_learning_curve,
)
from inon.experiments.studies.learning_curve_records import LearningCurve
from inon.experiments.tables.egocentric.joint import joined, pairs_of_dataset
from inon.features import ObjectEmbeddings
from inon.objects import ObjectTable
from inon.report import build_report
from inon.report.errors import ReportError
from inon.train.loop import Examples
from inon.trials import Trial, TrialDataset
from trialcases import make_trial


class _CurveSettings(TypedDict):
    """The `run_learning_curve` options a test passes to several curves alike."""

    ctx: ExperimentContext
    config: TrainConfig
    sizes: tuple[int, ...]
    relations: tuple[Relation, ...]


@pytest.fixture(scope="module")
def ctx(objects: ObjectTable, embeddings: ObjectEmbeddings, ycb_root: Path) -> ExperimentContext:
    return ExperimentContext(
        objects, load_all_pairs(ycb_root), load_robot_pairs(ycb_root), embeddings, "digest"
    )


@pytest.fixture(scope="module")
def every_pair_curve(small_trials: Path, ctx: ExperimentContext) -> LearningCurve:
    """The curve pretrained on every pair of the small set (two tests read it)."""
    return dataset_curve(small_trials, small_trials, ctx)


def test_first_pairs_keeps_whole_pairs_in_order() -> None:
    groups = torch.tensor([0, 0, 1, 1, 2, 2, 3])
    examples = Examples({"x": torch.arange(7.0)[:, None]}, torch.zeros(7, dtype=torch.long), groups)
    subset = first_pairs(examples, 2, order=torch.tensor([3, 1, 0, 2]).numpy())
    assert subset.groups.tolist() == [1, 1, 3]
    assert subset.inputs["x"].flatten().tolist() == [2.0, 3.0, 6.0]


def test_learning_curve_points_and_report(
    small_trials: Path, ctx: ExperimentContext, tmp_path: Path
) -> None:
    result = run_learning_curve(
        small_trials,
        small_trials,
        ctx=ctx,
        config=TrainConfig(seeds=(1, 2), epochs=2),
        sizes=(2, 4, 100),
        relations=("in",),
    )
    points = result.points
    assert [p.pairs for p in points] == [2, 4, 6]  # 100 is capped at the 6 train pairs
    for point in points:
        for key in ("scratch", "pretrained"):
            figures = point.of(key)
            assert figures is not None, key
            assert 0.0 <= figures.mean <= 1.0 and len(figures.per_seed) == 2
    out = tmp_path / "results"
    out.mkdir()
    (out / "learning_curve.json").write_text(json.dumps(result.to_json()))
    assert read_learning_curve(out / "learning_curve.json") == result  # checked as it is read
    md_path, html_path = build_report(out)
    assert "Sim-to-real learning curve" in md_path.read_text()
    assert "learning-curve.png" in md_path.read_text()
    # A point that does not check is an error naming the file, in the report and the reader.
    broken = json.loads(json.dumps(result.to_json()))
    del broken["points"][1]["pretrained"]
    (out / "learning_curve.json").write_text(json.dumps(broken))
    with pytest.raises(ReportError, match="learning_curve.json: point 1 has no 'pretrained'"):
        build_report(out)
    with pytest.raises(ExperimentError, match="learning_curve.json: point 1 has no"):
        read_learning_curve(out / "learning_curve.json")
    with pytest.raises(Exception, match="sizes"):
        run_learning_curve(small_trials, small_trials, ctx=ctx, sizes=(0,))


def test_learning_curve_cli_rejects_bad_sizes(small_trials: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app,
        [
            "experiment",
            "learning-curve",
            "--pretrain",
            str(small_trials),
            "--finetune",
            str(small_trials),
            "--sizes",
            "ten",
            "--out",
            str(tmp_path),
        ],
    )
    assert result.exit_code == 2 and "comma-separated integers" in result.output


def _trial(grasped: str, target: str, number: int, label_in: int, label_on: int) -> Trial:
    rng = np.random.default_rng(number)
    rgb = rng.integers(0, 255, size=(48, 64, 3), dtype=np.uint8)
    depth = np.full((48, 64), 0.5, np.float32)
    scans = (rgb, rgb, depth, depth)
    return make_trial(
        grasped,
        target,
        number,
        scans=scans,
        label_in=label_in,
        label_on=label_on,
        intrinsics=None,
        source="t",
    )


def test_pairs_of_dataset_takes_every_pair_with_its_trials_labels_and_fold(
    objects: ObjectTable, tmp_path: Path
) -> None:
    train = [info for info in objects if info.fold == "train"]
    container = next(info.name for info in train if info.is_container)
    plain = next(info.name for info in train if not info.is_container)
    other = next(info.name for info in objects if info.fold == "test")
    dataset = TrialDataset.create(tmp_path / "ds", "pooled")
    dataset.add_many(
        [
            _trial(plain, container, 0, 1, 1),
            _trial(plain, container, 1, 1, 0),  # mixed ON: rounds to no, as the paper's
            _trial(container, plain, 0, 0, 1),  # not a container target: ON only
            _trial(plain, other, 0, 1, 1),  # across folds: left out
        ]
    )
    pairs = {(p.grasped, p.target): p for p in pairs_of_dataset(dataset, objects).pairs}
    assert set(pairs) == {(plain, container), (container, plain)}
    assert (pairs[(plain, container)].label_in, pairs[(plain, container)].label_on) == (1, 0)
    assert (pairs[(container, plain)].label_in, pairs[(container, plain)].label_on) == (None, 1)
    assert {p.fold for p in pairs.values()} == {"train"}


def test_learning_curve_can_pretrain_on_every_pair_of_a_set(
    small_trials: Path, ctx: ExperimentContext, every_pair_curve: LearningCurve
) -> None:
    pretrain = every_pair_curve.meta["pretrain"]
    assert (pretrain["pairs"], pretrain["labels"]) == ("dataset", "trials")
    assert pretrain["train_pairs"] == {"in": 6}  # every train pair the set holds
    assert [point.pairs for point in every_pair_curve.points] == [3]
    with pytest.raises(Exception, match="pretrain pairs must be one of"):
        run_learning_curve(small_trials, small_trials, ctx=ctx, pretrain_pairs="all")


def test_a_pretraining_set_of_train_pairs_only_chooses_its_epoch_on_the_finetuning_dev_fold(
    small_trials: Path, ctx: ExperimentContext, every_pair_curve: LearningCurve, tmp_path: Path
) -> None:
    source = TrialDataset.open(small_trials)
    fold_of = {info.name: info.fold for info in ctx.objects}
    train_only = TrialDataset.create(tmp_path / "train-only", "pooled")
    train_only.add_many(
        source.get(row["key"]) for row in source.index if fold_of[row["grasped"]] == "train"
    )
    result = dataset_curve(train_only.path, small_trials, ctx)
    pretrain = result.meta["pretrain"]
    assert pretrain["train_pairs"] == {"in": 6} and pretrain["train_trials"] == {"in": 12}
    assert pretrain["epoch_chosen_on"] == {"in": "fine-tuning set's dev fold"}
    assert pretrain["train_pairs_sharing_an_object_with_finetune_dev_or_test"] == {"in": 0}
    # A set holding dev pairs chooses on its own dev fold.
    assert every_pair_curve.meta["pretrain"]["epoch_chosen_on"] == {
        "in": "pretraining set's dev fold"
    }
    # A set without a train pair is refused, naming the set.
    no_train = TrialDataset.create(tmp_path / "no-train", "pooled")
    no_train.add_many(
        source.get(row["key"]) for row in source.index if fold_of[row["grasped"]] == "dev"
    )
    with pytest.raises(Exception, match="no trial of any train Robot Pair"):
        run_learning_curve(
            no_train.path, small_trials, ctx=ctx, sizes=(3,), pretrain_pairs="dataset"
        )


def test_learning_curve_keeps_each_run_of_seeds_and_reports_dev_and_majority(
    small_trials: Path, ctx: ExperimentContext, tmp_path: Path
) -> None:
    parts = tmp_path / "parts"
    settings: dict = dict(
        ctx=ctx,
        config=TrainConfig(seeds=(1, 2), epochs=2),
        sizes=(3, 6),
        relations=("in",),
        finetune_labels="trials",
        seeds_per_run=1,
        parts=parts,
    )
    first = run_learning_curve(small_trials, small_trials, **settings)
    files = sorted(parts.glob("*.json"))
    assert [f.name.split("-")[:3] for f in files] == [["in", "seeds", "1"], ["in", "seeds", "2"]]
    assert first.meta["seeds_per_run"] == [[1], [2]]
    for point in first.points:
        for kind in ("scratch", "pretrained"):
            figures = point.of(kind)
            assert figures is not None, kind
            assert len(figures.per_seed) == len(figures.dev_per_seed) == 2
            assert all(0 <= e < 2 for e in figures.epochs)
            assert figures.dev_mean == pytest.approx(float(np.mean(figures.dev_per_seed)))
    assert len(first.meta["pretrain"]["best_epochs_and_dev"]["in"]["dev"]) == 2
    majority = first.majority_class["in"]
    assert set(majority) == {"dev", "test"} and all(0 <= v <= 1 for v in majority.values())
    # A rerun reads the kept runs (a value written into one shows) and trains nothing new.
    assert run_learning_curve(small_trials, small_trials, **settings) == first
    kept = json.loads(files[1].read_text())
    kept["record"]["points"][0]["scratch"]["test"] = [1.0]
    files[1].write_text(json.dumps(kept))
    again = run_learning_curve(small_trials, small_trials, **settings)
    assert again.points[0].scratch.per_seed[1] == 1.0
    assert len(list(parts.glob("*.json"))) == 2
    # Without parts nothing is kept, and the same seeds give the same figures.
    alone = run_learning_curve(small_trials, small_trials, **(settings | {"parts": None}))
    assert alone.points == first.points


def test_learning_curve_cli_refuses_an_unknown_relation(small_trials: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app,
        ["experiment", "learning-curve", "--pretrain", str(small_trials), "--finetune"]
        + [str(small_trials), "--relation", "under", "--out", str(tmp_path)],
    )
    assert result.exit_code == 2 and "--relation must be" in result.output


def test_joined_renumbers_the_second_sets_groups_and_refuses_other_inputs() -> None:
    first = Examples({"x": torch.zeros(3, 2)}, torch.tensor([0, 1, 1]), torch.tensor([0, 0, 4]))
    second = Examples({"x": torch.ones(2, 2)}, torch.tensor([1, 0]), torch.tensor([0, 1]))
    both = joined(first, second)
    assert both.groups.tolist() == [0, 0, 4, 5, 6]
    assert both.labels.tolist() == [0, 1, 1, 1, 0]
    assert both.inputs["x"].sum().item() == 4.0
    with pytest.raises(Exception, match="different inputs"):
        joined(first, Examples({"y": torch.ones(2, 2)}, second.labels, second.groups))


def test_a_joint_curve_trains_on_both_sets_and_scores_the_pretrained_model_alone(
    small_trials: Path, ctx: ExperimentContext
) -> None:
    result = dataset_curve(
        small_trials, small_trials, ctx, config=TrainConfig(seeds=(1, 2), epochs=1), joint=True
    )
    (point,) = result.points
    assert set(point.to_json()) == {"relation", "pairs", "scratch", "pretrained", "joint"}
    assert point.joint is not None
    assert len(point.joint.per_seed) == 2
    assert all(0 <= e < 1 for e in point.joint.epochs)
    alone = result.meta["pretrain"]["best_epochs_and_dev"]["in"]
    assert len(alone["test"]) == 2 and all(0 <= v <= 1 for v in alone["test"])


def test_learning_curve_trains_m_att_with_its_own_training_and_refuses_other_rows(
    small_trials: Path, ctx: ExperimentContext, tmp_path: Path
) -> None:
    settings: _CurveSettings = {
        "ctx": ctx,
        "config": TrainConfig(seeds=(1, 2), epochs=2),
        "sizes": (3,),
        "relations": ("in",),
    }
    parts = tmp_path / "parts"
    att = run_learning_curve(small_trials, small_trials, row="Ego att", parts=parts, **settings)
    assert att.meta["model"] == "Ego att"
    point = att.points[0]
    assert point.pairs == 3 and len(point.pretrained.per_seed) == 2
    # M_att's runs are kept under their own key: an M_ego curve in the same folder trains
    # M_ego (its result is the one without the folder), it does not read M_att's runs
    ego = run_learning_curve(small_trials, small_trials, parts=parts, **settings)
    assert ego.meta["model"] == "Ego"
    assert ego.points == run_learning_curve(small_trials, small_trials, **settings).points
    assert len(list(parts.iterdir())) >= 2
    with pytest.raises(Exception, match="a learning curve trains one of"):
        run_learning_curve(small_trials, small_trials, row="Ego+L+V", **settings)
