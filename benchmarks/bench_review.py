"""Labelling kept answers on `/review` by keyboard, in a real headless Chromium: how long each
key takes from the press to the label written in the store (the page's own clock: from the
keydown to the POST's answer applied), and the whole run.

Starts `inon serve` (its own process, a token, --keep into a fresh folder, a fresh M_ego+obj
model as bench_serve.py makes), keeps --answers answers (random 64x48 scans, targets drawn from
containers and non-containers), then opens /review, enters the token once and answers every
question with y or n (drawn at random), one key at a time, each after the last was written, as
an operator does. Checks at the end that the store holds every label the keys gave.

    .venv/bin/python benchmarks/bench_review.py [--answers 100] [--root DIR]
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from bench_serve import fresh_model, scans, serving  # noqa: E402
from devtools import Browser  # noqa: E402
from inon.client import InonClient  # noqa: E402
from inon.serve.kept import KeptStore  # noqa: E402

TOKEN = "a-benchmark-token-of-32-chars-xx"
GRASPED = "063-f_marbles"
TARGETS = ("065-a_cups", "024_bowl", "055_baseball", "029_plate", "003_cracker_box")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--answers", type=int, default=100)
    parser.add_argument("--root", type=Path, default=None, help="the paper's data directory")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory(prefix="inon-bench-review-") as folder:
        work = Path(folder)
        model = fresh_model(work, args.root)
        keep = work / "kept"
        os.environ["INON_SERVE_TOKEN"] = TOKEN
        with serving(model, args.root, "--keep", str(keep), "--no-samples") as (url, _):
            with InonClient(url, token=TOKEN) as client:
                for number in range(args.answers):
                    pre, post = scans("64x48", seed=number)
                    client.predict(pre, post, grasped=GRASPED, target=rng.choice(TARGETS))
            with Browser(work / "profile") as browser:
                started = time.perf_counter()
                browser.open(f"{url}/review")
                browser.wait_for("!document.getElementById('token-form').hidden")
                browser.evaluate(
                    f"document.getElementById('token-input').value = {TOKEN!r};"
                    "document.getElementById('token-form').requestSubmit(); true"
                )
                browser.wait_for("document.getElementById('list').dataset.state === 'ready'")
                loaded = time.perf_counter() - started
                questions = browser.evaluate("window.inonReview.questions.length")
                given: dict[tuple[str, str], bool] = {}
                keys_started = time.perf_counter()
                round_trips = []
                for number in range(questions):
                    entry = browser.evaluate(
                        "(() => { const q = window.inonReview.questions[window.inonReview."
                        "cursor]; return [q.item.id, q.relation]; })()"
                    )
                    value = rng.random() < 0.5
                    pressed = time.perf_counter()
                    browser.press("y" if value else "n")
                    browser.wait_for(f"window.inonReview.timings.length >= {number + 1}")
                    round_trips.append(time.perf_counter() - pressed)
                    given[(entry[0], entry[1])] = value
                keys_wall = time.perf_counter() - keys_started
                page_ms = browser.evaluate("window.inonReview.timings")
                # The floor on this machine now: a bare fetch from the same page.
                bare = browser.evaluate(
                    "(async () => { const out = []; for (let i = 0; i < 30; i++) { const t = "
                    "performance.now(); await (await fetch('/v1/health')).json(); "
                    "out.push(performance.now() - t); } return out; })()"
                )
                # The label POST alone, without the page's drawing.
                posts = browser.evaluate(
                    "(async () => { const out = []; const id = window.inonReview.items[0].id; "
                    "const token = sessionStorage.getItem('inon-token'); "
                    "for (let i = 0; i < 30; i++) { const t = performance.now(); "
                    "await (await fetch(`/v1/kept/${id}/label`, {method: 'POST', headers: "
                    "{'content-type': 'application/json', authorization: `Bearer ${token}`}, "
                    "body: JSON.stringify({skip: false})})).json(); "
                    "out.push(performance.now() - t); } return out; })()"
                )
        with KeptStore(keep) as store:
            wrong = 0
            for (answer_id, relation), value in given.items():
                kept = store.get(answer_id)
                label = kept.label_in if relation == "in" else kept.label_on
                wrong += label != int(value)
            labelled = len(store.labelled())
    ordered = sorted(page_ms)
    trips = sorted(1000 * t for t in round_trips)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    print(f"{args.answers} kept answers, {questions} questions (IN for container targets, ON)")
    print(f"page loaded with its {args.answers} answers and thumbnails in {loaded:.2f} s")
    print(
        f"key -> label written (page's clock): p50 {statistics.median(ordered):.1f} ms, "
        f"p99 {ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]:.1f} ms, "
        f"max {ordered[-1]:.1f} ms; {sum(t >= 100 for t in ordered)} of {len(ordered)} "
        "at 100 ms or more"
    )
    print(
        f"a bare GET /v1/health from the same page: p50 {statistics.median(bare):.1f} ms "
        f"(the machine's floor at this load); a bare label POST: p50 "
        f"{statistics.median(posts):.1f} ms"
    )
    print(
        f"key -> label seen written (driver's clock, DevTools round trips included): p50 "
        f"{statistics.median(trips):.1f} ms, max {trips[-1]:.1f} ms"
    )
    print(
        f"all {questions} keys in {keys_wall:.1f} s of machine time; {labelled} answers "
        f"labelled in the store, {wrong} label(s) differing from the keys"
    )
    sys.exit(1 if wrong or labelled != args.answers else 0)


if __name__ == "__main__":
    main()
