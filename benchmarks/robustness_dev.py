"""Dev figures of M_att candidates for a training set: train and dev only, no test set read.

    .venv/bin/python benchmarks/robustness_dev.py --trials SET [--trials SET2 ...]
        [--locations found|given ...] [--seeds 5] [--epochs 30]

For each training set and each `--locations` (where M_att's window goes on the train and dev
trials, `inon experiment robustness --locations`), trains M_att ("Ego att") as the robustness
experiment's `--train` does (seeds 1..N, labels from the trials) and prints, per relation,
each seed's dev pair accuracy at the epoch its dev pairs chose (mean ± std), the epochs, and
the dev pairs' majority class. A setting is chosen on these figures; the test fold is not
read (its trials' features are computed, as training computes every fold's, but no model is
scored on them).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from inon.choices import LOCATIONS
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import prepare
from inon.experiments.studies.robustness import DetectorSpec, train_detector


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=Path, action="append", required=True)
    parser.add_argument("--locations", choices=LOCATIONS, action="append")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--epochs", type=int, default=30)
    args = parser.parse_args()
    ctx = prepare()
    config = TrainConfig.first_seeds(args.seeds, args.epochs)
    for trials in args.trials:
        for locations in args.locations or ["found"]:
            start = time.perf_counter()
            scorer = train_detector(
                DetectorSpec(trials.name, trials=trials),
                ctx,
                config,
                "Ego att",
                "trials",
                ("in", "on"),
                locations=locations,
            )
            took = time.perf_counter() - start
            for relation, accuracy in scorer.dev.items():
                majority = scorer.dev_majority[relation]
                print(
                    f"{trials.name} locations={locations} {relation.upper()}: dev "
                    f"{np.mean(accuracy):.3f} ± {np.std(accuracy):.3f} "
                    f"(seeds {', '.join(f'{a:.3f}' for a in accuracy)}; epochs "
                    f"{list(scorer.detector.epochs[relation])}), dev majority "
                    f"{majority.accuracy:.3f} ({majority.answer}, {majority.pairs} pairs, "
                    f"{majority.trials} trials)"
                )
            print(f"{trials.name} locations={locations}: {took:.0f} s")


if __name__ == "__main__":
    main()
