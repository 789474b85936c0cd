"""Importing the simulator prints nothing (pybullet's build-time banner included), in a fresh
process as each worker of a parallel stage is, while what is printed after it still shows."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src"


def test_a_process_importing_the_simulator_prints_nothing() -> None:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    code = "import inon.sim.scene, inon.sim.camera, inon.sim.visibility; print('after')"
    found = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert found.stdout == "after\n"
    assert found.stderr == ""


def test_plain_pybullet_would_print_its_banner() -> None:
    # The check above can fail: pybullet itself does print (to stdout or stderr by build).
    found = subprocess.run(
        [sys.executable, "-c", "import pybullet"], capture_output=True, text=True, check=True
    )
    assert "pybullet build time" in found.stdout + found.stderr
