"""`inon experiment robustness` on small synthetic trial sets: a detector trained here and one
loaded from a model folder, tested on their in-domain set and on shifted sets (2 seeds, a few
epochs)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from inon.cli import app
from inon.data import RobotPair
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.spec import WIDE_ATTENTION_ROW
from inon.experiments.studies.robustness import (
    DetectorSpec,
    attention_box,
    fold_examples,
    majority_of,
    render_markdown,
    run_robustness,
    score_cell,
)
from inon.experiments.studies.robustness_records import RobustnessResults
from inon.predict import Predictor
from inon.records import RecordError
from inon.report.build import build_report
from inon.train.loop import Examples
from inon.trials import TrialDataset
from inon.trials.location import TargetLocation
from trialcases import Scene, outcome_trial, study_pairs, table_scene

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TRIALS_PER_PAIR = 2
SCENE = table_scene((90, 110), 0.60)
# The same outcomes seen from elsewhere: everything 6 cells to the left, a darker table.
SHIFTED = table_scene((40, 60), 0.70, left=6)


def _make_set(path: Path, pairs: list[RobotPair], scene: Scene, seed: int) -> Path:
    assert scene.target is not None
    rows, cols = scene.target.patch
    # where the target is, as the simulator records it: its centre in the full-size image
    centre = ((cols.start + cols.stop) * 5 - 0.5, (rows.start + rows.stop) * 5 - 0.5)
    location = TargetLocation(pixel=centre, image_size=(640, 480))
    dataset = TrialDataset.create(path, resolution="pooled")
    dataset.add_many(
        outcome_trial(pair, trial, seed + 100 * index + trial, scene).replace(
            target_location=location
        )
        for index, pair in enumerate(pairs)
        for trial in range(TRIALS_PER_PAIR)
    )
    return path


@pytest.fixture(scope="module")
def sets(tmp_path_factory: pytest.TempPathFactory, ycb_root: Path) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("robustness")
    pairs = study_pairs(ycb_root)
    test_pairs = [p for p in pairs if p.fold == "test"]
    return {
        "train": _make_set(folder / "train", pairs, SCENE, 0),
        # The in-domain test trials again, in another folder: a shift that changes nothing.
        "copy": _make_set(folder / "copy", test_pairs, SCENE, 0),
        "moved": _make_set(folder / "moved", test_pairs, SHIFTED, 5000),
    }


CONFIG = TrainConfig(seeds=(1, 2), epochs=3)


@pytest.fixture(scope="module")
def results(sets: dict[str, Path], ctx: ExperimentContext) -> RobustnessResults:
    return run_robustness(
        [DetectorSpec("sim", trials=sets["train"])],
        [("copy", sets["copy"]), ("moved", sets["moved"])],
        ctx=ctx,
        config=CONFIG,
    )


def test_every_detector_is_scored_on_its_own_test_fold_and_every_shift(
    results: RobustnessResults, sets: dict[str, Path]
) -> None:
    assert [(s.name, s.kind) for s in results.sets] == [
        ("sim", "in-domain"),
        ("copy", "shift"),
        ("moved", "shift"),
    ]
    (detector,) = results.detectors
    assert detector.in_domain == "sim" and detector.seeds == (1, 2)
    assert all(len(e) == 2 and all(0 <= v < 3 for v in e) for e in detector.epochs.values())
    for relation in ("in", "on"):
        own = results.cell("sim", "sim", relation)
        copy = results.cell("sim", "copy", relation)
        assert own is not None and copy is not None and len(own.per_seed) == 2
        # The same trials in another folder score the same, seed for seed.
        assert copy.per_seed == own.per_seed and copy.trial_accuracy == own.trial_accuracy
        majority = results.sets[0].majority_of(relation)
        assert majority is not None and majority.trials == TRIALS_PER_PAIR * majority.pairs


def test_majority_class_is_the_sets_own_more_common_answer() -> None:
    # Five pairs of two trials: yes, yes, no (a tie votes no), no, no.
    labels = torch.tensor([1, 1, 1, 1, 0, 1, 0, 0, 0, 0])
    examples = Examples({}, labels, torch.arange(5).repeat_interleave(2))
    majority = majority_of("on", examples)
    assert (majority.pairs, majority.trials) == (5, 10)
    assert majority.answer == "no" and majority.accuracy == pytest.approx(0.6)
    assert majority.yes_share == pytest.approx(0.4)


def test_an_abstention_is_scored_as_the_wrong_answer(
    results: RobustnessResults, sets: dict[str, Path], ctx: ExperimentContext
) -> None:
    found = fold_examples("copy", sets["copy"], "shift", ctx, "trials", ("in",))
    labels = found.examples["in"].labels.numpy()
    right = np.where(labels == 1, 0.9, 0.1)[None]
    assert score_cell("x", found, "in", right).trial_accuracy == 1.0
    abstained = right.copy()
    abstained[0, ::2] = np.nan  # half the trials abstain: each is wrong, neither yes nor no
    cell = score_cell("x", found, "in", abstained)
    assert cell.trial_accuracy == pytest.approx(1 - len(labels[::2]) / len(labels))


def test_hardest_trials_are_the_least_right_and_carry_the_window(
    results: RobustnessResults, sets: dict[str, Path]
) -> None:
    hardest = [h for h in results.hardest if h.test_set == "moved"]
    assert len(hardest) == 3 and all(h.test_set != "sim" for h in results.hardest)
    right = [h.p_yes if h.label else 1 - h.p_yes for h in hardest]
    assert right == sorted(right)
    moved = TrialDataset.open(sets["moved"])
    for hard in hardest:
        assert hard.box == attention_box(moved.get(hard.key, pooled=True))


def test_attention_box_is_centred_on_the_target_in_full_size_pixels() -> None:
    pair = RobotPair("065-a_cups", "065-b_cups", "train", 1, 1, "y", "y")
    trial = outcome_trial(pair, 0, 1, SCENE)
    x0, y0, x1, y1 = attention_box(trial)
    assert (x1 - x0, y1 - y0) == (320, 320)  # 32 cells of 10 pixels
    # The target covers cells rows 14-33, columns 20-43: centre (23.5, 31.5) cells.
    assert abs((x0 + x1) / 2 - 320) <= 10 and abs((y0 + y1) / 2 - 240) <= 10
    left = replace(trial, pre_depth=np.roll(trial.pre_depth, -12, axis=1))
    assert attention_box(left)[0] == x0 - 120


def test_results_read_back_and_a_damaged_file_is_named(results: RobustnessResults) -> None:
    document = json.loads(json.dumps(results.to_json()))
    assert RobustnessResults.from_json(document) == results
    document["cells"][0]["mean"] = "high"
    with pytest.raises(RecordError, match=r"cells\[0\]: mean"):
        RobustnessResults.from_json(document)


def test_markdown_puts_the_majority_class_beside_every_accuracy(
    results: RobustnessResults,
) -> None:
    markdown = render_markdown(results)
    rows = [
        line for line in markdown.splitlines() if line.startswith("| sim") or "| shift |" in line
    ]
    assert len(rows) == 6  # three sets, two relations
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[5].endswith(("(yes)", "(no)")) and "±" in cells[6]
    assert "| copy | shift | IN |" in markdown and "+0.000" in markdown


def test_names_must_be_distinct(sets: dict[str, Path], ctx: ExperimentContext) -> None:
    with pytest.raises(ExperimentError, match="detector's name"):
        run_robustness([DetectorSpec("a", trials=sets["train"])], [("a", sets["moved"])], ctx=ctx)
    with pytest.raises(ExperimentError, match="not both"):
        DetectorSpec("a", trials=sets["train"], model=sets["train"])


def _train_model(runner: CliRunner, trials: Path, model: Path, root: Path, *options: str) -> None:
    """`inon experiment train-model` on `trials` (the trials' own labels) into `model`."""
    trained = runner.invoke(
        app,
        ["experiment", "train-model", "--trials", str(trials), "--model", str(model)]
        + ["--labels", "trials", "--root", str(root), *options],
    )
    assert trained.exit_code == 0, trained.output


def test_cli_model_folder_matches_its_training_summary_and_the_report_shows_it(
    sets: dict[str, Path], ycb_root: Path, cli_cache: Path, tmp_path: Path
) -> None:
    model, out = tmp_path / "model", tmp_path / "results"
    runner = CliRunner()
    _train_model(runner, sets["train"], model, ycb_root, "--epochs", "3")
    result = runner.invoke(
        app,
        ["experiment", "robustness", "--model", f"folder={model}", "--train"]
        + [f"here={sets['train']}", "--shift", f"moved={sets['moved']}", "--seeds", "1"]
        + ["--eval", f"again={sets['copy']}", "--locations", "given"]
        + ["--epochs", "3", "--out", str(out), "--root", str(ycb_root)],
    )
    assert result.exit_code == 0, result.output
    found = RobustnessResults.from_json(json.loads((out / "robustness.json").read_text()))
    assert [d.source for d in found.detectors] == ["trained", "model folder"]
    # The folder names the set it trained on, the one "here" trained on: they share it.
    assert [(s.name, s.kind) for s in found.sets] == [
        ("here", "in-domain"),
        ("again", "evaluation"),
        ("moved", "shift"),
    ]
    assert found.detectors[1].in_domain == "here"
    assert found.meta["locations"] == "given" and "--locations given" in found.meta["command"]
    assert found.detectors[1].epochs.keys() == {"in", "on"}
    summary = json.loads((model / "training_summary.json").read_text())
    for relation in ("in", "on"):
        cell = found.cell("folder", "here", relation)
        # Served answers score as the trainer scored the kept epoch on the test pairs.
        assert cell is not None
        assert cell.mean == pytest.approx(summary["relations"][relation]["test_accuracy"])
    assert (out / "robustness.png").read_bytes()[:4] == b"\x89PNG"
    assert "majority class" in (out / "robustness.md").read_text()
    md_path, _ = build_report(out, data_root=ycb_root)
    report = md_path.read_text()
    assert "Robustness to held-out shifts" in report
    assert "figures/robustness.png" in report
    assert (
        sum(1 for name in (out / "figures").iterdir() if name.stem.startswith("robustness-")) == 8
    )


def test_cli_refuses_a_value_without_a_name(sets: dict[str, Path]) -> None:
    result = CliRunner().invoke(app, ["experiment", "robustness", "--train", str(sets["train"])])
    assert result.exit_code == 2
    assert "NAME=PATH" in result.output and result.output.count("\n") <= 3


def test_cli_refuses_an_unknown_locations_value(sets: dict[str, Path]) -> None:
    result = CliRunner().invoke(
        app,
        ["experiment", "robustness", "--train", f"a={sets['train']}", "--locations", "guessed"],
    )
    assert result.exit_code == 2
    assert "found, given" in result.output


def test_the_dev_fold_is_scored_to_choose_settings_on(
    sets: dict[str, Path], ctx: ExperimentContext, ycb_root: Path
) -> None:
    found = run_robustness(
        [DetectorSpec("sim", trials=sets["train"])],
        [("again", sets["train"])],
        ctx=ctx,
        config=TrainConfig(seeds=(1,), epochs=2),
        fold="dev",
    )
    assert found.meta["folds_tested"] == "dev"
    dev_pairs = [p for p in study_pairs(ycb_root) if p.fold == "dev"]
    for relation in ("in", "on"):
        majority = found.sets[0].majority_of(relation)
        assert majority is not None and 0 < majority.pairs <= len(dev_pairs)
        own, again = found.cell("sim", "sim", relation), found.cell("sim", "again", relation)
        assert own is not None and again is not None and own.per_seed == again.per_seed
    assert "Dev-fold Robot Pairs only" in render_markdown(found)
    with pytest.raises(ExperimentError, match="dev-fold Robot Pair"):
        fold_examples("copy", sets["copy"], "shift", ctx, "trials", ("in",), fold="dev")


def test_cli_trains_with_augmentation_and_names_it(
    sets: dict[str, Path], ycb_root: Path, cli_cache: Path, tmp_path: Path
) -> None:
    model, out = tmp_path / "model", tmp_path / "results"
    runner = CliRunner()
    augment = ["--augment", "flip,scale=0.2,holes=0.1", "--row", "Ego att wide"]
    _train_model(runner, sets["train"], model, ycb_root, "--epochs", "2", *augment)
    served = Predictor.load(model, root=ycb_root)
    assert served.saved.config.attention_widths == WIDE_ATTENTION_ROW.attention_widths
    summary = json.loads((model / "training_summary.json").read_text())
    for relation in ("in", "on"):
        assert summary["training"][relation]["augmentation"] == "flip, scale 0.2, holes 0.1"
    card = json.loads((model / "model.json").read_text())
    assert "--augment flip,scale=0.2,holes=0.1" in card["provenance"]["command"]
    assert card["row"] == "Ego att wide" and "--row 'Ego att wide'" in card["provenance"]["command"]
    result = runner.invoke(
        app,
        ["experiment", "robustness", "--train", f"here={sets['train']}", "--shift"]
        + [f"moved={sets['moved']}", "--seeds", "1", "--epochs", "2", "--augment", "holes=0.2"]
        + ["--out", str(out), "--root", str(ycb_root)],
    )
    assert result.exit_code == 0, result.output
    meta = json.loads((out / "robustness.json").read_text())["meta"]
    assert meta["train_config"]["augmentation"] == "holes 0.2"
    assert "--augment holes=0.2" in meta["command"]
    refused = runner.invoke(
        app, ["experiment", "robustness", "--train", f"a={sets['train']}", "--augment", "blur"]
    )
    assert refused.exit_code == 2 and "cannot read 'blur'" in refused.output
