"""`inon experiment train-model` prints a short summary; every missing pair goes to a file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from PIL import Image
from typer.testing import CliRunner

from inon.cli import app


def test_train_model_prints_counts_and_writes_the_missing_pairs_to_a_file(
    small_trials: Path,
    ycb_root: Path,
    cli_cache: Path,
    tmp_path: Path,
) -> None:
    model = tmp_path / "model"
    arguments = ["experiment", "train-model", "--trials", str(small_trials), "--model"]
    arguments += [str(model), "--row", "Ego", "--epochs", "1", "--root", str(ycb_root)]
    result = CliRunner().invoke(app, arguments + ["--locations", "given"])
    assert result.exit_code == 0, result.output
    assert " + " not in result.stdout  # no "grasped + target" list of missing pairs
    assert len(result.stdout) < 10_000
    assert "abstention_test" not in result.stdout and "train_config" not in result.stdout
    assert result.stdout.count("\n") < 80  # the gist, not the tables
    full = json.loads((model / "training_summary.json").read_text())
    printed = json.loads(result.stdout)
    # where M_att looked in the trials is in the summary and in the card's command
    assert full["locations"] == "given"
    card = json.loads((model / "model.json").read_text())
    assert " --locations given " in card["provenance"]["command"]

    def missing(value: object) -> list[Any]:
        if isinstance(value, dict):
            found = [value["missing"]] if "missing" in value else []
            return found + [m for v in value.values() for m in missing(v)]
        if isinstance(value, list):
            return [m for v in value for m in missing(v)]
        return []

    lists, counts = missing(full), missing(printed)
    assert lists and all(isinstance(m, list) for m in lists)
    assert counts == [len(m) for m in lists] and sum(counts) > 100
    assert "training_summary.json" in result.stderr
    assert "abstention_test" in (model / "training_summary.json").read_text()  # in the file


def test_a_registered_object_without_a_word_vector_is_left_out_by_name(
    ycb_root: Path, embeddings_cache_root: Path, tmp_path: Path
) -> None:
    """Registered with --no-embed, its descriptions holding no GloVe word: training for the
    others goes on, and one line names it."""
    from inon.experiments.engine.context import prepare
    from inon.objects import ObjectRegistry

    registry = tmp_path / "registry"
    photo = tmp_path / "p.png"
    Image.new("RGB", (32, 32), (200, 30, 30)).save(photo)
    words = " ".join(f"zqxv{n}" for n in range(3000))  # a long text of no known word
    result = CliRunner().invoke(
        app,
        ["objects", "add", "gibberish", "--photo", str(photo), "--describe", words]
        + ["--no-embed", "--registry", str(registry), "--root", str(ycb_root)],
    )
    assert result.exit_code == 0, result.output
    notes: list[str] = []
    ctx = prepare(
        ycb_root,
        cache_root=embeddings_cache_root,
        registry=ObjectRegistry.open(registry),
        on_left_out=notes.append,
    )
    assert len(ctx.embeddings.names) == 90 and "gibberish" not in ctx.embeddings.names
    assert "gibberish" not in ctx.objects.names
    assert len(notes) == 1 and "'gibberish'" in notes[0] and len(notes[0]) < 600
    assert "\n" not in notes[0]


def test_train_pairs_of_one_class_are_refused_before_training(
    small_trials: Path, ycb_root: Path, cli_cache: Path, tmp_path: Path
) -> None:
    from inon.data import load_robot_pairs
    from inon.trials import TrialDataset

    robot = load_robot_pairs(ycb_root)
    yes = {(p.grasped, p.target) for p in robot.get("train", "in") if p.label_in == 1}
    source = TrialDataset.open(small_trials)
    one_class = TrialDataset.create(tmp_path / "trials", resolution="pooled")
    one_class.add_many(source[k] for k in source if tuple(k.split("#")[:2]) not in yes)
    arguments = ["experiment", "train-model", "--trials", str(tmp_path / "trials"), "--model"]
    arguments += [str(tmp_path / "model"), "--row", "Ego", "--epochs", "1", "--root", str(ycb_root)]
    result = CliRunner().invoke(app, arguments)
    assert result.exit_code == 1, result.output
    error = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(error) == 1 and "IN: the dataset has" in error[0] and "all no" in error[0]
    assert "Traceback" not in result.output and not (tmp_path / "model").exists()
