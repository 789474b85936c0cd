"""Dev figures of M_att candidates for a training set: train and dev only, no test set read.

    .venv/bin/python benchmarks/robustness_dev.py --trials SET [--trials SET2 ...]
        [--locations found|given ...] [--seeds 5] [--epochs 30] [--model DIR ...]

For each training set and each `--locations` (where M_att's window goes on the train and dev
trials, `inon experiment robustness --locations`), trains M_att ("Ego att") as the robustness
experiment's `--train` does (seeds 1..N, labels from the trials) and prints, per relation,
each seed's dev pair accuracy at the epoch its dev pairs chose (mean ± std), the epochs, and
the dev pairs' majority class. A setting is chosen on these figures; the test fold is not
read (its trials' features are computed, as training computes every fold's, but no model is
scored on them).

With `--model DIR` (repeatable: saved model folders, `inon experiment train-model`) nothing is
trained: each folder's IN and ON models are scored on each set's dev pairs (pair accuracy, the
window as each `--locations` says), beside the dev majority class, so that detectors trained on
different sets are compared on the same dev pairs and trials.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from inon.choices import LOCATIONS, Locations
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext, prepare
from inon.experiments.studies.robustness import DetectorSpec, majority_of, train_detector
from inon.experiments.tables.egocentric import labelled_examples
from inon.predict import Predictor
from inon.train.loop import group_accuracy


def score_folders(
    trials: Path, folders: list[Path], ctx: ExperimentContext, locations: Locations
) -> None:
    """Each folder's models on `trials`' dev pairs (M_att's window as `locations` says),
    beside their majority class."""
    models = {folder: Predictor.load(folder).saved.models for folder in folders}
    _, prepared = labelled_examples(trials, ctx, "trials", ("in", "on"), locations=locations)
    for relation in ("in", "on"):
        dev = prepared.examples[relation]["dev"]
        majority = majority_of(relation, dev)
        scored = ", ".join(
            f"{folder}: {group_accuracy(models[folder][relation], dev):.3f}"
            for folder in folders
            if relation in models[folder]
        )
        print(
            f"{trials.name} locations={locations} {relation.upper()}: dev {scored}; dev majority "
            f"{majority.accuracy:.3f} ({majority.answer}, {majority.pairs} pairs, "
            f"{majority.trials} trials)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=Path, action="append", required=True)
    parser.add_argument("--locations", choices=LOCATIONS, action="append")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--model", type=Path, action="append")
    args = parser.parse_args()
    ctx = prepare()
    if args.model:
        for trials in args.trials:
            for locations in args.locations or ["found"]:
                score_folders(trials, args.model, ctx, locations)
        return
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
