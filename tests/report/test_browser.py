"""The HTML report in a real headless browser: the screenshot shows the charts, and the DOM
holds decodable inline images and filled tables."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
from PIL import Image

import browser
from browser import needs_chromium
from inon.report import build_report
from inon.report.figures import OURS_PAPER_PROTOCOL
from reportcases import decode_image, parse

pytestmark = needs_chromium


def chromium(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return browser.chromium(tmp_path, *args, timeout=120)


def test_headless_chromium_renders_the_images_and_tables(
    results_dir: Path, trials_dir: Path, ycb_root: Path, tmp_path: Path
) -> None:
    _, html_path = build_report(results_dir, trials=trials_dir, data_root=ycb_root)
    url = html_path.resolve().as_uri()
    screenshot = tmp_path / "report.png"
    chromium(tmp_path, f"--screenshot={screenshot}", "--window-size=1400,3000", url)
    pixels = np.asarray(Image.open(screenshot).convert("RGB"))
    assert pixels.shape[:2] == (3000, 1400)
    assert pixels.std() > 20  # not blank or uniform
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 200
    # Table II's bar chart is on the first screen: its bars' colour is only in the figures.
    bar = np.array([int(OURS_PAPER_PROTOCOL[i : i + 2], 16) for i in (1, 3, 5)])
    assert (np.abs(pixels.astype(int) - bar).sum(axis=-1) < 12).sum() > 2000

    dom = chromium(tmp_path, "--dump-dom", url).stdout
    parser = parse(dom)
    assert len(parser.images) >= 10
    for uri in parser.images:
        assert decode_image(uri).width > 10
    assert len(parser.rows_per_table) >= 6 and min(parser.rows_per_table) >= 2
    assert "Table III — where the object data changes the answer" in dom
