"""Simulate the hard evaluation set of one fold's Robot Pairs with `inon sim run --domains hard`
(two trials of each pair whose O_T has an opening, one of each other pair: the IN answers of a
fold are otherwise too few, since only containers can hold anything) and print its answer
balance: the fraction of trials, and of pairs (by their first trial), with IN yes and ON yes;
and the simulation's trials per second.

    .venv/bin/python benchmarks/bench_hard_set.py --fold test --out /path/to/hard-test
        [--workers 2] [--seed 0] [--render-size 320x240]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from inon.data import load_objects, load_robot_pairs
from inon.objects.catalog import load_catalog
from inon.sim.outcomes import fitting_pairs
from inon.trials import TrialDataset


def add_pair_options(parser: argparse.ArgumentParser, fold: str) -> None:
    """--fold (default `fold`) and --with-fitting: which pairs `fold_pairs` gives."""
    parser.add_argument(
        "--with-fitting",
        action="store_true",
        help="add the fold's other pairs whose O_G fits O_T's mouth (outcomes.fitting_pairs)",
    )
    parser.add_argument("--fold", choices=("train", "dev", "test"), default=fold)


def fold_pairs(fold: str, with_fitting: bool, every: int = 1) -> list[tuple[str, str]]:
    """Every `every`th (grasped, target) of the fold's Robot Pairs, with `with_fitting` every
    `every`th of the fold's other pairs whose O_G fits O_T's mouth after them."""
    pairs = list(
        dict.fromkeys((p.grasped, p.target) for p in load_robot_pairs().pairs if p.fold == fold)
    )[::every]
    if with_fitting:
        names = [info.name for info in load_objects().in_fold(fold)]
        pairs = list(dict.fromkeys(pairs + fitting_pairs(names, load_catalog())[::every]))
    return pairs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_pair_options(parser, "test")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--render-size", default=None)
    args = parser.parse_args()
    catalog = load_catalog()
    pairs = fold_pairs(args.fold, args.with_fitting)
    groups = {
        2: [p for p in pairs if catalog.resolve(p[1]).opening is not None],
        1: [p for p in pairs if catalog.resolve(p[1]).opening is None],
    }
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        for trials, chosen in groups.items():
            csv = Path(folder) / f"pairs-{trials}.csv"
            csv.write_text("".join(f"{g},{t}\n" for g, t in chosen))
            command = [sys.executable, "-m", "inon", "sim", "run", "--domains", "hard"]
            command += ["--pairs", str(csv), "--trials", str(trials), "--out", str(args.out)]
            command += ["--seed", str(args.seed), "--workers", str(args.workers)]
            if args.render_size:
                command += ["--render-size", args.render_size]
            print(" ".join(command[1:]), flush=True)
            subprocess.run(command, check=True)
    seconds = time.perf_counter() - started
    rows = TrialDataset.open(args.out).index
    first = [row for row in rows if row["trial"] == 0]
    print(f"{args.fold}: {len(pairs)} pairs ({len(groups[2])} with a container target), hard set")
    for name, part in (("trials", rows), ("pairs (first trial)", first)):
        n = len(part)
        yes_in = sum(row["label_in"] == 1 for row in part) / n
        yes_on = sum(row["label_on"] == 1 for row in part) / n
        print(f"  {name}: IN yes {yes_in:.3f}, ON yes {yes_on:.3f} (n={n})")
    print(f"  {len(rows)} trials in {seconds:.0f} s wall ({len(rows) / seconds:.2f} trials/s)")


if __name__ == "__main__":
    main()
