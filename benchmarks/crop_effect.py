"""Measure how the photo crop changes the vision-only All Pairs accuracy (Table A1's V row).

    .venv/bin/python benchmarks/crop_effect.py [--seeds 10] [--epochs 30]

Prints, per crop (full photo, turntable, object), V-row accuracy on dev and test for IN and
ON under both protocols, so the default crop is chosen on dev by measurement.
"""

from __future__ import annotations

import argparse
import time

import torch

from inon.data import load_all_pairs, load_objects
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.spec import ALLPAIRS_ROWS
from inon.experiments.tables.objectdata import allpairs_row
from inon.features import encode_objects
from inon.features.vision import CROPS, EfficientNetLite0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--epochs", type=int, default=30)
    args = parser.parse_args()
    torch.set_num_threads(1)
    objects, all_pairs = load_objects(), load_all_pairs()
    config = TrainConfig(seeds=tuple(range(1, args.seeds + 1)), epochs=args.epochs)
    vision_row = next(r for r in ALLPAIRS_ROWS if r.label == "V")
    print(
        f"V row, {args.seeds} seeds x {args.epochs} epochs; mean accuracy (paper protocol / honest)"
    )
    print("| crop | dev IN | dev ON | test IN (paper/honest) | test ON (paper/honest) |")
    print("|---|---:|---:|---:|---:|")
    for crop in CROPS:
        start = time.perf_counter()
        emb = encode_objects(objects, vision=EfficientNetLite0(crop=crop))
        cells = {}
        for relation in ("in", "on"):
            for record in allpairs_row(emb, all_pairs, relation, vision_row, config):
                cells[(record.fold, relation)] = record

        def paper(fold: str, rel: str, cells: dict = cells) -> str:
            return f"{cells[(fold, rel)].paper_protocol.mean:.3f}"

        def both(fold: str, rel: str, cells: dict = cells) -> str:
            return f"{paper(fold, rel)} / {cells[(fold, rel)].honest.mean:.3f}"

        print(
            f"| {crop} | {paper('dev', 'in')} | {paper('dev', 'on')} | {both('test', 'in')} "
            f"| {both('test', 'on')} |  ({time.perf_counter() - start:.0f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main()
