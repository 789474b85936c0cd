"""Inference speed: one trial through `Predictor` (RGB-D features + IN and ON models).

Saves an M_ego+obj model folder (IN and ON, with the real object embeddings; the weights are
freshly initialised, which does not change the work done), loads it with `Predictor.load`, then
times, as the median of many repeats (spread over `--rounds` rounds of all cases) after a
warm-up:
  1. the RGB-D features alone, from 640x480 scans (pooled here: `inon.trials.pool`, timed
     alone too) and from 64x48 scans;
  2. the two models alone on one trial's features;
  3. `Predictor.predict` end to end, from 640x480 and from 64x48 scans;
  4. reading the scans from a two-frame ROS 1 bag plus predicting (what `inon predict --bag`
     does after loading);
  5. M_att (fresh weights) from 640x480 scans: finding the target in the pre scan, and with
     the target location given as a pixel, a box and a 3D point with intrinsics;
with 1 and 2 torch threads: the median wall time, and (1 thread) the median CPU time of this
process, which other work on a shared machine inflates far less. Also the one-off
`Predictor.load` time.

    .venv/bin/python benchmarks/bench_inference.py [--repeats 200] [--rounds 5] [--root DIR]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from inon.data import load_objects
from inon.features.objects import encode_objects
from inon.features.rgbd import rgbd_features
from inon.ingest.bagwriter import synthetic_frames, write_bag
from inon.ingest.scans import read_bag_scans
from inon.ingest.units import metres_from_millimetres
from inon.models.ego import EgoConfig, build_ego_model
from inon.models.inputs import model_inputs
from inon.predict import Predictor, Scan, save_predictor
from inon.trials import TargetLocation, Trial, pool

GRASPED, TARGET = "063-f_marbles", "065-a_cups"


def timed_ms(function: Callable[[], object], repeats: int) -> tuple[list[float], list[float]]:
    """Wall and CPU (this process) milliseconds of `repeats` calls, after a warm-up."""
    for _ in range(max(3, repeats // 20)):
        function()
    times, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        function()
        times.append(1000 * (time.perf_counter() - start))
        cpu.append(1000 * (time.process_time() - start_cpu))
    return times, cpu


def scans_from_frames() -> tuple[Trial, Scan, Scan, Scan, Scan, list]:
    frames = list(synthetic_frames(2, seed=7))
    # float32 metres, NaN invalid: what every reader (files, uploads, bags, ROS) gives
    full = [Scan(f.rgb, metres_from_millimetres(f.depth_mm)) for f in frames]
    trial = Trial(
        grasped=GRASPED,
        target=TARGET,
        trial=0,
        pre_rgb=full[0].rgb,
        post_rgb=full[1].rgb,
        pre_depth=full[0].depth.astype(np.float32),
        post_depth=full[1].depth.astype(np.float32),
        intrinsics=None,
        label_in=None,
        label_on=None,
        source="bench",
    )
    pooled = pool(trial)
    return (
        trial,
        full[0],
        full[1],
        Scan(pooled.pre_rgb, pooled.pre_depth),
        Scan(pooled.post_rgb, pooled.post_depth),
        frames,
    )


def _attention_widths(text: str | None) -> tuple[int, int, int, int] | None:
    """--attention-widths 'c1,c2,c3,hidden' as four widths (None: M_att's own)."""
    if text is None:
        return None
    c1, c2, c3, hidden = (int(w) for w in text.split(","))
    return c1, c2, c3, hidden


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200, help="calls timed per case")
    parser.add_argument("--rounds", type=int, default=5, help="rounds the repeats are spread over")
    parser.add_argument("--root", type=Path, default=None, help="the paper's data directory")
    parser.add_argument(
        "--attention-widths",
        default=None,
        help="M_att's widths c1,c2,c3,hidden (e.g. 16,32,32,64: the 'Ego att wide' row); "
        "default: M_att's own",
    )
    args = parser.parse_args()
    widths = _attention_widths(args.attention_widths)

    embeddings = encode_objects(load_objects(args.root))
    config = EgoConfig(
        object_data=True,
        vision_dim=embeddings.vision.shape[1],
        language_dim=embeddings.language.shape[1],
    )
    trial, pre, post, pre_small, post_small, frames = scans_from_frames()
    with tempfile.TemporaryDirectory(prefix="inon-bench-inference-") as folder:
        model_dir = Path(folder) / "model"
        models = {"in": build_ego_model(config, 1), "on": build_ego_model(config, 2)}
        save_predictor(model_dir, models, embeddings=embeddings)
        start = time.perf_counter()
        predictor = Predictor.load(model_dir, root=args.root)
        load_seconds = time.perf_counter() - start
        bag = write_bag(Path(folder) / "trial.bag", frames)
        attention_dir = Path(folder) / "attention"
        attention_config = EgoConfig(detector="attention", attention_widths=widths)
        save_predictor(
            attention_dir,
            {
                "in": build_ego_model(attention_config, 1),
                "on": build_ego_model(attention_config, 2),
            },
        )
        attention = Predictor.load(attention_dir, root=args.root)
        # the synthetic scene's box, where the robot aimed: its pixels stand 15 cm out
        rows, cols = np.nonzero(
            np.nan_to_num(pre.depth) < np.nanmedian(pre.depth, axis=1)[:, None] - 0.1
        )
        u, v = float(cols.mean()), float(rows.mean())
        fx = fy = 615.0
        cx, cy, z = 319.5, 239.5, 0.6
        located = {
            "pixel": TargetLocation(pixel=(u, v), image_size=(640, 480)),
            "box": TargetLocation(
                box=(cols.min(), rows.min(), cols.max() + 1, rows.max() + 1), image_size=(640, 480)
            ),
            "3D point": TargetLocation(
                point_m=((u - cx) * z / fx, (v - cy) * z / fy, z), intrinsics=(fx, fy, cx, cy)
            ),
        }

        print(f"Predictor.load (M_ego+obj, IN + ON, 90 object embeddings): {load_seconds:.2f} s")
        load = os.getloadavg()[0]
        print(
            f"median of {args.repeats} repeats in {args.rounds} rounds, milliseconds per trial "
            f"(load average {load:.1f})"
        )
        color, depth = rgbd_features(pre.rgb, post.rgb, pre.depth, post.depth)
        vision, language = embeddings.pair_deltas([GRASPED], [TARGET])
        inputs = model_inputs(
            color=color[None], depth=depth[None], vision_delta=vision, language_delta=language
        )

        def models_only() -> None:
            with torch.inference_mode():
                for model in predictor.saved.models.values():
                    torch.softmax(model(**inputs), 1)

        threads = torch.get_num_threads()
        cases: list[tuple[str, Callable[[], object]]] = [
            (
                "features, 640x480 scans",
                lambda: rgbd_features(pre.rgb, post.rgb, pre.depth, post.depth),
            ),
            ("  of which inon.trials.pool", lambda: pool(trial)),
            (
                "features, 64x48 scans",
                lambda: rgbd_features(
                    pre_small.rgb, post_small.rgb, pre_small.depth, post_small.depth
                ),
            ),
            ("IN + ON models on the features", models_only),
            (
                "predict, 640x480 scans",
                lambda: predictor.predict(pre, post, grasped=GRASPED, target=TARGET),
            ),
            (
                "predict, 64x48 scans",
                lambda: predictor.predict(pre_small, post_small, grasped=GRASPED, target=TARGET),
            ),
            (
                "read 2-frame bag + predict",
                lambda: predictor.predict(*read_bag_scans(bag), grasped=GRASPED, target=TARGET),
            ),
            (
                "M_att predict, 640x480, found",
                lambda: attention.predict(pre, post, grasped=GRASPED, target=TARGET),
            ),
        ]

        def given(at: TargetLocation) -> Callable[[], object]:
            return lambda: attention.predict(
                pre, post, grasped=GRASPED, target=TARGET, target_location=at
            )

        for name, location in located.items():
            cases.append((f"M_att predict, 640x480, {name}", given(location)))
        for _, location in located.items():
            answer = attention.predict(
                pre, post, grasped=GRASPED, target=TARGET, target_location=location
            )
            assert answer.looked_at is not None and answer.looked_at.source == "given"
        print(f"{'':34s} {'1 thread':>10s} {'2 threads':>10s} {'CPU, 1 thread':>14s}")
        # Every case is timed in each of several rounds, so that a burst of other work on the
        # machine falls on all cases alike rather than on whichever ran at that moment.
        wall: dict[tuple[str, int], list[float]] = {}
        cpu: dict[str, list[float]] = {}
        per_round = max(1, args.repeats // args.rounds)
        for _ in range(args.rounds):
            for name, function in cases:
                for count in (1, 2):
                    torch.set_num_threads(count)
                    times, cpu_times = timed_ms(function, per_round)
                    wall.setdefault((name, count), []).extend(times)
                    if count == 1:
                        cpu.setdefault(name, []).extend(cpu_times)
        for name, _ in cases:
            one, two = (statistics.median(wall[name, count]) for count in (1, 2))
            print(f"{name:34s} {one:10.2f} {two:10.2f} {statistics.median(cpu[name]):14.2f}")
        print(f"load average {os.getloadavg()[0]:.1f} at the end")
        torch.set_num_threads(threads)


if __name__ == "__main__":
    main()
