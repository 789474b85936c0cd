"""New objects through the registry: the honest check and the speed of registering + answering.

    .venv/bin/python benchmarks/bench_registry.py [--epochs 30] [--seeds 1 2 3]

1. The object-data prior ("L+V", what `inon predict` answers with when given no scan) is
   trained on the train Robot Pairs only (robot labels; epoch chosen on dev), so no test-fold
   object is seen. Every test-fold object is then registered under a new name from its photo
   and expressions, and every test Robot Pair is answered twice: through the registry (new
   names, embeddings computed from the registered photos with the model's encoders) and
   through the built-in path (the embeddings saved with the model). Prints the largest
   difference between the two and the test accuracy through the registry, per seed.
2. Registering one more object (photo copied, embedded with the default encoders, entry
   written) and answering a pair with it, after the encoders are loaded once: median of 5.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from inon.data import load_objects, load_robot_pairs
from inon.experiments.engine.config import TrainConfig
from inon.experiments.training.object_prior import train_prior
from inon.features import EmbeddingCache, encode_objects
from inon.features.objects import embed_registered, encoders_from_names
from inon.models.ego import EgoConfig, build_ego_model
from inon.objects import ObjectInfo, ObjectRegistry
from inon.objects_cli import DEFAULT_ENCODERS
from inon.predict import Predictor, save_predictor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    args = parser.parse_args()
    torch.set_num_threads(1)
    objects = load_objects()
    embeddings = encode_objects(objects, cache=EmbeddingCache())
    robot = load_robot_pairs(objects=objects)
    test_on = robot.get("test", "on")
    test_in = robot.get("test", "in")
    with tempfile.TemporaryDirectory() as tmp:
        registry = ObjectRegistry.open(Path(tmp) / "registry", create=True)
        for info in objects.in_fold("test"):
            registry.add(
                "mine-" + info.name,
                photos=list(info.image_paths),
                descriptions=[" ".join(t) for t in info.expressions],
                paper=objects,
                container=info.is_container,
            )
        print(f"registered {len(registry)} test-fold objects under new names")
        ego = EgoConfig()  # the scans' model plays no part in a prior answer
        for seed in args.seeds:
            prior, meta = train_prior(
                embeddings,
                robot,
                row_label="L+V",
                seed=seed,
                config=TrainConfig(seeds=(seed,), epochs=args.epochs),
                pretrained_dir=None,
                relations=("in", "on"),
            )
            folder = Path(tmp) / f"model-{seed}"
            save_predictor(
                folder,
                {"on": build_ego_model(ego, seed)},
                embeddings=embeddings,
                prior=prior,
                prior_metadata=meta.to_json(),
            )
            predictor = Predictor.load(folder, registry=registry)
            line = [f"seed {seed}:"]
            for relation, pairs in (("in", test_in), ("on", test_on)):
                grasped = [p.grasped for p in pairs]
                target = [p.target for p in pairs]
                built_in = predictor.predict_prior_many(grasped, target)
                through = predictor.predict_prior_many(
                    ["mine-" + g for g in grasped], ["mine-" + t for t in target]
                )
                key = f"p_{relation}"
                diff = max(
                    abs(getattr(a, key) - getattr(b, key))
                    for a, b in zip(built_in, through, strict=True)
                )
                correct = [
                    int(getattr(b, key) >= 0.5) == p.label(relation)
                    for b, p in zip(through, pairs, strict=True)
                ]
                epoch = meta.relations[relation].kept.best_epoch
                line.append(
                    f"{relation.upper()} test {np.mean(correct):.3f} ({len(pairs)} pairs, "
                    f"epoch {epoch} by dev {meta.relations[relation].kept.dev_accuracy:.3f}), "
                    f"largest registry/built-in difference {diff:.1e};"
                )
            print(" ".join(line))

        # 2. speed: encoders loaded once, then register + answer
        vision, language = encoders_from_names(DEFAULT_ENCODERS)
        first = next(iter(objects))
        start = time.perf_counter()
        embed_registered([first], ObjectRegistry(Path(tmp) / "warm"), vision, language)
        print(f"first load of the encoders + one object: {time.perf_counter() - start:.1f} s")
        predictor.object_embeddings(["mine-" + objects.in_fold("test")[0].name])  # its encoders

        def embed(new: ObjectInfo) -> None:
            embed_registered([new], registry, vision, language)

        times = []
        sources = list(objects.in_fold("dev"))[:5]
        for index, info in enumerate(sources):
            start = time.perf_counter()
            registry.add(
                f"fresh-{index}",
                photos=list(info.image_paths),
                descriptions=[" ".join(t) for t in info.expressions],
                paper=objects,
                check=embed,
            )
            predictor.refresh_objects()  # a running predictor (a server) sees the new object
            predictor.predict_prior(grasped=f"fresh-{index}", target="065-a_cups")
            times.append(time.perf_counter() - start)
        print(
            f"register one object (1 photo) and answer for it, encoders loaded: median "
            f"{statistics.median(times) * 1000:.0f} ms, max {max(times) * 1000:.0f} ms"
        )


if __name__ == "__main__":
    main()
