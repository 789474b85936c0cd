"""A folder nobody can write into, root included (tests run as root in CI): `chattr +i`
makes a directory immutable, which even root cannot write; other users get chmod 0555."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest


@contextlib.contextmanager
def read_only(folder: Path) -> Iterator[Path]:
    """Every directory under `folder` (itself included) read-only for the duration."""
    folders = [folder, *(p for p in folder.rglob("*") if p.is_dir())]
    if os.geteuid() != 0:
        for path in folders:
            path.chmod(0o555)
        try:
            yield folder
        finally:
            for path in folders:
                path.chmod(0o755)
        return
    chattr = shutil.which("chattr")
    if chattr is None:
        pytest.skip("running as root without chattr: no way to make a folder read-only")
    done = []
    try:
        for path in folders:
            if subprocess.run([chattr, "+i", str(path)], capture_output=True).returncode:
                pytest.skip(f"this filesystem has no immutable attribute ({path})")
            done.append(path)
        yield folder
    finally:
        for path in done:
            subprocess.run([chattr, "-i", str(path)], capture_output=True)
