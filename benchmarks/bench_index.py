"""The trial index's cost per batch of added trials, as `sim run` and `ingest bags` add them.

    .venv/bin/python benchmarks/bench_index.py [--trials 4000] [--batch 50]

A pooled dataset gets --trials trials, --batch at a time (the runner's flush_every): each
batch's files are written (`store_encoded`, not timed) and then registered in the index
(`register`, timed). Prints the total and the per-batch time of `register` for the first and
the last tenth of the batches (a cost that grows with the dataset's size shows as a larger
last tenth), and the time to open the finished dataset.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from inon.trials import POOLED_HEIGHT, POOLED_WIDTH, Trial, TrialDataset, encode_trial, trial_row


def tiny_trial(number: int) -> Trial:
    rng = np.random.default_rng(number)
    shape = (POOLED_HEIGHT, POOLED_WIDTH)
    return Trial(
        grasped=f"obj{number % 97:02d}",
        target=f"target{number % 89:02d}",
        trial=number,
        pre_rgb=rng.integers(0, 256, size=(*shape, 3), dtype=np.uint8),
        post_rgb=rng.integers(0, 256, size=(*shape, 3), dtype=np.uint8),
        pre_depth=rng.uniform(0.3, 1.2, size=shape).astype(np.float32),
        post_depth=rng.uniform(0.3, 1.2, size=shape).astype(np.float32),
        intrinsics=None,
        label_in=None,
        label_on=int(number % 2),
        source="bench",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=4000)
    parser.add_argument("--batch", type=int, default=50)
    args = parser.parse_args()
    payload_of = {n: encode_trial(tiny_trial(n)) for n in range(min(args.trials, 50))}
    with tempfile.TemporaryDirectory() as tmp:
        dataset = TrialDataset.create(Path(tmp) / "ds", "pooled")
        seconds: list[float] = []
        for start in range(0, args.trials, args.batch):
            rows = []
            for number in range(start, min(start + args.batch, args.trials)):
                trial = tiny_trial(number)
                payload = payload_of.get(number % 50, b"")
                rows.append(dataset.store_encoded(trial_row(trial), payload))
            began = time.perf_counter()
            dataset.register(rows)
            seconds.append(time.perf_counter() - began)
        finish = getattr(dataset, "compact", None)  # an index with a journal folds it in
        began = time.perf_counter()
        if callable(finish):
            finish()
        compact = time.perf_counter() - began
        began = time.perf_counter()
        reopened = TrialDataset.open(dataset.path)
        opened = time.perf_counter() - began
        assert len(reopened) == args.trials, (len(reopened), args.trials)
    tenth = max(1, len(seconds) // 10)
    print(f"{args.trials} trials registered {args.batch} at a time ({len(seconds)} batches)")
    print(f"register, all batches: {sum(seconds):.2f} s (+ {compact * 1000:.0f} ms to compact)")
    first, last = statistics.mean(seconds[:tenth]), statistics.mean(seconds[-tenth:])
    print(f"register, per batch: first tenth {first * 1e3:.1f} ms, last tenth {last * 1e3:.1f} ms")
    print(f"open the finished dataset: {opened * 1000:.0f} ms")


if __name__ == "__main__":
    main()
