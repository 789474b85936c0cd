"""Bag ingestion speed: seconds per bag as bags grow, and throughput with 1 and 2 workers.

Writes real bags once with rosbags (640x480 rgb8 colour + 16UC1 depth at 30 Hz, the robot's
RealSense layout) into a work folder, then times:
  1. read_scan_pair (first + last frame of both topics, camera info) on bags of about 10 MB,
     100 MB and 1 GB, for ROS 1, ROS 2 sqlite3 and ROS 2 mcap, beside a naive full read of
     every message, to show that the time per bag stays nearly flat while a full read grows;
  2. `ingest_bags` (read, build the trial, compress and write it, index) over a folder of bags
     with 1 and 2 worker processes.
Timings are with the bags in the page cache (they were just written): the figures measure the
work per bag, not the disk.

    .venv/bin/python benchmarks/bench_ingest.py [--work /tmp/inon-bench-ingest] [--keep]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from inon.ingest.bags import read_scan_pair, readable_path
from inon.ingest.bagwriter import STORAGES, Storage, synthetic_frames, write_bag
from inon.ingest.pipeline import BagOptions, ingest_bags

FRAME_BYTES = 640 * 480 * 3 + 640 * 480 * 2  # one colour + one depth message
SIZES_MB = (10, 100, 1000)
REPEATS = 5


def bag_size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.iterdir())
    return path.stat().st_size


def make_bag(folder: Path, name: str, storage: Storage, megabytes: int, seed: int) -> Path:
    count = max(2, round(megabytes * 1e6 / FRAME_BYTES))
    path = folder / (f"{name}.bag" if storage == "ros1" else name)
    if not path.exists():
        write_bag(path, synthetic_frames(count, seed=seed), storage)
    return path


def full_read_seconds(path: Path) -> float:
    from rosbags.highlevel import AnyReader

    started = time.perf_counter()
    with readable_path(path) as readable, AnyReader([readable]) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
    return time.perf_counter() - started


def median_seconds(path: Path) -> float:
    timings = []
    for _ in range(REPEATS):
        started = time.perf_counter()
        read_scan_pair(path)
        timings.append(time.perf_counter() - started)
    return statistics.median(timings)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=None, help="folder for the bags")
    parser.add_argument("--keep", action="store_true", help="keep the bags afterwards")
    parser.add_argument(
        "--folder-bags",
        type=int,
        default=16,
        help="bags in the throughput folder (about 10 MB each)",
    )
    args = parser.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="inon-bench-ingest-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        print("1. seconds per bag, read_scan_pair (median of 5) vs reading every message")
        print(
            f"{'storage':8} {'size MB':>8} {'frames':>7} {'first+last s':>13} {'full read s':>12}"
        )
        for storage in STORAGES:
            for megabytes in SIZES_MB:
                bag = make_bag(
                    work / "sizes",
                    f"065-a_cups#024_bowl#{megabytes}_{storage}",
                    storage,
                    megabytes,
                    seed=megabytes,
                )
                frames = max(2, round(megabytes * 1e6 / FRAME_BYTES))
                print(
                    f"{storage:8} {bag_size(bag) / 1e6:8.0f} {frames:7d} "
                    f"{median_seconds(bag):13.4f} {full_read_seconds(bag):12.3f}",
                    flush=True,
                )

        names = ("065-a_cups", "024_bowl")
        folder = work / "folder"
        for trial in range(args.folder_bags):
            make_bag(folder, f"{names[0]}#{names[1]}#{trial}", "ros1", 10, seed=trial)
        print(
            f"\n2. ingest_bags over {args.folder_bags} ROS 1 bags of about 10 MB "
            "(full resolution, trial files compressed)"
        )
        print(f"{'workers':>7} {'seconds':>8} {'bags/s':>7}")
        for workers in (1, 2):
            out = work / f"dataset_{workers}"
            shutil.rmtree(out, ignore_errors=True)
            started = time.perf_counter()
            report = ingest_bags([folder], out, names, BagOptions(), workers=workers)
            elapsed = time.perf_counter() - started
            assert report.ok and len(report.added) == args.folder_bags, report.summary_lines()
            print(f"{workers:7d} {elapsed:8.2f} {args.folder_bags / elapsed:7.2f}", flush=True)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
