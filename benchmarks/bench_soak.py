"""A soak of `inon serve` over loopback: --requests requests (default 10,000) from 8 clients,
one in ten a bad upload of some kind. Counts 5xx answers (must be 0), bad uploads not answered
with a 4xx, and good answers that differ from `inon predict`'s; samples the server's memory
every 500 requests (flat = no growth after the warm-up).

Good requests cycle through 40 different trials (64x48 and 640x480 scans, several object
pairs). The expected answer of each is `Predictor.answer` in this process, the code `inon
predict` runs; the first three are also checked against the real `inon predict` command.

    .venv/bin/python benchmarks/bench_soak.py [--model DIR] [--root DIR] [--requests 10000]
"""

from __future__ import annotations

import argparse
import http.client
import io
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from bench_serve import fresh_model, rss_mib, scans, serving
from inon.client import InonClient, encode_scan, multipart_body
from inon.predict import Predictor, Scan

PAIRS = [
    ("063-f_marbles", "065-a_cups"),
    ("062_dice", "065-h_cups"),
    ("024_bowl", "029_plate"),
    ("011_banana", "024_bowl"),
]
CLIENTS = 8


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def good_cases(count: int) -> list[tuple[Scan, Scan, str, str, float | None]]:
    cases = []
    for index in range(count):
        size = "640x480" if index % 4 == 0 else "64x48"
        pre, post = scans(size, seed=index)
        grasped, target = PAIRS[index % len(PAIRS)]
        cases.append((pre, post, grasped, target, 0.8 if index % 2 else None))
    return cases


def encoded(case: tuple[Scan, Scan, str, str, float | None]) -> tuple[bytes, str]:
    pre, post, grasped, target, min_confidence = case
    fields = {"grasped": grasped, "target": target}
    if min_confidence is not None:
        fields["min_confidence"] = str(min_confidence)
    files = []
    for which, scan in (("pre", pre), ("post", post)):
        color, depth, color_name, depth_name = encode_scan(scan)
        files += [(f"{which}_color", color_name, color), (f"{which}_depth", depth_name, depth)]
    return multipart_body(fields, files)


def bad_bodies(case: tuple[Scan, Scan, str, str, float | None]) -> list[tuple[str, bytes, str]]:
    """(kind, body, content type) of uploads the service must refuse with a 4xx."""
    pre, post, grasped, target, _ = case
    good = {}
    for which, scan in (("pre", pre), ("post", post)):
        color, depth, _, _ = encode_scan(scan)
        good[f"{which}_color"], good[f"{which}_depth"] = color, depth

    def body(fields: dict[str, str], **replace: bytes) -> tuple[bytes, str]:
        files = {**good, **replace}
        return multipart_body(fields, [(k, f"{k}.bin", v) for k, v in files.items() if v])

    names = {"grasped": grasped, "target": target}
    broken_png = io.BytesIO()
    Image.fromarray(pre.rgb).save(broken_png, format="PNG")
    return [
        ("not an image", *body(names, pre_color=b"GIF89a not really")),
        ("truncated png", *body(names, post_color=broken_png.getvalue()[:200])),
        ("depth of another shape", *body(names, pre_depth=_npy(np.ones((10, 10), np.float32)))),
        ("unknown object", *body({"grasped": grasped, "target": "065-z_cups"})),
        ("missing file", *body(names, post_depth=b"")),
        ("missing object", *body({"target": target})),
        ("not multipart", b"grasped=x", "application/x-www-form-urlencoded"),
        ("too large", b"\0" * (17 * 1024 * 1024), "multipart/form-data; boundary=x"),
    ]


def cli_answer(
    case: tuple[Scan, Scan, str, str, float | None], model: Path, root: Path | None, folder: Path
) -> dict[str, Any]:
    """The real `inon predict` on the case's scans, written as files."""
    pre, post, grasped, target, min_confidence = case
    command = [str(Path(sys.executable).parent / "inon"), "predict", "--model", str(model)]
    for which, scan in (("pre", pre), ("post", post)):
        _, depth, _, _ = encode_scan(scan)
        Image.fromarray(scan.rgb).save(folder / f"{which}.png")  # lossless: the same pixels
        (folder / f"{which}_depth.npy").write_bytes(depth)
        command += [f"--{which}", str(folder / f"{which}.png")]
        command += [f"--{which}", str(folder / f"{which}_depth.npy")]
    command += ["--grasped", grasped, "--target", target]
    command += ["--root", str(root)] if root else []
    command += ["--min-confidence", str(min_confidence)] if min_confidence is not None else []
    return json.loads(subprocess.run(command, capture_output=True, text=True, check=True).stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path)
    parser.add_argument("--root", type=Path, default=None)
    parser.add_argument("--requests", type=int, default=10_000)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="inon-soak-") as folder:
        model = args.model or fresh_model(Path(folder), args.root)
        predictor = Predictor.load(model, root=args.root)
        cases = good_cases(40)
        expected = [
            predictor.answer(predictor.predict(pre, post, grasped=g, target=t), confidence)
            for pre, post, g, t, confidence in cases
        ]
        for index in range(3):
            assert cli_answer(cases[index], model, args.root, Path(folder)) == expected[index]
        print("inon predict (the command) gives the expected answers of the first 3 cases")
        bodies = [encoded(case) for case in cases]
        bad = [b for case in cases[:2] for b in bad_bodies(case)]
        counts = {"good": 0, "bad": 0, "5xx": 0, "wrong": 0, "bad_not_4xx": 0}
        refusals: dict[str, int] = {}
        lock = threading.Lock()
        next_index = [0]
        memory: list[tuple[int, float]] = []
        print(f"load average {os.getloadavg()[0]:.1f} at start")
        with serving(model, args.root) as (url, pid):
            memory.append((0, rss_mib(pid)))

            def client_loop() -> None:
                with InonClient(url) as client:
                    while True:
                        with lock:
                            index = next_index[0]
                            if index >= args.requests:
                                return
                            next_index[0] += 1
                        if index % 10 == 9:  # one in ten is a bad upload
                            kind, body, content_type = bad[(index // 10) % len(bad)]
                            try:
                                status, _ = client.predict_multipart(body, content_type)
                            except (ConnectionError, http.client.HTTPException):
                                status = 0  # closed by the server while the body was sent
                                client.close()
                            refused = 400 <= status < 500 or (status == 0 and kind == "too large")
                            with lock:
                                counts["bad"] += 1
                                counts["5xx"] += status >= 500
                                counts["bad_not_4xx"] += not refused
                                refusals[f"{kind}: {status}"] = (
                                    refusals.get(f"{kind}: {status}", 0) + 1
                                )
                        else:
                            case = index % len(cases)
                            status, data = client.predict_multipart(*bodies[case])
                            with lock:
                                counts["good"] += 1
                                counts["5xx"] += status >= 500
                                counts["wrong"] += (
                                    status != 200 or json.loads(data) != expected[case]
                                )
                        if index % 500 == 499:
                            with lock:
                                memory.append((index + 1, rss_mib(pid)))

            started = time.perf_counter()
            threads = [threading.Thread(target=client_loop) for _ in range(CLIENTS)]
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join()
            wall = time.perf_counter() - started
            memory.append((args.requests, rss_mib(pid)))
        print(
            f"{args.requests} requests from {CLIENTS} clients in {wall:.1f} s "
            f"({args.requests / wall:.0f} req/s): {counts['good']} good, {counts['bad']} bad"
        )
        print(
            f"5xx answers: {counts['5xx']}; wrong good answers: {counts['wrong']}; "
            f"bad uploads not refused with a 4xx: {counts['bad_not_4xx']}"
        )
        print(
            "refusals (kind: status; 0 = closed while sending): "
            + ", ".join(f"{k} x{v}" for k, v in sorted(refusals.items()))
        )
        after_warmup = [rss for done, rss in memory if done >= 1000]
        print(
            "server RSS MiB: "
            + " ".join(f"{done}:{rss:.0f}" for done, rss in memory[:: max(1, len(memory) // 10)])
            + f"; after 1000 requests {min(after_warmup):.0f}..{max(after_warmup):.0f}"
        )
        print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
