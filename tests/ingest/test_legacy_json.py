from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from inon.cli import app
from inon.ingest.legacy import ingest_legacy_json, parse_pair_key
from inon.trials import TrialDataset


def trial_entry(seed: int, depth_mm: float = 700.0) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(depth_mm * 0.85, depth_mm * 1.15, size=(2, 48, 64))
    depth[:, 0, :5] = 0.0  # no return
    rgb = rng.uniform(0, 255, size=(2, 3, 48, 64))
    return {
        "t0_depthmap": depth[0].tolist(),
        "t1_depthmap": depth[1].tolist(),
        "t0_rgbmap": rgb[0].tolist(),
        "t1_rgbmap": rgb[1].tolist(),
        "center_point": [330, 230],
    }


def write_json(path: Path, document: dict[str, Any]) -> Path:
    path.write_text(json.dumps(document))  # json writes NaN as the NaN literal, as Python did
    return path


@pytest.fixture()
def legacy_files(tmp_path: Path) -> list[Path]:
    nan_depth = trial_entry(5)
    nan_depth["t1_depthmap"][3][3] = math.nan  # NaN in a depth map: an invalid pixel, kept
    nan_rgb = trial_entry(6)
    nan_rgb["t0_rgbmap"][1][2][3] = math.nan
    wrong_shape = trial_entry(7)
    wrong_shape["t1_depthmap"] = wrong_shape["t1_depthmap"][:40]
    first = write_json(
        tmp_path / "part1.json",
        {
            "(65-h_cup, 002_master_chef_ca)": {"0": trial_entry(1), "1": nan_depth},
            "(philips, 007_rubiks)": {"2": trial_entry(2), "3": nan_rgb},
            "(foam_block, 024_bowl)": {"0": wrong_shape, "x": trial_entry(8)},
            "(065_cups, 024_bowl)": {"0": trial_entry(9)},
        },
    )
    second = write_json(
        tmp_path / "part2.json",
        {
            "(065-h_cups, 002_master_chef_can)": {"1": trial_entry(3), "4": trial_entry(4)},
            "(61_foam_block, 24_bowl)": {"1": trial_entry(10, depth_mm=0.7)},
        },
    )
    broken = tmp_path / "broken.json"
    broken.write_text('{"(a, b)": {"0": ')
    return [first, second, broken]


def test_files_merge_with_names_resolved_and_bad_trials_reported(
    tmp_path: Path, legacy_files: list[Path], object_names: tuple[str, ...]
) -> None:
    first, second, broken = legacy_files
    report = ingest_legacy_json(legacy_files, tmp_path / "ds", object_names)
    assert sorted(report.added) == [
        "043_phillips_screwdriver#077_rubiks_cube#2",
        "065-h_cups#002_master_chef_can#0",
        "065-h_cups#002_master_chef_can#1",
        "065-h_cups#002_master_chef_can#4",
    ]
    reasons = {item.source: item.reason for item in report.skipped}
    assert "holds NaN" in reasons[f"{first} '(philips, 007_rubiks)' trial 3"]
    assert (
        "t1_depthmap has shape (40, 64), expected (48, 64)"
        in reasons[f"{first} '(foam_block, 024_bowl)' trial 0"]
    )
    assert "is not an integer" in reasons[f"{first} '(foam_block, 024_bowl)' trial x"]
    assert "is ambiguous; candidates: 065-a_cups" in reasons[f"{first} '(065_cups, 024_bowl)'"]
    assert reasons[f"{second} '(065-h_cups, 002_master_chef_can)' trial 1"] == (
        f"trial 065-h_cups#002_master_chef_can#1 is also in {first} (kept from there)"
    )
    assert (
        "implausible with --depth-scale 0.001"
        in reasons[f"{second} '(61_foam_block, 24_bowl)' trial 1"]
    )
    assert "unreadable JSON" in reasons[str(broken)]
    assert len(report.skipped) == 7

    dataset = TrialDataset.open(tmp_path / "ds")
    assert dataset.resolution == "pooled" and len(dataset) == 4
    trial = dataset["065-h_cups#002_master_chef_can#1"]
    entry = json.loads(first.read_text())["(65-h_cup, 002_master_chef_ca)"]["1"]
    expected = np.asarray(entry["t1_depthmap"], dtype=np.float64) / 1000
    expected[(expected == 0) | np.isnan(expected)] = np.nan
    np.testing.assert_allclose(trial.post_depth, expected, rtol=1e-6)
    assert np.isnan(trial.post_depth[3, 3]) and np.isnan(trial.pre_depth[0, 0])
    np.testing.assert_array_equal(
        trial.pre_rgb, np.rint(np.asarray(entry["t0_rgbmap"]).transpose(1, 2, 0))
    )
    # the hand-typed names are resolved, said and recorded, never corrected in silence
    assert trial.source == f"legacy-json:{first.resolve()} (named 65-h_cup#002_master_chef_ca)"
    assert report.renamed["65-h_cup"] == "065-h_cups" and trial.intrinsics is None


def test_depth_scale_is_settable(tmp_path: Path, object_names: tuple[str, ...]) -> None:
    metres_file = write_json(
        tmp_path / "metres.json", {"(024_bowl, 025_mug)": {"0": trial_entry(1, depth_mm=0.7)}}
    )
    report = ingest_legacy_json([metres_file], tmp_path / "ds", object_names, depth_scale=1.0)
    assert report.ok
    depth = TrialDataset.open(tmp_path / "ds")["024_bowl#025_mug#0"].pre_depth
    assert 0.5 < float(np.nanmedian(depth)) < 0.9


def test_cli_reports_skips_and_exits_non_zero_and_rerun_keeps_the_dataset(
    tmp_path: Path, legacy_files: list[Path], ycb_root: Path
) -> None:
    runner = CliRunner()
    args = [
        "ingest",
        "legacy-json",
        *map(str, legacy_files),
        "--out",
        str(tmp_path / "ds"),
        "--data-root",
        str(ycb_root),
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 1
    assert "4 trial(s) added, 0 already present, 7 skipped" in result.stdout
    assert "is ambiguous" in result.stderr
    result = runner.invoke(app, args)
    assert "0 trial(s) added, 4 already present, 7 skipped" in result.stdout
    assert len(TrialDataset.open(tmp_path / "ds")) == 4
    result = runner.invoke(
        app,
        [
            *args[:-4],
            "--out",
            str(tmp_path / "ds2"),
            "--depth-scale",
            "-1",
            "--data-root",
            str(ycb_root),
        ],
    )
    assert result.exit_code == 1 and result.stderr.startswith("error: --depth-scale")


@pytest.mark.parametrize(
    ("key", "pair"),
    [
        ("(065-a_cups, 063-f_marbles)", ("065-a_cups", "063-f_marbles")),
        ("('philips', '24_bowl')", ("philips", "24_bowl")),
    ],
)
def test_pair_keys_parse(key: str, pair: tuple[str, str]) -> None:
    assert parse_pair_key(key) == pair
