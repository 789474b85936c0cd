"""Stand-in robot recordings for the README's worked example: each trial of a (simulated) trial
dataset written as a ROS 1 bag named GRASPED#TARGET#TRIAL.bag (first frame = pre scan, last =
post scan, as the robot records them), plus a labels CSV of the trials' outcomes, per trial.

    .venv/bin/python docs/example/trials_to_bags.py DATASET OUT_FOLDER LABELS_CSV

The bags carry no labels: `inon ingest bags` then `inon trials label --labels LABELS_CSV`
attach them, as for a real robot whose outcomes were noted by hand.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from inon.ingest.bagwriter import BagFrame, write_bag
from inon.trials import TrialDataset


def _millimetres(depth: np.ndarray) -> np.ndarray:
    return np.nan_to_num(depth * 1000.0).round().clip(0, 65535).astype(np.uint16)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("dataset", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("labels", type=Path)
    args = parser.parse_args()
    dataset = TrialDataset.open(args.dataset)
    rows = ["grasped,target,trial,in,on"]
    label = {None: "", 0: "n", 1: "y"}
    for key in dataset.keys():
        trial = dataset.get(key)
        write_bag(
            args.out / f"{trial.grasped}#{trial.target}#{trial.trial}.bag",
            [
                BagFrame(10**9, trial.pre_rgb, _millimetres(trial.pre_depth)),
                BagFrame(2 * 10**9, trial.post_rgb, _millimetres(trial.post_depth)),
            ],
        )
        rows.append(
            f"{trial.grasped},{trial.target},{trial.trial},"
            f"{label[trial.label_in]},{label[trial.label_on]}"
        )
    args.labels.write_text("\n".join(rows) + "\n")
    print(f"{len(dataset)} bags in {args.out}, labels in {args.labels}")


if __name__ == "__main__":
    main()
