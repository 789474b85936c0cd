"""The world's domains: level 0 is today's world bit for bit, each axis changes what it should
and nothing else, every draw comes from the trial's seed, and a set records its domains."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from inon.cli import app
from inon.sim._pybullet import pybullet
from inon.sim.camera import SEGMENT_CLUTTER
from inon.sim.domains import PRESETS, Domains, domain_seed, parse_domains
from inon.sim.errors import SimError
from inon.sim.runner import SimConfig, TrialSimulator, run_simulation
from inon.trials import Trial, TrialDataset

CUP = ("062_dice", "065-h_cups")
# Today's trials at 64x48 (seed 3, trial 0), their arrays, labels, intrinsics and source: the
# default world must keep them bit for bit.
TODAY = {
    CUP: "56c170380198c7b633f5431c7a1d4131402d416b43c41a13b4eaaddece1cfff0",
    (
        "063-d_marbles",
        "065-h_cups",
    ): "3f53675a65ee911f5e60dc51876e16541c6130792c2e23a971de3c639fe9a573",
}


def _digest(trial: Trial) -> str:
    digest = hashlib.sha256()
    for array in (trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth):
        digest.update(np.ascontiguousarray(array).tobytes())
    digest.update(repr((trial.label_in, trial.label_on, trial.intrinsics, trial.source)).encode())
    return digest.hexdigest()


def _config(*domains: str, **changes: object) -> SimConfig:
    return SimConfig(
        trials=1,
        seed=3,
        width=64,
        height=48,
        world=parse_domains(domains),
        **changes,  # type: ignore[arg-type]
    )


def test_the_default_world_is_todays_bit_for_bit() -> None:
    config = _config("clutter=0", "sensor=d415")
    assert config == _config() == _config("default") and config.world.is_default
    assert "world" not in config.record()
    with TrialSimulator(config) as simulator:
        for pair, digest in TODAY.items():
            trial, _ = simulator.simulate(*pair, 0)
            assert _digest(trial) == digest, pair
            assert trial.domains is None
    # The default set's folder name (from the repr) and record are those of today.
    assert "world" not in repr(SimConfig()) and "Domains" not in repr(SimConfig())


def test_domains_parse_presets_ranges_and_lists_and_refuse_bad_values() -> None:
    assert parse_domains(["clutter=1-3", "sensor=l515,d435"]) == Domains(
        clutter=(1, 2, 3), sensor=("d435", "l515")
    )
    hard = parse_domains(["hard"])
    assert hard.outcome == (1,) and hard.clutter == PRESETS["randomised"].clutter
    assert parse_domains(["randomised", "camera=3"]).camera == (3,)
    assert parse_domains(["material=all"]).material == (0, 1, 2, 3)
    assert parse_domains(["hard"]).text().startswith("clutter=0-3;camera=0-2;sensor=d415,d435,l515")
    for bad, message in (
        ("clutter=5", "clutter's levels are 0 to 4"),
        ("camera=x", "camera takes levels such as 2"),
        ("sensor=kinect", "no sensor 'kinect'"),
        ("lighting=1", "unknown axis 'lighting'"),
        ("noisy", "neither a preset"),
        ("clutter=", "clutter takes levels"),
    ):
        with pytest.raises(SimError, match=message):
            parse_domains([bad])


def test_clutter_adds_other_objects_beside_the_target_and_leaves_the_rest() -> None:
    with TrialSimulator(_config()) as plain:
        base, base_outcome, base_frames = plain.simulate_frames(*CUP, 0)
    with TrialSimulator(_config("clutter=3")) as simulator:
        trial, outcome, frames = simulator.simulate_frames(*CUP, 0)
        scene = simulator.scene
        clutter = [role for role in scene.bodies if role.startswith("clutter")]
        assert len(clutter) == 3
        names = {scene.bodies[role].model.name for role in clutter}
        assert len(names) == 3 and not names & set(CUP)
        target = scene.bodies["target"].body_id
        gaps = []
        for role in clutter:
            points = pybullet.getClosestPoints(
                scene.bodies[role].body_id, target, 1.0, physicsClientId=scene.client
            )
            gaps.append(min(p[8] for p in points))
        assert min(gaps) < 0.003  # one touches O_T
        assert sorted(gaps)[1] < 0.05  # and another stands within 5 cm of it
        assert (frames.pre.segmentation >= SEGMENT_CLUTTER).any()
    assert trial.domains is not None and trial.domains["clutter"] == 3
    # O_T stands where it stood, the camera takes the same poses, O_G lands alike.
    assert base.target_location is not None and trial.target_location is not None
    before, after = base.target_location.point_m, trial.target_location.point_m
    assert before is not None and after is not None
    assert np.allclose(before, after, atol=1e-4)
    assert base_frames.pre_pose == frames.pre_pose
    assert (base_outcome.label_in, base_outcome.label_on) == (outcome.label_in, outcome.label_on)


def test_the_camera_domain_moves_the_survey_pose_and_nothing_in_the_scene() -> None:
    with TrialSimulator(_config()) as plain:
        _, base_outcome, base_frames = plain.simulate_frames(*CUP, 0)
    moved = []
    for level in (1, 3):
        with TrialSimulator(_config(f"camera={level}")) as simulator:
            trial, outcome, frames = simulator.simulate_frames(*CUP, 0)
        assert outcome == base_outcome  # the physics is untouched
        shift = np.linalg.norm(np.subtract(frames.pre_pose.eye, base_frames.pre_pose.eye))
        moved.append(shift)
        # Within the level's reach: its shift plus its change of distance (10% / 30% of 0.45 m).
        assert 0 < shift < {1: 0.02 + 0.045, 3: 0.06 + 0.14}[level]
        assert trial.target_location is not None and trial.target_location.box is not None
    with TrialSimulator(_config("camera=3")) as again:
        _, _, frames = again.simulate_frames(*CUP, 0)
    assert np.linalg.norm(np.subtract(frames.pre_pose.eye, base_frames.pre_pose.eye)) == moved[1]


def test_the_true_target_location_is_where_o_t_is_in_the_full_size_image() -> None:
    with TrialSimulator(_config()) as simulator:
        trial, _, frames = simulator.simulate_frames(*CUP, 0)
    location = trial.target_location
    assert location is not None and location.image_size == (640, 480)
    assert location.box is not None and location.pixel is not None
    u0, v0, u1, v1 = location.box
    assert u0 < location.pixel[0] < u1 and v0 < location.pixel[1] < v1
    # The box is O_T's pixels in the rendered 64x48 frame, scaled to 640x480.
    rows, cols = np.nonzero(frames.pre.segmentation == 2)
    assert (u0, v0, u1, v1) == (
        cols.min() * 10,
        rows.min() * 10,
        (cols.max() + 1) * 10,
        (rows.max() + 1) * 10,
    )
    # The point projects to the pixel with the full-size intrinsics (fx 615, cx 319.5).
    assert location.point_m is not None
    x, y, z = location.point_m
    assert location.pixel == pytest.approx((615 * x / z + 319.5, 615 * y / z + 239.5), abs=1e-6)
    assert 0.35 < z < 0.55  # O_T is about 0.45 m in front of the survey camera


def test_randomised_trials_are_reproducible_and_each_records_its_values(tmp_path: Path) -> None:
    pairs = [("013_apple", "029_plate")]
    config = SimConfig(trials=2, seed=5, width=64, height=48, world=parse_domains(["randomised"]))
    run_simulation(pairs, tmp_path / "a", config, workers=2)
    run_simulation(pairs, tmp_path / "b", config)
    a, b = TrialDataset.open(tmp_path / "a"), TrialDataset.open(tmp_path / "b")
    values = []
    for key in a:
        x, y = a[key], b[key]
        assert _digest(x) == _digest(y) and x.domains == y.domains, key
        assert x.target_location == y.target_location
        assert x.domains is not None and set(x.domains) == {
            "clutter",
            "camera",
            "sensor",
            "appearance",
            "material",
            "outcome",
        }
        values.append(json.dumps(x.domains, sort_keys=True))
    assert len(set(values)) > 1  # the trials drew different worlds
    world = None if a.producer is None else a.producer["world"]
    assert isinstance(world, dict) and world["sensor"] == ["d415", "d435", "l515"]
    assert domain_seed(5, *CUP, 0) != domain_seed(5, *CUP, 1)


def test_cli_records_the_domains_and_refuses_to_extend_a_set_made_with_others(
    tmp_path: Path,
) -> None:
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("062_dice,065-h_cups\n")
    out = tmp_path / "ds"
    base = ["sim", "run", "--pairs", str(pairs), "--out", str(out), "--render-size", "64x48"]
    first = CliRunner().invoke(app, [*base, "--trials", "1", "--domain", "clutter=2"])
    assert first.exit_code == 0, first.output
    more = CliRunner().invoke(app, [*base, "--trials", "2", "--domain", "clutter=2"])
    assert more.exit_code == 0 and "1 trials simulated (1 already there" in more.output
    other = CliRunner().invoke(app, [*base, "--trials", "3", "--domains", "hard"])
    assert other.exit_code == 1
    lines = other.output.strip().splitlines()
    assert len(lines) == 1 and "world.clutter: recorded [2], now [0, 1, 2, 3]" in lines[0]
    plain = CliRunner().invoke(app, [*base, "--trials", "3"])
    assert plain.exit_code == 1 and "world" in plain.output
    bad = CliRunner().invoke(app, [*base, "--trials", "1", "--domain", "clutter=9"])
    assert bad.exit_code == 1 and bad.output.strip().splitlines() == [
        "error: --domain 'clutter=9': clutter's levels are 0 to 4, got '9'"
    ]
    assert len(TrialDataset.open(out)) == 2
