"""`make` finds a Python 3.11 by itself (python3.11, python3 when it is 3.11, uv) or stops
with one line that says what to install."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAKE = shutil.which("make") or "make"


def _make(path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [MAKE, "-C", str(REPO), *args],
        capture_output=True,
        text=True,
        env={"PATH": str(path), "HOME": os.environ.get("HOME", "/")},
    )


def test_without_any_python_311_make_says_what_to_install(tmp_path: Path) -> None:
    result = _make(tmp_path, "venv", f"VENV={tmp_path / 'venv'}")
    assert result.returncode != 0
    assert "inon needs Python 3.11" in result.stderr and "install python3.11" in result.stderr
    assert "command not found" not in result.stderr
    assert not (tmp_path / "venv").exists()


def test_python3_is_used_when_it_is_311(tmp_path: Path) -> None:
    # the 3.11 interpreter this venv was made from (a private name typeshed does not list)
    real = Path(sys._base_executable).resolve()  # type: ignore[attr-defined]
    (tmp_path / "python3").symlink_to(real)
    result = _make(tmp_path, "-n", "venv", f"VENV={tmp_path / 'venv'}")
    assert result.returncode == 0, result.stderr
    assert f"{tmp_path / 'python3'} -m venv" in result.stdout
