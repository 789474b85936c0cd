"""The answer balance of a domain set's outcomes on one fold's Robot Pairs, physics only (the
labels `inon sim run` gives the same trials): the fraction of trials, and of pairs (by their
first trial), with IN yes and with ON yes; and the drops per second. With --weights, the
outcome domain's release weights (container and flat targets, KINDS' order) are replaced in
this process for the run: how they were chosen, on the train fold only.

    .venv/bin/python benchmarks/bench_hard_balance.py --fold train [--trials 1] [--domains hard]
        [--weights 0.55,0.2,0.15,0.1/0.25,0.3,0.3,0.15] [--every 1]
"""

from __future__ import annotations

import argparse
import time

from bench_hard_set import add_pair_options, fold_pairs
from inon.sim import outcomes
from inon.sim.domains import parse_domains
from inon.sim.runner import SimConfig, TrialSimulator


def _weights(text: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    container, flat = text.split("/")
    return tuple(float(v) for v in container.split(",")), tuple(float(v) for v in flat.split(","))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_pair_options(parser, "train")
    parser.add_argument("--trials", type=int, default=1)
    parser.add_argument(
        "--container-trials", type=int, default=2, help="trials of a pair whose O_T has an opening"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--domains", action="append", default=[])
    parser.add_argument("--weights", default=None)
    parser.add_argument("--every", type=int, default=1, help="every Nth pair of the fold")
    args = parser.parse_args()
    if args.weights:
        outcomes.CONTAINER_WEIGHTS, outcomes.FLAT_WEIGHTS = _weights(args.weights)
    pairs = fold_pairs(args.fold, args.with_fitting, args.every)
    config = SimConfig(seed=args.seed, render=False, world=parse_domains(args.domains or ["hard"]))
    labels: list[tuple[int, int, bool, bool]] = []  # (in, on, first trial, O_T has an opening)
    started = time.perf_counter()
    with TrialSimulator(config) as simulator:
        for grasped, target in pairs:
            container = simulator.catalog.resolve(target).opening is not None
            for trial in range(args.container_trials if container else args.trials):
                outcome = simulator.outcome(grasped, target, trial)
                labels.append((outcome.label_in, outcome.label_on, trial == 0, container))
    seconds = time.perf_counter() - started
    first = [label for label in labels if label[2]]
    print(
        f"{args.fold}: {len(pairs)} pairs x {args.trials} trials ({args.container_trials} where "
        f"O_T has an opening), domains {config.world.text()}, "
        f"weights {outcomes.CONTAINER_WEIGHTS} / {outcomes.FLAT_WEIGHTS}"
    )
    groups = (
        ("trials", labels),
        ("pairs (first trial)", first),
        ("trials, O_T with an opening", [r for r in labels if r[3]]),
        ("trials, O_T without", [r for r in labels if not r[3]]),
    )
    for name, rows in groups:
        if not rows:
            continue
        print(
            f"  {name}: IN yes {sum(r[0] for r in rows) / len(rows):.3f}, "
            f"ON yes {sum(r[1] for r in rows) / len(rows):.3f} (n={len(rows)})"
        )
    print(
        f"  {len(labels)} drops in {seconds:.0f} s "
        f"({len(labels) / seconds:.2f} drops/s, physics only)"
    )


if __name__ == "__main__":
    main()
