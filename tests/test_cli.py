"""The `inon` command itself: fast to start, and Ctrl-C at any moment is one line, exit 130."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ctrlc import sigint_default
from inon.cli import COMMANDS
from inon.trials import TrialDataset

INON = Path(sys.executable).with_name("inon")
HEAVY = (
    "torch",
    "numpy",
    "rosbags",
    "pybullet",
    "matplotlib",
    "PIL",
    "safetensors",
    "scipy",
    "fastapi",
    "uvicorn",
    "ray",
)


def test_help_imports_no_stage_and_takes_well_under_half_a_second() -> None:
    code = (
        "import sys\nfrom inon.cli import app\n"
        "try:\n    app(['--help'])\nexcept SystemExit:\n    pass\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().endswith("[]"), out.stdout[-300:]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run([str(INON), "--help"], capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert result.returncode == 0 and "trials" in result.stdout
    # CPU time, not wall time: this machine is shared, and waiting for a core is not inon's.
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    assert cpu < 0.5, f"inon --help took {cpu:.2f} s of CPU"


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_s_help_imports_no_heavy_library(name: str) -> None:
    """`inon NAME --help` and `inon NAME SUB --help` for every sub-command: none imports torch,
    numpy, PIL, ... (before, `inon experiment --help` imported torch, 2.8 s of CPU, and
    `inon predict --help` torch and numpy)."""
    code = (
        "import sys\nfrom inon.cli import app, load_command\n"
        f"name = {name!r}\n"
        "subs = list(getattr(load_command(name), 'commands', {}))\n"
        "for args in [[name], *([name, sub] for sub in subs)]:\n"
        "    try:\n        app([*args, '--help'])\n    except SystemExit:\n        pass\n"
        f"print('HEAVY', sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.count("Usage") >= 1, out.stdout[-300:]
    assert out.stdout.strip().endswith("HEAVY []"), out.stdout[-300:]


def _interrupt(args: list[str], after_s: float, cwd: Path) -> subprocess.CompletedProcess[str]:
    # Its own process group, signalled as a whole: what a terminal's Ctrl-C does.
    process = subprocess.Popen(
        [str(INON), *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=sigint_default,  # a terminal's Ctrl-C, even in a run started with nohup
    )
    time.sleep(after_s)
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


@pytest.mark.parametrize("after_s", [0.8, 2.5, 8.0])
def test_ctrl_c_at_any_moment_is_one_line_and_exit_130(tmp_path: Path, after_s: float) -> None:
    """Early (while importing), while the workers start, and while they simulate."""
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("063-d_marbles,065-h_cups\n062_dice,002_master_chef_can\n")
    out = tmp_path / "ds"
    args = ["sim", "run", "--pairs", str(pairs), "--trials", "200", "--workers", "2"]
    result = _interrupt([*args, "--out", str(out)], after_s, tmp_path)
    assert result.returncode == 130, result.stderr[-2000:]
    assert "Traceback" not in result.stderr, result.stderr[-2000:]
    # pybullet prints its build time on import, in every process; nothing else may be there.
    lines = [
        line
        for line in result.stderr.splitlines()
        if line.strip() and not line.startswith("pybullet build time")
    ]
    assert lines == ["inon: interrupted"], result.stderr[-2000:]
    if (out / "index.json").exists():  # whatever was finished is indexed and readable
        assert TrialDataset.open(out).verify().ok


def test_a_python_warning_is_one_line_and_an_expected_pillow_one_is_silenced(
    tmp_path: Path, ycb_root: Path
) -> None:
    code = (
        "import warnings\nfrom inon.cli import InonApp\napp = InonApp()\n"
        "@app.command()\ndef go() -> None:\n"
        "    warnings.warn('something\\n  odd', UserWarning)\n"
        "app([])\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.stderr == "warning: something odd\n", done.stderr

    from PIL import Image

    photo = tmp_path / "palette.png"
    image = Image.new("P", (32, 32))
    image.putpalette([i % 256 for i in range(768)])
    image.save(photo, transparency=bytes(range(256)))  # Pillow warns converting it to RGB
    done = subprocess.run(
        [str(INON), "objects", "add", "palette_thing", "--photo", str(photo), "--describe"]
        + ["red block", "--no-embed", "--registry", str(tmp_path / "r"), "--root", str(ycb_root)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "arn" not in done.stderr, done.stderr  # neither "warning:" nor "UserWarning"
