"""`inon experiment adaptation` on a small synthetic domain: the shipped detector fine-tuned on
n of its train trials, against training from scratch on them and an in-domain detector (2
seeds, 2 epochs), and the report's section."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from inon.cli import app
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.spec import attention_training
from inon.experiments.studies.adaptation import (
    AdaptationResults,
    Arm,
    Curve,
    Point,
    read_adaptation,
    render_markdown,
    run_adaptation,
    train_keys,
)
from inon.experiments.training.finetune import start_from
from inon.report.build import build_report
from inon.trials import TrialDataset
from trialcases import STUDY_PAIRS_PER_FOLD, outcome_trial, study_pairs, table_scene

pytestmark = pytest.mark.usefixtures("one_torch_thread")

# A domain the shipped detector never saw: a dark, far table, the target off-centre.
DOMAIN = table_scene((30, 50), 0.75, left=6)


@pytest.fixture(scope="module")
def domain(tmp_path_factory: pytest.TempPathFactory, ycb_root: Path) -> Path:
    path = tmp_path_factory.mktemp("adaptation") / "domain"
    dataset = TrialDataset.create(path, resolution="pooled")
    dataset.add_many(
        outcome_trial(pair, trial, 100 * index + trial, DOMAIN)
        for index, pair in enumerate(study_pairs(ycb_root))
        for trial in range(2)
    )
    return path


@pytest.fixture(scope="module")
def results(domain: Path, ctx: ExperimentContext) -> AdaptationResults:
    return run_adaptation(
        domain,
        start_from("shipped"),
        ctx=ctx,
        config=TrainConfig(seeds=(1, 2), epochs=2),
        sizes=(0, 4, 8),
        in_domain_trials=12,
    )


def test_each_size_trains_both_models_per_seed_and_n0_is_the_detector_as_loaded(
    results: AdaptationResults, domain: Path, ctx: ExperimentContext
) -> None:
    assert results.meta["start"]["model"].startswith("shipped-")
    assert results.meta["sizes"] == [0, 4, 8]
    for curve in results.curves:
        assert [p.n for p in curve.points] == [0, 4, 8]
        first = curve.points[0]
        assert first.scratch is None
        assert first.finetuned.test == (curve.before["test"],) * 2
        for point in curve.points[1:]:
            assert point.scratch is not None
            assert len(point.finetuned.test) == len(point.scratch.test) == 2
            assert all(0 <= v <= 1 for v in point.finetuned.test + point.scratch.test)
        assert curve.in_domain_trials == 12 and len(curve.in_domain.test) == 2
        share = curve.recovered(curve.points[1])
        gap = curve.in_domain.mean - curve.before["test"]
        if share is not None:
            assert share * gap == pytest.approx(
                curve.points[1].finetuned.mean - curve.before["test"]
            )
    # The settings recorded are those the models trained with: M_att's batch and rate over
    # the shared ones, its ON's class balancing.
    for relation in ("in", "on"):
        settings: dict[str, Any] = dict(attention_training(relation))
        expected = replace(TrainConfig(seeds=(1, 2), epochs=2), **settings)
        assert results.meta["training"][relation] == expected.as_dict()
    assert results.meta["training"]["in"]["batch_size"] != TrainConfig().batch_size
    assert results.meta["training"]["on"]["balance_classes"] is True
    assert "ON models trained with: batch 32" in render_markdown(results)
    keys = train_keys(TrialDataset.open(domain), ctx, "trials", "in")
    # IN pairs only
    assert len(keys) == len(set(keys)) == 2 * (STUDY_PAIRS_PER_FOLD["train"] + 2) - 4


def test_results_read_back_and_the_markdown_has_a_row_per_size(
    results: AdaptationResults, tmp_path: Path
) -> None:
    path = tmp_path / "adaptation.json"
    path.write_text(json.dumps(results.to_json()))
    assert read_adaptation(path).to_json() == results.to_json()
    path.write_text('{"meta": {}}')
    with pytest.raises(ExperimentError, match="adaptation.json"):
        read_adaptation(path)
    markdown = render_markdown(results)
    assert markdown.count("| 4 |") == markdown.count("| 8 |") == len(results.curves)
    assert "in-domain (12 trials)" in markdown and "majority class" in markdown


def test_sizes_beyond_the_train_fold_are_refused(domain: Path, ctx: ExperimentContext) -> None:
    with pytest.raises(ExperimentError, match="fewer than the largest size 500"):
        run_adaptation(
            domain,
            start_from("shipped"),
            ctx=ctx,
            config=TrainConfig(seeds=(1,), epochs=1),
            sizes=(0, 500),
        )


def test_cli_writes_json_md_png_and_the_report_shows_it(
    domain: Path, ycb_root: Path, cli_cache: Path, tmp_path: Path
) -> None:
    out = tmp_path / "results"
    result = CliRunner().invoke(
        app,
        ["experiment", "adaptation", "--trials", str(domain), "--sizes", "0,4"]
        + ["--in-domain", "8", "--seeds", "1", "--epochs", "1", "--out", str(out)]
        + ["--root", str(ycb_root)],
    )
    assert result.exit_code == 0, result.output
    assert (out / "adaptation.png").read_bytes()[:4] == b"\x89PNG"
    md = (out / "adaptation.md").read_text()
    assert md.startswith("`inon experiment adaptation --trials") and "| 4 |" in md
    assert "goal" in result.stderr or "no point at n = 20" in result.stderr
    md_path, _ = build_report(out, data_root=ycb_root)
    report = md_path.read_text()
    assert "Adapting to a held-out domain" in report and "figures/adaptation.png" in report
    assert "Other results" not in report or "adaptation.json" not in report


def test_a_detector_already_above_the_in_domain_one_has_no_gap_to_recover() -> None:
    def arm(*test: float) -> Arm:
        return Arm(test, test, (1,) * len(test))

    def curve(in_domain: float) -> Curve:
        return Curve(
            "on",
            {},
            {"dev": 0.8, "test": 0.8},
            arm(in_domain),
            100,
            (Point(0, arm(0.8), None), Point(20, arm(0.82, 0.82), arm(0.7, 0.7))),
        )

    below, above = curve(0.76), curve(0.9)
    assert below.recovered(below.points[1]) is None
    assert above.recovered(above.points[1]) == pytest.approx(0.2)
    assert below.to_json()["recovered"] == {"0": None, "20": None}
