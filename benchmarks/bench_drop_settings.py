"""CPU per physics-only drop under the simulator's default drop settings and under a 3 cm
release with leaning objects never IN and the catalog's end-on turn, in one process,
alternating, so the two are measured at the same load.

    .venv/bin/python benchmarks/bench_drop_settings.py [--every 5] [--repeats 1]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

from inon.sim.runner import SimConfig, TrialSimulator, select_pairs
from inon.sim.scene import DropSettings


def _cpu_seconds(settings: DropSettings, pairs: list[tuple[str, str]]) -> float:
    with TrialSimulator(SimConfig(render=False, settings=settings)) as simulator:
        start = time.process_time()
        for grasped, target in pairs:
            simulator.outcome(grasped, target, 0)
        return time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--every", type=int, default=5, help="every Nth Robot Pair")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    pairs = select_pairs("robot")[:: args.every]
    now = DropSettings()
    before = replace(now, drop_gap_m=0.03, leaning_counts_in=False, heavy_end_first=False)
    for _ in range(args.repeats):
        for name, settings in (("3 cm, leaning never IN", before), ("default now", now)):
            seconds = _cpu_seconds(settings, pairs)
            print(
                f"{name}: {len(pairs)} drops, {seconds:.1f} s CPU "
                f"({1000 * seconds / len(pairs):.0f} ms per drop)"
            )


if __name__ == "__main__":
    main()
