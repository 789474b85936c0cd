"""How often M_att finds one candidate target in single-object simulated pre scans (the
default world): draws random object pairs, simulates each trial at 64x48, and counts the
`looked_at.source` that `inon.features.relief.located_relief` gives without a location
(found / not found / several candidates), listing the trials that are not "found".

    PYTHONPATH=src .venv/bin/python benchmarks/target_candidates.py [--trials 80] [--seed 1]
"""

from __future__ import annotations

import argparse
import collections
import random

from inon.data import load_objects
from inon.features.relief import located_relief
from inon.sim.runner import SimConfig, TrialSimulator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=80)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--root", default=None, help="the paper's data directory")
    args = parser.parse_args()
    names = [o.name for o in load_objects(args.root)]
    draw = random.Random(args.seed)
    counts: collections.Counter[str] = collections.Counter()
    with TrialSimulator(SimConfig(width=64, height=48)) as simulator:
        for number in range(args.trials):
            grasped, target = draw.sample(names, 2)
            trial, _ = simulator.simulate(grasped, target, 100 + number)
            _, looked = located_relief(
                trial.pre_rgb, trial.post_rgb, trial.pre_depth, trial.post_depth
            )
            counts[looked.source] += 1
            if looked.source != "found":
                print(f"{grasped} -> {target} #{100 + number}: {looked.source}")
    print(", ".join(f"{source}: {count}" for source, count in sorted(counts.items())))


if __name__ == "__main__":
    main()
