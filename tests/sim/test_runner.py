"""The runner: dataset writing, resuming, determinism across runs and workers, the CLI."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from inon.cli import app
from inon.sim.errors import SimError
from inon.sim.runner import SimConfig, read_pairs_csv, run_simulation, trial_seed
from inon.trials import TrialDataset

PAIRS = [("063-d_marbles", "065-h_cups"), ("062_dice", "002_master_chef_can")]


def _same(a: TrialDataset, b: TrialDataset, key: str) -> bool:
    x, y = a[key], b[key]
    return (
        np.array_equal(x.pre_rgb, y.pre_rgb)
        and np.array_equal(x.post_rgb, y.post_rgb)
        and np.array_equal(x.pre_depth, y.pre_depth, equal_nan=True)
        and np.array_equal(x.post_depth, y.post_depth, equal_nan=True)
        and (x.label_in, x.label_on) == (y.label_in, y.label_on)
    )


def test_trial_seed_depends_on_the_trial_only() -> None:
    assert trial_seed(0, "a", "b", 1) == trial_seed(0, "a", "b", 1)
    assert (
        len(
            {
                trial_seed(0, "a", "b", 1),
                trial_seed(1, "a", "b", 1),
                trial_seed(0, "b", "a", 1),
                trial_seed(0, "a", "b", 2),
            }
        )
        == 4
    )


def test_resume_and_workers_give_the_same_trials(tmp_path: Path) -> None:
    whole = tmp_path / "whole"
    summary = run_simulation(PAIRS, whole, SimConfig(trials=2, seed=3), workers=2)
    assert summary.added == 4
    # Resumed in two steps, one process: the same bits.
    part = tmp_path / "part"
    run_simulation(PAIRS, part, SimConfig(trials=1, seed=3))
    second = run_simulation(PAIRS, part, SimConfig(trials=2, seed=3))
    assert (second.added, second.already_present) == (2, 2)
    a, b = TrialDataset.open(whole), TrialDataset.open(part)
    assert a.resolution == "pooled" and len(a) == len(b) == 4
    for key in a:
        assert _same(a, b, key), key
        assert a[key].source == "sim:seed=3"
        assert a[key].pre_rgb.shape == (48, 64, 3)
    other = tmp_path / "other"
    run_simulation(PAIRS[:1], other, SimConfig(trials=1, seed=4))
    assert not _same(a, TrialDataset.open(other), "063-d_marbles#065-h_cups#0")


def test_unknown_names_fail_before_anything_is_written(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    with pytest.raises(SimError, match="unknown object 'marble'"):
        run_simulation(
            [("063-d_marbles", "065-h_cups"), ("marble", "065-h_cups")], out, SimConfig(trials=1)
        )
    assert not out.exists()


def test_pairs_csv(tmp_path: Path) -> None:
    path = tmp_path / "pairs.csv"
    path.write_text("grasped,target\n063-d_marbles, 065-h_cups\n\n062_dice,024_bowl\n")
    assert read_pairs_csv(path) == [("063-d_marbles", "065-h_cups"), ("062_dice", "024_bowl")]
    path.write_text("063-d_marbles\n")
    with pytest.raises(SimError, match="line 1"):
        read_pairs_csv(path)


def test_cli_run_and_agreement(tmp_path: Path, ycb_root: Path) -> None:
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("063-d_marbles,065-h_cups\n")
    out = tmp_path / "ds"
    runner = CliRunner()
    result = runner.invoke(
        app, ["sim", "run", "--pairs", str(pairs), "--trials", "2", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert "2 trials simulated" in result.output
    result = runner.invoke(
        app, ["sim", "agreement", str(out), "--json", "-", "--data-root", str(ycb_root)]
    )
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    rows = {(r["fold"], r["relation"]): r for r in report["agreement"]}
    # That pair is a train Robot Pair (IN yes, ON no); the rest are reported missing.
    assert rows[("train", "in")]["pairs"] == 1
    assert ["063-d_marbles", "065-h_cups"] not in report["missing_pairs"]
    assert len(report["missing_pairs"]) > 200


def test_cli_reports_bad_input_in_one_line(tmp_path: Path) -> None:
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("063-d_marbles,065-z_cups\n")
    result = CliRunner().invoke(
        app, ["sim", "run", "--pairs", str(pairs), "--out", str(tmp_path / "ds")]
    )
    assert result.exit_code == 1
    assert result.output.startswith("error: unknown object '065-z_cups'")
    result = CliRunner().invoke(app, ["sim", "run", "--help"])
    assert result.exit_code == 0 and "--full-res" in result.output


def test_cli_render_size_must_be_width_x_height(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["sim", "run", "--out", str(tmp_path / "x"), "--render-size", "320by240"]
    )
    assert result.exit_code == 2 and "WIDTHxHEIGHT" in result.output
    result = CliRunner().invoke(
        app, ["sim", "run", "--out", str(tmp_path / "x"), "--render-size", "100x75"]
    )
    assert result.exit_code == 1 and "whole multiple of 64x48" in result.output


def test_a_rerun_recreates_a_deleted_trial_file_bit_for_bit(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    run_simulation(PAIRS[:1], out, SimConfig(trials=2, seed=3))
    dataset = TrialDataset.open(out)
    key = dataset.keys()[0]
    before = dataset[key]
    dataset.trial_path(key).unlink()
    summary = run_simulation(PAIRS[:1], out, SimConfig(trials=2, seed=3))
    assert (summary.added, summary.already_present, summary.rewritten) == (1, 1, 1)
    after = TrialDataset.open(out)[key]
    assert np.array_equal(before.post_depth, after.post_depth, equal_nan=True)
    assert np.array_equal(before.post_rgb, after.post_rgb)


def test_a_rerun_recreates_a_flipped_byte_and_a_file_copied_over_another(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    run_simulation(PAIRS[:1], out, SimConfig(trials=3, seed=3))
    dataset = TrialDataset.open(out)
    flipped, copied_over, source = dataset.keys()
    before = {key: dataset[key] for key in dataset}
    file = dataset.trial_path(flipped)
    data = bytearray(file.read_bytes())
    data[len(data) // 2] ^= 0x01
    file.write_bytes(bytes(data))
    dataset.trial_path(copied_over).write_bytes(dataset.trial_path(source).read_bytes())
    summary = run_simulation(PAIRS[:1], out, SimConfig(trials=3, seed=3))
    assert (summary.added, summary.already_present, summary.rewritten) == (2, 1, 2)
    after = TrialDataset.open(out)
    assert after.verify().ok
    for key in (flipped, copied_over):
        assert _same(after, TrialDataset.open(out), key)
        assert np.array_equal(before[key].post_rgb, after[key].post_rgb)


def test_a_set_records_its_settings_and_a_resume_with_others_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    config = SimConfig(trials=1, seed=3)
    run_simulation(PAIRS[:1], out, config)
    index = json.loads((out / "index.json").read_text())
    recorded = index["producer"]
    assert recorded["kind"] == "inon.sim" and recorded["seed"] == 3
    assert recorded["settings"]["drop_gap_m"] == config.settings.drop_gap_m
    assert recorded["settings"]["container_mass_scale"] == 1.0
    assert recorded["camera"]["render_size"] == [320, 240]
    # The same settings resume (more trials per pair extend the set); others are refused,
    # naming the set and the setting, and nothing is written.
    assert run_simulation(PAIRS[:1], out, SimConfig(trials=2, seed=3)).added == 1
    higher = SimConfig(trials=3, seed=3, settings=replace(config.settings, drop_gap_m=0.03))
    with pytest.raises(SimError, match=r"ds: .*settings\.drop_gap_m: recorded 0\.01, now 0\.03"):
        run_simulation(PAIRS[:1], out, higher)
    heavier = SimConfig(trials=3, seed=3, settings=replace(config.settings, container_mass_scale=2))
    with pytest.raises(SimError, match="container_mass_scale"):
        run_simulation(PAIRS[:1], out, heavier)
    assert len(TrialDataset.open(out)) == 2
    # A set made before settings were recorded: complete, it is left alone; with trials to
    # add, it is refused (it cannot be told apart).
    del index["producer"]
    (out / "index.json").write_text(json.dumps(index))
    assert run_simulation(PAIRS[:1], out, SimConfig(trials=1, seed=3)).added == 0
    with pytest.raises(SimError, match="record no settings"):
        run_simulation(PAIRS[:1], out, SimConfig(trials=2, seed=3))


def test_cli_refuses_to_resume_a_set_with_another_seed(tmp_path: Path) -> None:
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("062_dice,065-h_cups\n")
    out = tmp_path / "ds"
    base = ["sim", "run", "--pairs", str(pairs), "--trials", "1", "--out", str(out)]
    assert CliRunner().invoke(app, base).exit_code == 0
    result = CliRunner().invoke(app, [*base[:-4], "--trials", "2", "--seed", "1", *base[-2:]])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {out}: simulated trial set")
    assert "seed: recorded 0, now 1" in lines[0]


def test_a_kill_keeps_the_finished_trials_indexed(tmp_path: Path) -> None:
    """kill -9 of `inon sim run` after some trials were written: a rerun finds them."""
    import os
    import signal
    import subprocess
    import sys
    import time

    pairs = tmp_path / "pairs.csv"
    pairs.write_text("063-d_marbles,065-h_cups\n")
    out = tmp_path / "ds"
    inon = Path(sys.executable).with_name("inon")
    process = subprocess.Popen(
        [str(inon), "sim", "run", "--pairs", str(pairs), "--trials", "40", "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while len(list((out / "trials").glob("*.npz"))) < 3 and time.monotonic() < deadline:
        assert process.poll() is None, "finished before it could be killed"
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    written = len(list((out / "trials").glob("*.npz")))
    assert written >= 3
    assert len(TrialDataset.open(out)) >= written - 1  # at most the trial in flight
