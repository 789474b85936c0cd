"""Scans for the service tests: trials of the real simulator, written as the files a camera
driver gives (colour PNG, depth 16-bit PNG in millimetres) or as .npy arrays."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import uvicorn
from fastapi import FastAPI
from typer.testing import CliRunner

from inon.cli import app as inon_cli
from inon.predict import Scan
from inon.serve.cli import bind_socket
from inon.serve.samples import depth_millimetres, png_bytes
from inon.sim.runner import SimConfig, TrialSimulator
from inon.trials import Trial

GRASPED, TARGET = "063-f_marbles", "065-a_cups"
TOKEN = "a-test-token-of-32-characters-xx"


@contextmanager
def running(app: FastAPI) -> Iterator[str]:
    """Serve `app` with uvicorn on a free port of 127.0.0.1; yields its URL."""
    sock = bind_socket("127.0.0.1", 0)
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("uvicorn did not start")
        time.sleep(0.01)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        sock.close()


def simulated(grasped: str, target: str, *, full_res: bool, trial: int = 0) -> Trial:
    with TrialSimulator(SimConfig(trials=1, full_res=full_res)) as simulator:
        result, _ = simulator.simulate(grasped, target, trial)
    return result


def write_scan_files(trial: Trial, folder: Path) -> dict[str, Path]:
    """pre_color.png, pre_depth.png (16-bit mm), post_color.png, post_depth.png."""
    folder.mkdir(parents=True, exist_ok=True)
    files = {
        "pre_color": png_bytes(trial.pre_rgb),
        "pre_depth": png_bytes(depth_millimetres(trial.pre_depth)),
        "post_color": png_bytes(trial.post_rgb),
        "post_depth": png_bytes(depth_millimetres(trial.post_depth)),
    }
    paths = {}
    for name, data in files.items():
        paths[name] = folder / f"{name}.png"
        paths[name].write_bytes(data)
    return paths


def scans_of(trial: Trial) -> tuple[Scan, Scan]:
    return Scan(trial.pre_rgb, trial.pre_depth), Scan(trial.post_rgb, trial.post_depth)


def cli_predict(arguments: list[str]) -> dict[str, Any]:
    """What `inon predict ARGUMENTS` prints, parsed (the real command line, in process)."""
    result = CliRunner().invoke(inon_cli, ["predict", *arguments])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def cli_predict_files(
    model: Path, root: Path, paths: dict[str, Path], *, min_confidence: float | None = None
) -> dict[str, Any]:
    arguments = [
        "--model",
        str(model),
        "--root",
        str(root),
        "--grasped",
        GRASPED,
        "--target",
        TARGET,
        "--pre",
        str(paths["pre_color"]),
        "--pre",
        str(paths["pre_depth"]),
        "--post",
        str(paths["post_color"]),
        "--post",
        str(paths["post_depth"]),
    ]
    if min_confidence is not None:
        arguments += ["--min-confidence", str(min_confidence)]
    return cli_predict(arguments)


def random_scans(seed: int, height: int = 48, width: int = 64) -> tuple[Scan, Scan]:
    rng = np.random.default_rng(seed)
    scans = []
    for _ in range(2):
        depth = rng.uniform(0.45, 0.9, size=(height, width)).astype(np.float32)
        depth[rng.random((height, width)) < 0.05] = np.nan
        scans.append(Scan(rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8), depth))
    return scans[0], scans[1]


def image_message(array: np.ndarray, stamp: float, encoding: str) -> SimpleNamespace:
    """A sensor_msgs/Image's fields (what the node reads), without ROS."""
    return SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(secs=int(stamp), nsecs=int(stamp % 1 * 1e9))),
        height=array.shape[0],
        width=array.shape[1],
        encoding=encoding,
        is_bigendian=0,
        step=array.shape[1] * array.itemsize * (array.shape[2] if array.ndim == 3 else 1),
        data=np.ascontiguousarray(array).tobytes(),
    )
