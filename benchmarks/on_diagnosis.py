"""Why the learned Robot Pairs ON rows sit at the majority class: train and dev only.

    .venv/bin/python benchmarks/on_diagnosis.py [--seeds 3] [--epochs 30]

Prints, for ON under the paper's reading (ON := ON or IN): the share of yes labels per fold
(the class imbalance and its shift between folds), the physics prior read as an answer, and
for the rows L+V, G and L+V+G+P (no pretraining) at the object layers' learning rate .001
(inon's, as the paper's released code) and .01 (the paper's text): dev accuracy at the
dev-chosen epoch, train accuracy at that epoch, and the share of dev pairs answered yes.
Then the "G+P linear" row's dev accuracy per L2 penalty. Nothing here reads the test fold.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from inon.data.readings import read_on
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ensure_prior, prepare
from inon.experiments.engine.spec import ROBOT_NO_EGO_ROWS, ROBOT_PHYSICAL_ROWS
from inon.experiments.tables.linear import L2_GRID, linear_features
from inon.experiments.tables.objectdata import robot_no_ego_row
from inon.models.linear import fit_logistic

FOLDS = ("train", "dev")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--epochs", type=int, default=30)
    args = parser.parse_args()
    ctx = ensure_prior(prepare())
    robot = read_on(ctx.robot_pairs, "paper")
    pairs = {f: robot.get(f, "on") for f in FOLDS}
    labels = {f: np.array([p.label("on") for p in pairs[f]]) for f in FOLDS}
    for fold in FOLDS:
        print(f"ON (paper's reading) {fold}: {labels[fold].mean():.3f} yes of {len(labels[fold])}")
    prior = ctx.physical.prior
    assert prior is not None
    for fold in FOLDS:
        shares = prior.features([p.grasped for p in pairs[fold]], [p.target for p in pairs[fold]])
        agree = float(np.mean((shares[:, 1] >= 0.5) == labels[fold]))
        print(f"physics prior, ON share >= 1/2, {fold}: {agree:.3f}")
    rows = {r.label: r for r in (*ROBOT_NO_EGO_ROWS, *ROBOT_PHYSICAL_ROWS)}
    for label in ("L+V", "G", "L+V+G+P"):
        for lr in (0.001, 0.01):
            start = time.perf_counter()
            config = TrainConfig(
                seeds=tuple(range(1, args.seeds + 1)), epochs=args.epochs, object_lr_on=lr
            )
            records = robot_no_ego_row(
                ctx.embeddings, robot, "on", rows[label], config, None, physical=ctx.physical
            )
            dev = next(r for r in records if r.fold == "dev")
            assert dev.predictions is not None and dev.honest is not None
            yes = float(np.mean(dev.predictions))
            train = dev.details["train_accuracy"]["at_dev_epoch"]["mean"]
            print(
                f"{label:<8} object lr {lr:<5}: dev {dev.honest.mean:.3f}, train at the "
                f"dev epoch {train:.3f}, dev answered yes {yes:.2f} "
                f"({time.perf_counter() - start:.0f} s)"
            )
    x = {f: linear_features(ctx.physical, pairs[f]) for f in FOLDS}
    for l2 in L2_GRID:
        model = fit_logistic(x["train"], labels["train"], l2)
        dev_accuracy = float(np.mean(model.predict(x["dev"]) == labels["dev"]))
        train = float(np.mean(model.predict(x["train"]) == labels["train"]))
        print(f"G+P linear, l2 {l2:<5}: train {train:.3f}, dev {dev_accuracy:.3f}")


if __name__ == "__main__":
    main()
