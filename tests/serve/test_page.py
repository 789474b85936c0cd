"""The page at `/` in a real headless Chromium: a link that picks a simulated sample trial and
asks at once shows the verdict `inon predict` gives for the same scan files, and the colour and
depth change images (DOM); the screenshot shows the page drawn, verdict colours included."""

from __future__ import annotations

import base64
import io
import json
import re
import subprocess
from collections.abc import Iterator
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import browser
from browser import needs_chromium
from inon.client import InonClient
from inon.predict import Predictor
from inon.serve.app import create_app
from inon.serve.samples import SampleTrials
from servecases import GRASPED, TARGET, cli_predict_files, running
from targetcases import fresh_attention_model

pytestmark = needs_chromium
ABSTAIN_BORDER = (0x9A, 0x67, 0x00)
YES_BORDER = (0x1A, 0x7F, 0x37)
NO_BORDER = (0xB4, 0x23, 0x18)
LOOKED_BORDER = (0x00, 0xD0, 0xFF)  # style.css .looked


def chromium(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    # Virtual time runs until the page's fetches (simulation, prediction) are done.
    return browser.chromium(tmp_path, *args, virtual_time_ms=60000)


class Elements(HTMLParser):
    """Text and attributes of the elements that have an id."""

    def __init__(self) -> None:
        super().__init__()
        self.attrs: dict[str, dict[str, str]] = {}
        self.text: dict[str, str] = {}
        self._open: list[str | None] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = {k: v or "" for k, v in attrs}
        element_id = values.get("id")
        if element_id:
            self.attrs[element_id] = values
            self.text.setdefault(element_id, "")
        if tag not in ("img", "input", "br", "meta", "link"):
            self._open.append(element_id)

    def handle_endtag(self, tag: str) -> None:
        if tag not in ("img", "input", "br", "meta", "link") and self._open:
            self._open.pop()

    def handle_data(self, data: str) -> None:
        for element_id in self._open:
            if element_id:
                self.text[element_id] += data


@pytest.fixture(scope="module")
def page_service(predictor: Predictor, served_model: Path, ycb_root: Path) -> Iterator[str]:
    samples = SampleTrials(root=ycb_root)
    with running(create_app(predictor, model_dir=served_model, samples=samples)) as url:
        yield url
    samples.close()


def test_the_page_shows_the_verdict_of_inon_predict_and_the_change_images(
    page_service: str, served_model: Path, ycb_root: Path, tmp_path: Path
) -> None:
    # What the page will be given: the sample's files, as the service hands them out.
    with InonClient(page_service) as client:
        status, body = client.request(
            "GET", f"/v1/samples/trial?grasped={GRASPED}&target={TARGET}&trial=2"
        )
    assert status == 200
    sample = json.loads(body)
    paths = {}
    for field, uri in sample["files"].items():
        paths[field] = tmp_path / f"{field}.png"
        paths[field].write_bytes(base64.b64decode(uri.split(",", 1)[1]))
    expected = cli_predict_files(served_model, ycb_root, paths, min_confidence=0.8)

    url = f"{page_service}/?sample={GRASPED},{TARGET}&trial=2&predict=1"
    dom = chromium(tmp_path, "--dump-dom", url).stdout
    page = Elements()
    page.feed(dom)
    assert page.attrs["status"].get("data-state") == "done", page.text.get("error")
    assert "hidden" not in page.attrs["answer"]
    for relation in ("in", "on"):
        shown = page.text[f"p-{relation}"]
        assert re.search(rf"P\({relation}\) = {expected[f'p_{relation}']:.3f}", shown), shown
        assert page.text[f"decision-{relation}"] == expected["decision"][relation]
    assert "Ego+L+V" in page.text["model-line"]
    for image in ("img-pre", "img-post", "img-color-change", "img-depth-change"):
        src = page.attrs[image]["src"]
        assert src.startswith("data:image/png;base64,")
        picture = Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1])))
        assert picture.size == (320, 240)
    change = np.asarray(
        Image.open(io.BytesIO(base64.b64decode(page.attrs["img-depth-change"]["src"][22:])))
    )
    assert change.std() > 5  # the drop shows: not a uniform picture
    answer_json = json.loads(page.text["answer-json"])
    assert answer_json == expected

    screenshot = tmp_path / "page.png"
    chromium(tmp_path, f"--screenshot={screenshot}", "--window-size=1200,1600", url)
    pixels = np.asarray(Image.open(screenshot).convert("RGB")).astype(int)
    assert pixels.shape[:2] == (1600, 1200) and pixels.std() > 20
    borders = {"abstain": ABSTAIN_BORDER, "yes": YES_BORDER, "no": NO_BORDER}
    for relation in ("in", "on"):
        color = np.array(borders[expected["decision"][relation]])
        assert (np.abs(pixels - color).sum(axis=-1) < 30).sum() > 500  # the verdict's box


def test_the_page_reports_a_bad_request_in_one_line(page_service: str, tmp_path: Path) -> None:
    url = f"{page_service}/?sample={GRASPED},no-such-object&predict=1"
    page = Elements()
    page.feed(chromium(tmp_path, "--dump-dom", url).stdout)
    assert "unknown object name 'no-such-object'" in page.text["error"]
    assert "hidden" not in page.attrs["error"] and "hidden" in page.attrs["answer"]


@pytest.fixture(scope="module")
def attention_page(
    tmp_path_factory: pytest.TempPathFactory, ycb_root: Path
) -> Iterator[tuple[str, Predictor]]:
    """The page of a fresh M_att (where it looks does not depend on its weights)."""
    folder = fresh_attention_model(tmp_path_factory.mktemp("page-attention") / "model")
    attention = Predictor.load(folder, root=ycb_root)
    samples = SampleTrials(root=ycb_root)
    with running(create_app(attention, model_dir=folder, samples=samples)) as url:
        yield url, attention
    samples.close()


def test_the_page_draws_the_box_the_detector_looked_at(
    attention_page: tuple[str, Predictor], tmp_path: Path
) -> None:
    service, _ = attention_page
    found_url = f"{service}/?sample={GRASPED},{TARGET}&trial=1&predict=1"
    page = Elements()
    page.feed(chromium(tmp_path, "--dump-dom", found_url).stdout)
    assert page.attrs["status"].get("data-state") == "done", page.text.get("error")
    looked = json.loads(page.text["answer-json"])["looked_at"]
    assert looked["source"] == "found"
    width, height = looked["image_size"]
    u0, v0, u1, v1 = looked["box"]
    for which in ("pre", "post"):
        style = page.attrs[f"box-{which}"]["style"]
        for name, value in (
            ("left", 100 * u0 / width),
            ("top", 100 * v0 / height),
            ("width", 100 * (u1 - u0) / width),
            ("height", 100 * (v1 - v0) / height),
        ):
            shown = re.search(rf"(?<![-\w]){name}: ([\d.]+)%", style)
            assert shown and float(shown.group(1)) == pytest.approx(value, abs=0.01), style
    assert f"looked at {u0},{v0} to {u1},{v1}" in page.text["looked-note"]

    # A target pixel in the link is sent as the target location: the box is then "given".
    u, v = (u0 + u1) // 2, (v0 + v1) // 2
    given_url = f"{found_url}&target_pixel={u},{v}"
    page = Elements()
    page.feed(chromium(tmp_path, "--dump-dom", given_url).stdout)
    answer = json.loads(page.text["answer-json"])
    assert answer["looked_at"]["source"] == "given"
    assert answer["target_location"]["pixel"] == [u, v]
    assert "at the target location given" in page.text["looked-note"]

    screenshot = tmp_path / "box.png"
    chromium(tmp_path, f"--screenshot={screenshot}", "--window-size=1200,1600", found_url)
    pixels = np.asarray(Image.open(screenshot).convert("RGB")).astype(int)
    cyan = np.abs(pixels - np.array(LOOKED_BORDER)).sum(axis=-1) < 40
    rows, cols = np.nonzero(cyan)
    assert len(rows) > 400  # the box's border, drawn on both images
    # each image shows the box's outline: as wide as the box's share of the 240-pixel image
    drawn = cols.max() - cols.min()
    assert drawn > 240 + 240 * (u1 - u0) / width  # over the pre and the post picture
