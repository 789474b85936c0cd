"""A real Ray cluster on 127.0.0.1: `ray start --head` with 2 CPUs and a small object store,
stopped (with everything it started) when the context ends."""

from __future__ import annotations

import contextlib
import importlib.util
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

RAY_CPUS = 2
OBJECT_STORE_BYTES = 80 * 1024 * 1024
START_TIMEOUT_S = 120.0


@dataclass(frozen=True)
class RayCluster:
    address: str
    head_pid: int  # the `ray start --head --block` process: every Ray process descends from it


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _ray_cli() -> list[str]:
    """The `ray` command of this Python (its console script, else the module it runs)."""
    path = Path(sys.executable).with_name("ray")
    if path.exists():
        return [str(path)]
    if importlib.util.find_spec("ray") is None:
        pytest.fail("Ray is missing: install inon[ray] (make venv does)")
    return [sys.executable, "-m", "ray.scripts.scripts"]


def _reachable(port: int) -> bool:
    with socket.socket() as sock:
        sock.settimeout(0.5)
        return sock.connect_ex(("127.0.0.1", port)) == 0


@contextlib.contextmanager
def ray_head() -> Iterator[RayCluster]:
    port = _free_port()
    # A short private temp dir (Ray's socket paths must stay short) so that the cluster of one
    # test run never meets another's; --block keeps `ray start` in the foreground, and ending
    # it stops the processes it started (`ray stop` would stop every cluster on the machine).
    temp_dir = tempfile.mkdtemp(prefix="inon-ray-", dir="/tmp")
    command = [
        *_ray_cli(),
        "start",
        "--head",
        "--block",
        "--node-ip-address=127.0.0.1",
        f"--port={port}",
        f"--num-cpus={RAY_CPUS}",
        f"--object-store-memory={OBJECT_STORE_BYTES}",
        "--include-dashboard=false",
        "--disable-usage-stats",
        f"--temp-dir={temp_dir}",
    ]
    log = open(Path(temp_dir) / "ray-start.log", "wb")  # noqa: SIM115 (closed below)
    # Token authentication, as Ray does by default, with a token of this cluster's own, given
    # to the drivers of this process (connecting to an address, Ray reads the mode from the
    # environment).
    auth = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    env = os.environ | auth | {"RAY_USAGE_STATS_ENABLED": "0"}
    saved = {name: os.environ.get(name) for name in auth}
    os.environ.update(auth)
    head = subprocess.Popen(
        command, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True
    )
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not _reachable(port):
            if head.poll() is not None or time.monotonic() > deadline:
                log.flush()
                output = (Path(temp_dir) / "ray-start.log").read_text(errors="replace")
                pytest.fail(f"ray start --head did not come up:\n{output[-3000:]}")
            time.sleep(0.5)
        yield RayCluster(f"127.0.0.1:{port}", head.pid)
    finally:
        head.send_signal(signal.SIGTERM)
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait()
        with contextlib.suppress(ProcessLookupError):  # anything left of its process group
            os.killpg(head.pid, signal.SIGKILL)
        log.close()
        shutil.rmtree(temp_dir, ignore_errors=True)
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
