"""Simulator speed and memory: trials per second per core at 640x480 and at the default set's
320x240 (pooled), the physics-only rate, peak memory, and (with --full-set) the wall time of
the default set (every Robot Pair x 5 trials).

    .venv/bin/python benchmarks/bench_sim.py [--trials N] [--full-set] [--workers 2]
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

from inon.sim.runner import SimConfig, TrialSimulator, run_simulation, select_pairs


def _peak_rss_mib(who: int = resource.RUSAGE_SELF) -> float:
    return resource.getrusage(who).ru_maxrss / 1024  # Linux reports KiB


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=30, help="trials for the per-core rates")
    parser.add_argument(
        "--full-set",
        action="store_true",
        help="also time the default set (Robot Pairs x 5) with --workers",
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--data-root", type=Path, default=None)
    args = parser.parse_args()

    pairs = select_pairs("robot", args.data_root)
    # Every k-th pair: a spread of objects and targets, not the first few cups.
    step = max(1, len(pairs) // args.trials)
    sample = pairs[::step][: args.trials]

    def rate(config: SimConfig) -> float:
        """Seconds per trial (pre + post scan, noise, pooled or not as configured)."""
        with TrialSimulator(config) as simulator:
            simulator.simulate(*sample[0], 0)  # warm up
            started = time.perf_counter()
            for grasped, target in sample:
                simulator.simulate(grasped, target, 0)
            return (time.perf_counter() - started) / len(sample)

    full = rate(SimConfig(full_res=True))
    pooled = rate(SimConfig())
    with TrialSimulator(SimConfig(render=False)) as simulator:
        started = time.perf_counter()
        for grasped, target in sample:
            simulator.outcome(grasped, target, 0)
        physics = (time.perf_counter() - started) / len(sample)
    print(f"sample: {len(sample)} Robot Pairs, one trial each")
    for name, seconds in (
        ("rendered 640x480, kept full size", full),
        ("rendered 320x240, pooled to 64x48 (the default set)", pooled),
        ("physics only", physics),
    ):
        print(f"{name}: {1 / seconds:.2f} trials/s per core ({seconds * 1000:.0f} ms/trial)")
    print(f"peak memory of this process: {_peak_rss_mib():.0f} MiB")
    total = len(pairs) * 5
    print(
        f"default set: {len(pairs)} pairs x 5 = {total} trials; at the per-core rate with "
        f"{args.workers} workers ~{total * pooled / args.workers / 60:.1f} min"
    )

    if args.full_set:
        with tempfile.TemporaryDirectory() as folder:
            summary = run_simulation(pairs, Path(folder) / "sim", SimConfig(), workers=args.workers)
        print(
            f"default set, pooled, {args.workers} workers: {summary.added} trials in "
            f"{summary.seconds / 60:.1f} min ({summary.added / summary.seconds:.2f} trials/s); "
            f"peak worker memory {_peak_rss_mib(resource.RUSAGE_CHILDREN):.0f} MiB"
        )


if __name__ == "__main__":
    main()
