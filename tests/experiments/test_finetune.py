"""`inon experiment train-model --finetune-from`: the egocentric models start from a saved
detector's weights, and the before and after figures on the dataset's dev and test folds are
printed and kept in the summary; a detector of another row is refused before any training."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
import torch
from typer.testing import CliRunner

from inon.cli import app
from inon.data import load_robot_pairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import prepare
from inon.experiments.engine.models import row_model
from inon.experiments.engine.spec import WIDE_ATTENTION_ROW, attention_training
from inon.experiments.tables.egocentric import labelled_examples
from inon.experiments.training.finetune import start_from
from inon.modelfolder import shipped_model_dir
from inon.predict import Predictor
from inon.train.loop import group_accuracy
from inon.trials import TrialDataset

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _m_att_training(relation: str) -> dict[str, Any]:
    return dict(attention_training(relation))


def test_every_seed_starts_from_the_saved_weights(ycb_root: Path) -> None:
    start = start_from("shipped")
    assert start.source == "shipped" and start.folder.name.startswith("shipped-")
    ctx = prepare(ycb_root)
    spec = row_model(WIDE_ATTENTION_ROW, "in", ctx.embeddings, TrainConfig(), egocentric=True)
    start.check(WIDE_ATTENTION_ROW, spec, ctx.embeddings)
    saved = start.models["in"].state_dict()
    fresh = spec.build(3).state_dict()
    for seed in (1, 2):
        built = start.spec_for(spec, "in").build(seed).state_dict()
        assert built.keys() == saved.keys()
        assert all(torch.equal(built[k], saved[k]) for k in saved)
    assert not all(torch.equal(fresh[k], saved[k]) for k in saved)  # random init differs


def test_finetune_records_before_and_after_on_the_datasets_folds(
    small_trials: Path, ycb_root: Path, cli_cache: Path, tmp_path: Path
) -> None:
    model = tmp_path / "tuned"
    arguments = ["experiment", "train-model", "--trials", str(small_trials), "--model"]
    arguments += [str(model), "--epochs", "2", "--root", str(ycb_root)]
    result = CliRunner().invoke(app, [*arguments, "--finetune-from", "shipped"])
    assert result.exit_code == 0, result.output
    # No --row: a fine-tune trains the row of the model it starts from.
    assert json.loads((model / "model.json").read_text())["row"] == WIDE_ATTENTION_ROW.label
    summary = json.loads((model / "training_summary.json").read_text())
    # The settings recorded per relation are those its model trained with (M_att's own batch
    # and rate over the shared train_config, its ON's balanced classes).
    for name in ("in", "on"):
        shared = TrainConfig(seeds=(1,), epochs=2)
        assert summary["training"][name] == replace(shared, **_m_att_training(name)).as_dict()
    assert summary["training"]["in"]["batch_size"] != summary["train_config"]["batch_size"]
    assert summary["training"]["on"]["balance_classes"] is True
    record = summary["finetune"]
    assert record["from"] == "shipped" and record["model"].startswith("shipped-")
    manifest = json.loads((shipped_model_dir() / "model.json").read_text())
    assert record["model_id"] == manifest["id"]
    assert json.loads(result.stdout)["finetune"]["before"] == record["before"]
    # Before: the shipped detector as `inon predict` answers, on the dataset's dev pairs.
    predictor = Predictor.load(root=ycb_root)
    dataset = TrialDataset.open(small_trials)
    ctx = prepare(ycb_root)
    _, prepared = labelled_examples(small_trials, ctx, "robot", ("in", "on"))
    for relation in ("in", "on"):
        dev = prepared.examples[relation]["dev"]
        expected = group_accuracy(predictor.saved.models[relation], dev)
        assert record["before"][relation]["dev"] == pytest.approx(expected)
        after = record["after"][relation]
        kept = summary["relations"][relation]
        assert (after["dev"], after["test"]) == (kept["dev_accuracy"], kept["test_accuracy"])
        for fold in ("dev", "test"):
            majority = record["majority_class"][relation][fold]
            assert majority["answer"] in ("yes", "no") and 0.5 <= majority["accuracy"] <= 1
    assert len(dataset) > 0
    assert "before" in result.stderr and "after" in result.stderr
    card = json.loads((model / "model.json").read_text())
    assert "--finetune-from shipped" in card["provenance"]["command"]
    # A fine-tuned folder is itself a MODEL to fine-tune from.
    again = CliRunner().invoke(
        app,
        [*arguments[:5], str(tmp_path / "again"), *arguments[6:], "--finetune-from", str(model)],
    )
    assert again.exit_code == 0, again.output
    second = json.loads((tmp_path / "again" / "training_summary.json").read_text())
    assert second["finetune"]["from"] == str(model)
    assert second["finetune"]["before"]["in"]["test"] == pytest.approx(
        summary["relations"]["in"]["test_accuracy"]
    )


def test_a_model_of_another_row_is_refused_in_one_line_naming_it(
    small_trials: Path, ycb_root: Path, cli_cache: Path, tmp_path: Path
) -> None:
    result = CliRunner().invoke(
        app,
        ["experiment", "train-model", "--trials", str(small_trials), "--model"]
        + [str(tmp_path / "m"), "--row", "Ego", "--root", str(ycb_root)]
        + ["--finetune-from", "shipped"],
    )
    assert result.exit_code == 1
    assert result.output.count("\n") <= 3
    assert str(shipped_model_dir()) in result.output and "'Ego att wide'" in result.output
    assert not (tmp_path / "m").exists()
    missing = CliRunner().invoke(
        app,
        ["experiment", "train-model", "--trials", str(small_trials), "--model"]
        + [str(tmp_path / "m"), "--finetune-from", str(tmp_path / "nothing")],
    )
    assert missing.exit_code == 1 and str(tmp_path / "nothing") in missing.output
    assert load_robot_pairs(ycb_root) is not None
