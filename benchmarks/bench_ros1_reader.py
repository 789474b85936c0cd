"""inon's ROS 1 reader (`inon.ingest.ros1index`) against rosbags' rosbag1 Reader, the one it
replaces: the time to open a bag and fetch the raw bytes of the first and the last colour and
depth messages, on bags of about 10 MB, 100 MB and 1 GB (640x480 rgb8 colour + 16UC1 depth at
30 Hz, written once with rosbags).

rosbags' way: open the bag (which reads every chunk's index records), then the first message
of each topic and the messages of its last second (`messages(start=...)`, which its index lets
it reach without reading the rest). inon's way: `Ros1Bag.open` (the connection and chunk-info
records at the end of the file, one read), then the index of the one chunk each message is in.
Both run with the bag in the page cache (just written): a cold disk adds a seek per chunk to
rosbags' open, and a few to inon's. Prints the median of 5 runs.

    .venv/bin/python benchmarks/bench_ros1_reader.py [--work /tmp/inon-bench-ros1] [--keep]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from inon.ingest.bags import DEFAULT_COLOR_TOPIC, DEFAULT_DEPTH_TOPIC
from inon.ingest.bagwriter import synthetic_frames, write_bag
from inon.ingest.ros1index import Ros1Bag

FRAME_BYTES = 640 * 480 * 3 + 640 * 480 * 2  # one colour + one depth message
SIZES_MB = (10, 100, 1000)
REPEATS = 5
TOPICS = (DEFAULT_COLOR_TOPIC, DEFAULT_DEPTH_TOPIC)
SECOND_NS = 1_000_000_000


def with_inon(path: Path) -> int:
    """Bytes of the first and last message of each topic, through inon's reader."""
    bag = Ros1Bag.open(path)
    try:
        total = 0
        for topic in TOPICS:
            ids = [c.id for c in bag.connections if c.topic == topic]
            for entry in (bag.first(ids), bag.last(ids)):
                assert entry is not None
                total += len(bag.read(entry)[1])
        return total
    finally:
        bag.close()


def with_rosbags(path: Path) -> int:
    """The same bytes through rosbags' rosbag1 Reader."""
    from rosbags.rosbag1 import Reader

    with Reader(path) as reader:
        total = 0
        for topic in TOPICS:
            connections = [c for c in reader.connections if c.topic == topic]
            first = next(iter(reader.messages(connections)))
            *_, last = reader.messages(connections, start=reader.end_time - SECOND_NS)
            total += len(first[2]) + len(last[2])
        return total


def median_ms(read: Callable[[Path], int], path: Path) -> tuple[float, int]:
    timings, size = [], 0
    for _ in range(REPEATS):
        started = time.perf_counter()
        size = read(path)
        timings.append(time.perf_counter() - started)
    return 1000 * statistics.median(timings), size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=None, help="folder for the bags")
    parser.add_argument("--keep", action="store_true", help="keep the bags afterwards")
    args = parser.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="inon-bench-ros1-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        print(f"{'size MB':>8} {'chunks':>7} {'inon ms':>9} {'rosbags ms':>11} {'ratio':>6}")
        for megabytes in SIZES_MB:
            path = work / f"bag-{megabytes}mb.bag"
            if not path.exists():
                count = max(2, round(megabytes * 1e6 / FRAME_BYTES))
                write_bag(path, synthetic_frames(count, seed=megabytes), "ros1")
            inon_ms, inon_bytes = median_ms(with_inon, path)
            rosbags_ms, rosbags_bytes = median_ms(with_rosbags, path)
            assert inon_bytes == rosbags_bytes, "the two readers fetched different messages"
            bag = Ros1Bag.open(path)
            chunks = len(bag.chunks)
            bag.close()
            print(
                f"{path.stat().st_size / 1e6:8.0f} {chunks:7d} {inon_ms:9.2f} {rosbags_ms:11.2f} "
                f"{rosbags_ms / inon_ms:6.1f}"
            )
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
