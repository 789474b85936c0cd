"""Speed of the object-data stage: encoding the 90 objects (cold and cached) and the two
object-data experiments with the paper's 10 seeds x 30 epochs.

    .venv/bin/python benchmarks/bench_objectdata.py [--seeds 10] [--epochs 30] [--workers 1 2]

Prints one line per measurement. Target: each experiment under 60 s once encodings are cached.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from inon.data import load_all_pairs, load_objects, load_robot_pairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.tables.objectdata_jobs import run_allpairs_table, run_robot_no_ego_table
from inon.features import EmbeddingCache, encode_objects


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    torch.set_num_threads(1)
    objects = load_objects()
    with tempfile.TemporaryDirectory() as tmp:
        cache = EmbeddingCache(Path(tmp))
        start = time.perf_counter()
        encode_objects(objects, cache=cache)
        cold = time.perf_counter() - start
        start = time.perf_counter()
        emb = encode_objects(objects, cache=cache)
        warm = time.perf_counter() - start
    print(f"encode 90 objects: cold {cold:.1f} s (model load + 90 photos), cached {warm:.2f} s")
    from inon.data.manifest import load_manifest

    ctx = ExperimentContext(
        objects, load_all_pairs(), load_robot_pairs(objects=objects), emb, load_manifest().digest
    )
    config = TrainConfig(seeds=tuple(range(1, args.seeds + 1)), epochs=args.epochs)
    for workers in args.workers:
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            run_allpairs_table(ctx, config, Path(tmp), workers)
            allpairs = time.perf_counter() - start
            start = time.perf_counter()
            run_robot_no_ego_table(ctx, config, Path(tmp), workers)
            robot = time.perf_counter() - start
        print(
            f"{args.seeds} seeds x {args.epochs} epochs, {workers} worker(s): "
            f"experiment allpairs {allpairs:.0f} s, robotpairs-no-ego {robot:.0f} s"
        )


if __name__ == "__main__":
    main()
