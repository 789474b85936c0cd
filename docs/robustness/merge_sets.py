"""Join trial sets of the same pairs simulated in different domains into one set: each pair's
first TRIALS trials of every set, renumbered set after set (a pair's trials of the second set
follow its trials of the first), each trial's source naming its domain as simulated.

    python docs/robustness/merge_sets.py OUT SET [SET ...] [--trials N]

Stands in for a set simulated with a domain drawn per trial, where the simulator cannot yet
draw one; the joined set records its parts in its producer record.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from inon.trials import TrialDataset


def merge(out: Path, sets: list[Path], trials: int) -> int:
    parts = [TrialDataset.open(path) for path in sets]
    resolution = parts[0].resolution
    if any(part.resolution != resolution for part in parts):
        raise SystemExit("error: the sets differ in resolution")
    merged = TrialDataset.create(out, resolution=resolution)
    merged.claim_producer(
        {
            "kind": "merged",
            "parts": [
                {"path": str(p), "producer": d.producer} for p, d in zip(sets, parts, strict=True)
            ],
            "trials_per_part": trials,
        },
        ("kind", "parts", "trials_per_part"),
    )
    count: dict[tuple[str, str], int] = {}
    for part in parts:
        batch = []
        for (grasped, target), keys in sorted(part.pairs().items()):
            for key in keys[:trials]:
                number = count.get((grasped, target), 0)
                count[(grasped, target)] = number + 1
                batch.append(replace(part.get(key), trial=number))
        merged.add_many(batch)
    return len(merged)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("sets", type=Path, nargs="+")
    parser.add_argument("--trials", type=int, default=1, help="Trials per pair of each set.")
    args = parser.parse_args()
    print(f"{args.out}: {merge(args.out, args.sets, args.trials)} trials")


if __name__ == "__main__":
    main()
