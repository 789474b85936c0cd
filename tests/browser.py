"""Headless Chromium for the tests that look at a page as a browser draws it (the HTML report,
the page of `inon serve`): Debian's chromium, a fresh profile per run, no network of its own."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Debian chromium is not installed (apt-get install -y chromium)"
)


def chromium(
    tmp_path: Path, *args: str, virtual_time_ms: int | None = None, timeout: float = 180
) -> subprocess.CompletedProcess[str]:
    """Run headless Chromium once with `args` (e.g. --dump-dom URL) in a new profile under
    `tmp_path`. virtual_time_ms: let the page's own timers and fetches run that long in
    virtual time before the DOM is dumped or the screenshot taken."""
    profile = tmp_path / f"profile-{len(list(tmp_path.glob('profile-*')))}"
    budget = [] if virtual_time_ms is None else [f"--virtual-time-budget={virtual_time_ms}"]
    return subprocess.run(
        [CHROMIUM or "chromium", *FLAGS, *budget, f"--user-data-dir={profile}", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=True,
    )
