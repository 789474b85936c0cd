"""CPU per rendered trial (both scans, 320x240 pooled) in today's world and under domain
presets, in one process, alternating, on every Nth Robot Pair: what the domains cost.

    .venv/bin/python benchmarks/bench_domains.py [--every 10] [--domains default --domains hard]
"""

from __future__ import annotations

import argparse
import time

from inon.sim.domains import parse_domains
from inon.sim.runner import SimConfig, TrialSimulator, select_pairs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--every", type=int, default=10, help="every Nth Robot Pair")
    parser.add_argument("--domains", action="append", default=[])
    args = parser.parse_args()
    pairs = select_pairs("robot")[:: args.every]
    names = args.domains or ["default", "randomised", "hard"]
    simulators = {name: TrialSimulator(SimConfig(world=parse_domains([name]))) for name in names}
    spent = dict.fromkeys(names, 0.0)
    try:
        for grasped, target in pairs:
            for name, simulator in simulators.items():
                start = time.process_time()
                simulator.simulate(grasped, target, 0)
                spent[name] += time.process_time() - start
    finally:
        for simulator in simulators.values():
            simulator.close()
    for name in names:
        print(
            f"{name}: {len(pairs)} trials, {spent[name]:.1f} s CPU "
            f"({1000 * spent[name] / len(pairs):.0f} ms per trial)"
        )


if __name__ == "__main__":
    main()
