"""The review page `/review` in a real headless Chromium (driven over DevTools), on a real
service with its token and a real store of kept answers: the token is asked once and kept in
the tab's sessionStorage; a key press (y / n / s, arrows) or a click writes the label into the
store at once."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from browser import needs_chromium
from devtools import Browser
from inon.client import InonClient
from inon.predict import Predictor
from inon.serve.app import create_app
from inon.serve.keeper import Keeper
from inon.serve.kept import KeptStore
from servecases import GRASPED, TOKEN, random_scans, running

pytestmark = needs_chromium
CONTAINER, FLAT = "065-a_cups", "055_baseball"


@pytest.fixture()
def reviewed(
    predictor: Predictor, served_model: Path, tmp_path: Path
) -> Iterator[tuple[str, KeptStore, list[str]]]:
    """A service with a token and three kept answers (ids oldest first)."""
    store = KeptStore(tmp_path / "kept")
    app = create_app(
        predictor, model_dir=served_model, token=TOKEN, keeper=Keeper(store, "sha256:test")
    )
    with running(app) as url, InonClient(url, token=TOKEN) as client:
        ids = []
        for seed, target in ((1, CONTAINER), (2, FLAT), (3, CONTAINER)):
            pre, post = random_scans(seed)
            ids.append(client.predict(pre, post, grasped=GRASPED, target=target)["kept"])
        yield url, store, ids
    store.close()


def open_review(browser: Browser, url: str) -> None:
    browser.open(f"{url}/review")
    browser.wait_for("!document.getElementById('token-form').hidden")  # 401: asks once
    browser.evaluate(
        f"document.getElementById('token-input').value = {TOKEN!r};"
        "document.getElementById('token-form').requestSubmit(); true"
    )
    browser.wait_for("document.getElementById('list').dataset.state === 'ready'")


def written(browser: Browser, count: int) -> None:
    browser.wait_for(f"window.inonReview.timings.length >= {count}")


def labels(store: KeptStore, answer_id: str) -> tuple[Any, Any, bool]:
    kept = store.get(answer_id)
    return kept.label_in, kept.label_on, kept.skipped


def test_a_key_press_writes_the_label(
    reviewed: tuple[str, KeptStore, list[str]], tmp_path: Path
) -> None:
    url, store, (oldest, flat, newest) = reviewed
    with Browser(tmp_path / "profile") as browser:
        open_review(browser, url)
        assert browser.evaluate("sessionStorage.getItem('inon-token')") == TOKEN
        assert TOKEN not in browser.evaluate("location.href")
        shown = browser.evaluate("[...document.querySelectorAll('.item')].map((e) => e.dataset.id)")
        assert shown == [newest, flat, oldest]  # newest first
        current = "document.querySelector('.question.current').id"
        assert browser.evaluate(current) == f"q-{newest}-in"
        assert (
            browser.evaluate(
                f"document.querySelectorAll('#kept-{newest} img[src^=\"data:image/png\"]').length"
            )
            == 2
        )

        browser.press("y")  # the newest answer landed IN
        written(browser, 1)
        assert labels(store, newest) == (1, None, False)
        browser.press("n")  # ... and not ON
        written(browser, 2)
        assert labels(store, newest) == (1, 0, False)
        # The baseball is no container: its one question is ON.
        assert browser.evaluate(current) == f"q-{flat}-on"
        browser.press("s")
        written(browser, 3)
        assert labels(store, flat) == (None, None, True)
        assert browser.evaluate(current) == f"q-{oldest}-in"
        browser.press("ArrowDown")  # to the oldest's ON, then back up to its IN
        browser.press("ArrowUp")
        browser.press("ArrowRight")
        assert browser.evaluate(current) == f"q-{oldest}-on"
        browser.press("y")
        written(browser, 4)
        assert labels(store, oldest) == (None, 1, False)

        # One click does what one key does.
        box = browser.evaluate(
            f"(() => {{ const r = document.querySelector('#q-{oldest}-in button.no')"
            ".getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; })()"
        )
        for kind in ("mousePressed", "mouseReleased"):
            browser.call(
                "Input.dispatchMouseEvent",
                session=True,
                type=kind,
                x=box[0],
                y=box[1],
                button="left",
                clickCount=1,
            )
        written(browser, 5)
        assert labels(store, oldest) == (0, 1, False)
        assert browser.evaluate(f"document.getElementById('q-{oldest}-in').dataset.saved") == (
            "saved"
        )

        # Opened again in the same tab: the marks are shown as written, no token asked.
        browser.open(f"{url}/review")
        browser.wait_for("document.getElementById('list').dataset.state === 'ready'")
        assert browser.evaluate(f"document.getElementById('q-{newest}-on').dataset.truth") == "no"
        assert browser.evaluate("document.getElementById('token-form').hidden")
