"""The Ray backend on a real cluster (`ray start --head`, see conftest): a simulation, an
ingestion and an experiment run through it equal the local executor's bit for bit; a
worker killed mid-run has its task retried; an interrupted run resumes on either executor."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from bagcases import frames, make_bag
from inon.cli import app
from inon.experiments.engine.context import prepare
from inon.experiments.engine.spec import TABLE_II_ROWS
from inon.experiments.tables.egocentric import run_egocentric_experiment
from inon.experiments.tables.objectdata import TrainConfig
from inon.ingest.pipeline import ingest_bags
from inon.parallel import ExecutorConfig
from inon.sim.runner import SimConfig, SimDomain, run_simulation
from inon.trials import TrialDataset
from raycluster import RayCluster

PAIRS = [
    ("063-d_marbles", "065-h_cups"),
    ("062_dice", "002_master_chef_can"),
    ("077_rubiks_cube", "024_bowl"),
]
CONFIG = SimConfig(trials=2, seed=7)


def _ray(cluster: RayCluster) -> ExecutorConfig:
    return ExecutorConfig("ray", 2, cluster.address)


def assert_same_datasets(a_path: Path, b_path: Path) -> None:
    a, b = TrialDataset.open(a_path), TrialDataset.open(b_path)
    assert a.index == b.index
    for key in a:
        x, y = a[key], b[key]
        for name in ("pre_rgb", "post_rgb", "pre_depth", "post_depth"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=key)
        assert (x.label_in, x.label_on, x.source, x.intrinsics) == (
            y.label_in,
            y.label_on,
            y.source,
            y.intrinsics,
        )


@pytest.fixture(scope="module")
def local_sim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("local-sim") / "ds"
    run_simulation(PAIRS, path, CONFIG, workers=2)
    return path


def test_simulation_on_ray_equals_the_local_pool(
    ray_cluster: RayCluster, local_sim: Path, tmp_path: Path
) -> None:
    summary = run_simulation(PAIRS, tmp_path / "ray", CONFIG, executor=_ray(ray_cluster))
    assert summary.added == 6 and not summary.retried
    assert summary.executor == f"ray at {ray_cluster.address}"
    assert_same_datasets(local_sim, tmp_path / "ray")


def test_cli_sim_run_with_ray_and_camera_domains(ray_cluster: RayCluster, tmp_path: Path) -> None:
    pairs_csv = tmp_path / "pairs.csv"
    pairs_csv.write_text("grasped,target\n062_dice,065-h_cups\n")
    domains = ["--survey", "0.05,-0.30,0.45", "--noise-scale", "1", "--noise-scale", "2"]
    args = ["sim", "run", "--pairs", str(pairs_csv), "--trials", "1", "--seed", "7", *domains]
    result = CliRunner().invoke(
        app,
        [
            *args,
            "--out",
            str(tmp_path / "ray"),
            "--executor",
            "ray",
            "--ray-address",
            ray_cluster.address,
        ],
    )
    assert result.exit_code == 0, result.output
    assert "2 trials simulated" in result.stdout and "ray at" in result.stdout
    local = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "local"), "--workers", "2"])
    assert local.exit_code == 0, local.output
    assert_same_datasets(tmp_path / "local", tmp_path / "ray")
    dataset = TrialDataset.open(tmp_path / "ray")
    sources = [dataset[key].source for key in dataset]
    assert sources == [
        "sim:seed=7;domain=0;eye=0.05,-0.3,0.45;noise=1",
        "sim:seed=7;domain=1;eye=0.05,-0.3,0.45;noise=2",
    ]
    # The noisier domain is another camera: the same drop, other pixels.
    a, b = (dataset[key] for key in dataset)
    assert not np.array_equal(a.pre_rgb, b.pre_rgb)
    assert SimConfig(trials=1, domains=(SimDomain(), SimDomain(None, 2.0))).trials_per_pair == 2


def test_ingestion_on_ray_equals_the_local_pool(
    ray_cluster: RayCluster, tmp_path: Path, object_names: tuple[str, ...]
) -> None:
    folder = tmp_path / "bags"
    make_bag(folder, "065-a_cups#063-f_marbles#1", "ros1", frames(3, seed=1))
    make_bag(folder, "065-a_cups#063-f_marbles#2", "sqlite3", frames(3, seed=2))
    make_bag(folder, "024_bowl#062_dice#1", "mcap", frames(3, seed=3))
    make_bag(folder, "024_bowl#062_dice#2", "ros1", frames(1, seed=4))  # one frame: skipped
    local = ingest_bags([folder], tmp_path / "local", object_names, workers=2)
    remote = ingest_bags([folder], tmp_path / "ray", object_names, executor=_ray(ray_cluster))
    assert sorted(remote.added) == sorted(local.added) and len(local.added) == 3
    assert [s.source for s in remote.skipped] == [s.source for s in local.skipped]
    assert remote.retried == []
    assert_same_datasets(tmp_path / "local", tmp_path / "ray")


def test_experiment_rows_on_ray_equal_the_local_pool(
    ray_cluster: RayCluster, small_trials: Path, ycb_root: Path
) -> None:
    ctx = prepare(ycb_root)
    rows = [row for row in TABLE_II_ROWS if row.label in ("Ego", "Ego+L+V")]
    config = TrainConfig(seeds=(1, 2), epochs=1)
    threads = torch.get_num_threads()
    runs = {
        name: run_egocentric_experiment(
            small_trials, ctx=ctx, config=config, rows=rows, relations=["in"], workers=executor
        ).records
        for name, executor in (("local", 2), ("ray", _ray(ray_cluster)))
    }
    torch.set_num_threads(threads)
    assert runs["local"] == runs["ray"]
    assert len(runs["ray"]) > 2 * len(rows)


def _descendants(root: int) -> list[int]:
    parents: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parents[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = [], [root]
    while frontier:
        pid = frontier.pop()
        children = [child for child, parent in parents.items() if parent == pid]
        found += children
        frontier += children
    return found


def _busy_ray_worker(cluster: RayCluster) -> int | None:
    """A worker process of this cluster running one of our tasks (its title says so)."""
    for pid in _descendants(cluster.head_pid):
        try:
            title = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if title.startswith("ray::_ray_task"):
            return pid
    return None


def test_a_killed_ray_worker_has_its_trial_retried_and_nothing_is_lost_or_doubled(
    ray_cluster: RayCluster, local_sim: Path, tmp_path: Path
) -> None:
    killed: list[int] = []

    def kill_one() -> None:
        deadline = time.monotonic() + 60
        while not killed and time.monotonic() < deadline:
            pid = _busy_ray_worker(ray_cluster)
            if pid is not None:
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
            time.sleep(0.02)

    killer = threading.Thread(target=kill_one)
    killer.start()
    try:
        summary = run_simulation(PAIRS, tmp_path / "ray", CONFIG, executor=_ray(ray_cluster))
    finally:
        killer.join()
    assert killed, "no busy Ray worker was found to kill"
    assert summary.retried and all("Ray worker was lost" in line for line in summary.retried)
    assert summary.added == 6
    assert_same_datasets(local_sim, tmp_path / "ray")  # every trial once, the same bits
    files = sorted(p.name for p in (tmp_path / "ray" / "trials").iterdir())
    assert len(files) == 6 and not [name for name in files if name.endswith(".tmp")]


def test_an_interrupted_ray_run_resumes_locally_and_the_reverse(
    ray_cluster: RayCluster, local_sim: Path, tmp_path: Path
) -> None:
    for first, then in (("ray", "local"), ("local", "ray")):
        out = tmp_path / f"{first}-then-{then}"
        executors = {"ray": _ray(ray_cluster), "local": ExecutorConfig("local", 2)}
        done: list[int] = []

        def stop_after_two(n: int, done: list[int] = done) -> None:
            done.append(n)
            if len(done) == 2:
                raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            run_simulation(PAIRS, out, CONFIG, progress=stop_after_two, executor=executors[first])
        assert len(TrialDataset.open(out)) == 2
        resumed = run_simulation(PAIRS, out, CONFIG, executor=executors[then])
        assert (resumed.added, resumed.already_present) == (4, 2)
        assert_same_datasets(local_sim, out)


def test_physics_prior_and_visibility_on_ray_equal_the_local_run(
    ray_cluster: RayCluster, tmp_path: Path
) -> None:
    from inon.experiments.engine.physics_prior import PriorConfig, physics_prior
    from inon.sim.visibility import measure_visibility

    config = PriorConfig(drops=2)
    pairs = PAIRS[:2]
    local = physics_prior(pairs, config, workers=2, cache_root=tmp_path / "local")
    on_ray = physics_prior(pairs, config, executor=_ray(ray_cluster), cache_root=tmp_path / "ray")
    assert on_ray.counts == local.counts and len(on_ray.counts) == 2
    small = SimConfig(trials=1, width=64, height=48)
    records = measure_visibility(pairs, small, executor=_ray(ray_cluster))
    assert records == measure_visibility(pairs, small, executor=ExecutorConfig("local", 2))
    assert [(r.grasped, r.target) for r in records] == pairs
