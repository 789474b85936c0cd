"""The executor interface with its local backend: same results inline and in processes, the
worker state built once per worker, a worker that dies has its task run again."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from ctrlc import sigint_default
from inon.parallel import ExecutorConfig, ExecutorError, TaskRun, run_tasks
from inon.sim.runner import SimConfig, run_simulation
from inon.trials import TrialDataset


def _square(offset: int, item: int) -> tuple[int, int]:
    return item * item + offset, os.getpid()


def _die_once(marker_dir: str, item: int) -> int:
    """Kills its own worker process the first time it sees item 3 (a real dead worker)."""
    marker = Path(marker_dir) / f"{item}.seen"
    if item == 3 and not marker.exists():
        marker.write_text("x")
        os.kill(os.getpid(), 9)
    return item * 10


def _fail(_state: None, item: int) -> int:
    if item == 2:
        raise ValueError(f"bad item {item}")
    return item


def _setup(value: int) -> int:
    return value


def _results(run: TaskRun[Any]) -> dict[int, Any]:
    return {result.index: result.value for result in run}


def test_inline_and_processes_give_the_same_results_and_setup_runs_per_worker() -> None:
    items = list(range(12))
    inline = _results(run_tasks(_square, items, ExecutorConfig(), setup=_setup, setup_args=(5,)))
    pooled = _results(
        run_tasks(_square, items, ExecutorConfig("local", 2), setup=_setup, setup_args=(5,))
    )
    assert {i: v[0] for i, v in inline.items()} == {i: v[0] for i, v in pooled.items()}
    assert {i: v[0] for i, v in inline.items()} == {i: i * i + 5 for i in items}
    assert {v[1] for v in inline.values()} == {os.getpid()}
    assert os.getpid() not in {v[1] for v in pooled.values()}


def test_a_killed_local_worker_has_its_task_retried(tmp_path: Path) -> None:
    run = run_tasks(
        _die_once,
        list(range(8)),
        ExecutorConfig("local", 2),
        setup=str,
        setup_args=(str(tmp_path),),
        label=lambda item: f"item {item}",
    )
    assert _results(run) == {i: i * 10 for i in range(8)}
    assert "item 3" in [task.label for task in run.retried]
    assert not run.lost


def test_a_task_that_raises_is_not_retried_and_the_error_reaches_the_caller() -> None:
    with pytest.raises(ValueError, match="bad item 2"):
        _results(run_tasks(_fail, [0, 1, 2, 3], ExecutorConfig("local", 2)))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"kind": "spark"}, "--executor must be one of local, ray"),
        ({"workers": 0}, "--workers must be at least 1"),
        ({"address": "127.0.0.1:6379"}, "--ray-address needs --executor ray"),
    ],
)
def test_bad_settings_are_one_clear_error(kwargs: dict, message: str) -> None:
    with pytest.raises(ExecutorError, match=message):
        ExecutorConfig(**kwargs)


def test_the_local_executor_does_not_import_ray(tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "from inon.sim.runner import SimConfig, run_simulation\n"
        f"run_simulation([('062_dice', '065-h_cups')], {str(tmp_path / 'ds')!r},"
        " SimConfig(trials=1), workers=1)\n"
        "assert 'ray' not in sys.modules, 'ray was imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_ctrl_c_stops_a_local_run_at_once_and_the_rerun_resumes(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("062_dice,065-h_cups\n077_rubiks_cube,024_bowl\n")
    command = [str(Path(sys.executable).with_name("inon")), "sim", "run", "--pairs", str(pairs)]
    command += ["--trials", "3", "--workers", "2", "--out", str(out)]
    # SIGINT's default in the child, even when this test run inherited it ignored (nohup)
    run = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, preexec_fn=sigint_default
    )
    deadline = time.monotonic() + 300
    while not list(out.glob("trials/*.npz")):
        assert run.poll() is None and time.monotonic() < deadline, "no trial was written"
        time.sleep(0.1)
    run.send_signal(signal.SIGINT)  # to the driver alone: it stops its workers itself
    run.wait(timeout=60)
    assert run.returncode != 0
    written = len(TrialDataset.open(out))
    assert 1 <= written < 6  # what was finished is indexed
    chosen = [(line.split(",")[0], line.split(",")[1]) for line in pairs.read_text().split()]
    summary = run_simulation(chosen, out, SimConfig(trials=3), workers=2)
    assert (summary.added, summary.already_present) == (6 - written, written)
