"""Visibility of O_G from the segmentation masks, and the survey poses it chose between."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from inon.cli import app
from inon.objects.catalog import Catalog
from inon.sim.errors import SimError
from inon.sim.runner import SimConfig, TrialSimulator
from inon.sim.visibility import cell_shares, measure_trial, measure_visibility

SMALL = SimConfig(trials=1, width=64, height=48)  # 1 pixel per cell: fast


def test_cell_shares_pool_whole_cells() -> None:
    mask = np.zeros((96, 128), bool)
    mask[:2, :2] = True  # the whole first cell
    mask[2, 2] = True  # a quarter of the second row's second cell
    shares = cell_shares(mask)
    assert shares.shape == (48, 64)
    assert shares[0, 0] == 1.0 and shares[1, 1] == 0.25 and shares.sum() == 1.25
    with pytest.raises(ValueError, match="multiple of 64x48"):
        cell_shares(np.zeros((50, 64), bool))


def test_measured_trial_is_the_stored_trial(catalog: Catalog) -> None:
    with TrialSimulator(SimConfig(width=128, height=96), catalog) as simulator:
        stored, outcome = simulator.simulate("077_rubiks_cube", "024_bowl", 0)
        record = measure_trial(simulator, "077_rubiks_cube", "024_bowl", 0)
        again, _ = simulator.simulate("077_rubiks_cube", "024_bowl", 0)
    assert np.array_equal(stored.post_rgb, again.post_rgb)  # measuring changed nothing
    assert (record.label_in, record.label_on) == (outcome.label_in, outcome.label_on)
    assert record.width == 128 and record.outline_pixels > 0
    # A cube in a bowl: seen, inside the bowl's outline, hardly hidden.
    assert record.grasped_pixels > 0 and record.inside_pixels > 0.9 * record.grasped_pixels
    assert record.visible_fraction > 0.8
    assert 0 < record.inside_cells <= record.grasped_cells <= 48 * 64
    assert record.outside_pixels == record.grasped_pixels - record.inside_pixels


def test_overhead_pose_sees_into_a_cup_the_side_pose_hides(catalog: Catalog) -> None:
    pair = ("063-f_marbles", "065-a_cups")
    found = {}
    for survey in ("side", "overhead"):
        config = SimConfig(trials=1, width=320, height=240, survey=survey)
        with TrialSimulator(config, catalog) as simulator:
            found[survey] = measure_trial(simulator, *pair, 0)
    assert found["side"].label_in == found["overhead"].label_in == 1  # same physics
    assert found["side"].grasped_pixels == 0  # the cup's wall hides the marbles
    assert found["overhead"].grasped_pixels > 0.5 * found["overhead"].unoccluded_pixels


def test_unknown_survey_pose_is_refused() -> None:
    with pytest.raises(SimError, match="unknown survey pose 'sideways'"):
        SimConfig(survey="sideways")


def test_measure_visibility_keeps_pair_and_trial_order() -> None:
    pairs = [("077_rubiks_cube", "024_bowl"), ("063-f_marbles", "029_plate")]
    config = SimConfig(trials=2, width=64, height=48)
    records = measure_visibility(pairs, config)
    assert [(r.grasped, r.target, r.trial) for r in records] == [
        (g, t, i) for g, t in pairs for i in range(2)
    ]


def test_cli_visibility(tmp_path: Path, ycb_root: Path) -> None:
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("grasped,target\n077_rubiks_cube,024_bowl\n")
    out = tmp_path / "vis.json"
    result = CliRunner().invoke(
        app,
        [
            "sim",
            "visibility",
            "--out",
            str(out),
            "--pairs",
            str(pairs),
            "--trials",
            "1",
            "--render-size",
            "64x48",
        ],
    )
    assert result.exit_code == 0, result.output
    document = json.loads(out.read_text())
    assert document["experiment"] == "visibility" and len(document["trials"]) == 1
    assert document["trials"][0]["grasped_cells"] > 0
