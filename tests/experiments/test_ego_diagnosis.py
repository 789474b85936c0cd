"""The diagnosis of an egocentric row: data sizes, augmentation, the choice made on dev."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import torch
from typer.testing import CliRunner

from inon.cli import app
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import prepare
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.studies.ego_diagnosis import (
    EgoDiagnosis,
    first_trials,
    render_markdown,
    run_ego_diagnosis,
)
from inon.records import records_from_json
from inon.train.augment import Augmentation
from inon.train.loop import Examples


def test_first_trials_keeps_the_first_n_of_every_pair() -> None:
    groups = torch.tensor([0, 0, 0, 1, 1, 2])
    examples = Examples(
        {"x": torch.arange(6.0)[:, None]}, torch.zeros(6, dtype=torch.int64), groups
    )
    two = first_trials(examples, 2)
    assert two.inputs["x"][:, 0].tolist() == [0.0, 1.0, 3.0, 4.0, 5.0]
    assert two.groups.tolist() == [0, 0, 1, 1, 2]
    with pytest.raises(ExperimentError, match="at least 1"):
        first_trials(examples, 0)


def _diagnosis(small_trials: Path, ycb_root: Path, **options: object) -> EgoDiagnosis:
    """IN on the robot's labels, seeds 1 and 2 of 2 epochs, at 1 and 2 trials per pair (unless
    `options` say otherwise)."""
    settings: dict = dict(
        ctx=prepare(ycb_root),
        config=TrainConfig(seeds=(1, 2), epochs=2),
        labels="robot",
        relations=("in",),
        sizes=(1, 2),
    )
    return run_ego_diagnosis(small_trials, **(settings | options))


def test_diagnosis_chooses_on_dev_and_reports_train_curves(
    small_trials: Path, ycb_root: Path, tmp_path: Path
) -> None:
    result = _diagnosis(small_trials, ycb_root, augmentations=(Augmentation(flip=True, shift=1),))
    json.dumps(result.to_json())
    found = result.relations["in"]
    settings = found.settings
    assert [(s.trials_per_pair, s.augmentation) for s in settings] == [
        (1, "none"),
        (2, "none"),
        (2, "flip, shift 1"),
    ]
    assert settings[0].train_trials < settings[1].train_trials
    assert found.chosen == max(range(3), key=lambda i: settings[i].dev)
    for setting in settings:
        assert len(setting.curves["train"]) == 2 and len(setting.curves["train"][0]) == 2
        assert 0.0 <= setting.train_final <= 1.0
    assert "majority class" in render_markdown(result)


def test_cli_refuses_bad_sizes(small_trials: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["experiment", "ego-diagnosis", "--trials", str(small_trials), "--sizes", "a,b"]
    )
    assert result.exit_code == 2 and "comma-separated integers" in result.output


def test_augmentations_at_a_chosen_size_and_train_scored_on_fixed_trials(
    small_trials: Path, ycb_root: Path
) -> None:
    result = _diagnosis(
        small_trials,
        ycb_root,
        config=TrainConfig(seeds=(1,), epochs=1),
        augmentations=(Augmentation(shift=1),),
        augment_size=1,
        train_eval_trials=1,
    )
    settings = result.relations["in"].settings
    assert [(s.trials_per_pair, s.augmentation) for s in settings] == [
        (1, "none"),
        (2, "none"),
        (1, "shift 1"),
    ]
    assert settings[2].train_trials == settings[0].train_trials
    assert result.train_eval_trials == 1
    with pytest.raises(ExperimentError, match="not one of the sizes"):
        run_ego_diagnosis(small_trials, ctx=prepare(ycb_root), sizes=(1, 2), augment_size=3)


def test_a_size_beyond_the_trials_of_a_train_pair_is_an_error(
    small_trials: Path, ycb_root: Path
) -> None:
    # small_trials holds two trials of every pair: three per pair cannot be trained on.
    with pytest.raises(ExperimentError, match="3 trials per train pair asked.*only 2"):
        _diagnosis(small_trials, ycb_root, config=TrainConfig(seeds=(1,), epochs=1), sizes=(1, 3))


def test_cli_refuses_an_unknown_relation(small_trials: Path) -> None:
    result = CliRunner().invoke(
        app,
        ["experiment", "ego-diagnosis", "--trials", str(small_trials), "--relation", "under"],
    )
    assert result.exit_code == 2 and "--relation must be" in result.output


def test_robotpairs_refuses_a_bad_or_misplaced_augmentation(small_trials: Path) -> None:
    bad = CliRunner().invoke(
        app,
        ["experiment", "robotpairs", "--trials", str(small_trials), "--augment", "rotate"],
    )
    assert bad.exit_code == 2 and "cannot read 'rotate'" in bad.output
    misplaced = CliRunner().invoke(
        app, ["experiment", "robotpairs", "--no-ego", "--augment", "flip"]
    )
    assert misplaced.exit_code == 2 and "--augment needs --trials" in misplaced.output


def _diagnose(
    small_trials: Path, ycb_root: Path, parts: Path | None, **options: object
) -> EgoDiagnosis:
    """A diagnosis without augmentation, its finished settings kept in `parts`."""
    return _diagnosis(small_trials, ycb_root, augmentations=(), parts=parts, **options)


def test_each_finished_setting_is_kept_and_a_rerun_reads_it(
    small_trials: Path, ycb_root: Path, tmp_path: Path
) -> None:
    parts = tmp_path / "parts"
    first = _diagnose(small_trials, ycb_root, parts)
    files = sorted(parts.glob("*.json"))
    assert [f.name.split("-seeds-")[0] for f in files] == ["in-1-none", "in-2-none"]
    assert first == _diagnose(small_trials, ycb_root, parts)
    # The rerun read the kept parts (not trained again): a value written into one shows.
    kept = json.loads(files[1].read_text())
    for seed in kept["record"]:
        seed["accuracy"]["dev"] = [1.0, 1.0]
    files[1].write_text(json.dumps(kept))
    assert _diagnose(small_trials, ycb_root, parts).relations["in"].settings[1].dev == 1.0
    # Other training settings never reuse a part: they get their own.
    _diagnose(small_trials, ycb_root, parts, config=TrainConfig(seeds=(1, 2), epochs=1))
    assert len(list(parts.glob("*.json"))) == 4
    files[0].write_text("{not json")
    with pytest.raises(ExperimentError, match="cannot be read"):
        _diagnose(small_trials, ycb_root, parts)


def test_an_interrupted_diagnosis_resumes_and_runs_of_seeds_are_units(
    small_trials: Path, ycb_root: Path, tmp_path: Path
) -> None:
    parts = tmp_path / "parts"

    def stop(step: str) -> None:
        raise KeyboardInterrupt(step)

    with pytest.raises(KeyboardInterrupt):
        _diagnose(small_trials, ycb_root, parts, seeds_per_run=1, on_step=stop)
    # Both seeds of the first setting were kept before the interruption, nothing of the second.
    assert sorted(f.name.split("-")[4] for f in parts.glob("*.json")) == ["1", "2"]
    before = {f: f.stat().st_mtime_ns for f in parts.glob("*.json")}
    resumed = _diagnose(small_trials, ycb_root, parts, seeds_per_run=1)
    assert all(f.stat().st_mtime_ns == t for f, t in before.items())
    assert len(list(parts.glob("*.json"))) == 4
    assert resumed.seeds_per_run == ((1,), (2,))
    # A third seed adds one run per setting; the first two seeds' runs are read back.
    three = _diagnose(
        small_trials,
        ycb_root,
        parts,
        config=TrainConfig(seeds=(1, 2, 3), epochs=2),
        seeds_per_run=1,
    )
    assert len(list(parts.glob("*.json"))) == 6
    for kept, more in zip(
        resumed.relations["in"].settings, three.relations["in"].settings, strict=True
    ):
        assert more.curves["dev"][:2] == kept.curves["dev"]
    # Without a parts folder nothing is kept.
    assert _diagnose(small_trials, ycb_root, None).relations == resumed.relations
    assert len(list(parts.glob("*.json"))) == 6


def _robotpairs_ego(
    small_trials: Path, ycb_root: Path, out: Path, *options: str
) -> tuple[dict[str, Any], str]:
    arguments = ["experiment", "robotpairs", "--trials", str(small_trials), "--row", "Ego"]
    arguments += ["--seeds", "1", "--epochs", "2", "--workers", "1", "--root", str(ycb_root)]
    result = CliRunner().invoke(app, [*arguments, "--out", str(out), *options])
    assert result.exit_code == 0, result.output
    return json.loads((out / "robotpairs_ego.json").read_text()), result.output


def test_robotpairs_balances_the_classes_only_when_asked(
    small_trials: Path,
    ycb_root: Path,
    cli_cache: Path,
    tmp_path: Path,
) -> None:
    paper, _ = _robotpairs_ego(small_trials, ycb_root, tmp_path / "paper")
    balanced, _ = _robotpairs_ego(small_trials, ycb_root, tmp_path / "b", "--balance-classes")
    # The paper's training keeps its keys (no balance_classes named); the option is recorded.
    assert "balance_classes" not in paper["meta"]["train_config"]
    assert balanced["meta"]["train_config"]["balance_classes"] is True
    # small_trials' IN train trials are unbalanced, so the weighted loss trains another model.
    paper_records = records_from_json(paper["records"])
    balanced_records = records_from_json(balanced["records"])
    in_paper = [r for r in paper_records if r.relation == "in" and r.fold == "dev"]
    in_balanced = [r for r in balanced_records if r.relation == "in" and r.fold == "dev"]
    assert in_paper and in_balanced
    assert (
        in_paper[0].details["curves"]["train_loss"]
        != in_balanced[0].details["curves"]["train_loss"]
    )
    misplaced = CliRunner().invoke(
        app, ["experiment", "robotpairs", "--no-ego", "--balance-classes"]
    )
    assert misplaced.exit_code == 2 and "--balance-classes needs --trials" in misplaced.output


def test_ego_diagnosis_balances_the_classes_when_asked(
    small_trials: Path,
    ycb_root: Path,
    cli_cache: Path,
    tmp_path: Path,
) -> None:
    arguments = ["experiment", "ego-diagnosis", "--trials", str(small_trials), "--labels"]
    arguments += ["robot", "--sizes", "1", "--no-augment", "--seeds", "1", "--epochs", "1"]
    arguments += ["--relation", "in", "--root", str(ycb_root)]
    found = []
    for name, options in (("paper", []), ("balanced", ["--balance-classes"])):
        result = CliRunner().invoke(app, [*arguments, "--out", str(tmp_path / name), *options])
        assert result.exit_code == 0, result.output
        found.append(json.loads((tmp_path / name / "ego_diagnosis.json").read_text()))
    paper, balanced = found
    assert "balance_classes" not in paper["train_config"]
    assert balanced["train_config"]["balance_classes"] is True
    curves = [f["relations"]["in"]["settings"][0]["curves"] for f in found]
    assert curves[0] != curves[1]
