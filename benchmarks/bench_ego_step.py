"""Speed of M_ego training: one Adam step of 10 stacked seeds x batch 8 (the paper's protocol),
and one evaluation pass over 540 trials (the Robot Pairs dev + test folds), for each conv
backend (`inon.models.convpool`: the C kernel, and PyTorch's grouped conv2d + max_pool2d). One
thread, as each experiment worker uses.

    .venv/bin/python benchmarks/bench_ego_step.py [--steps 200]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

SEEDS, BATCH, EVAL_TRIALS = 10, 8, 540


def _measure(steps: int) -> dict[str, float | str]:
    import torch
    from torch import nn

    from inon.models.convpool import conv_backend
    from inon.models.ego import EgoConfig, EgoModel, StackedEgoModels, build_ego_model
    from inon.models.inputs import ModelInputs, model_inputs

    torch.set_num_threads(1)
    # Random inputs drive the Ego model's gradients into denormal floats, which are ~100x
    # slower on this CPU; real trials do not (3 epochs on the simulated set take the same time
    # either way), so flush them to keep this a measure of the kernels.
    torch.set_flush_denormal(True)
    generator = torch.Generator().manual_seed(0)
    result: dict[str, float | str] = {"backend": conv_backend()}
    for name, config in (
        ("Ego", EgoConfig()),
        ("Ego+L+V", EgoConfig(object_data=True, vision_dim=1280, language_dim=50)),
    ):
        stacked = EgoModel.stack([build_ego_model(config, seed) for seed in range(SEEDS)])
        assert isinstance(stacked, StackedEgoModels)  # not the attention detector's stack
        params = [param for _, param in stacked.named_parameters()]
        optimizer = torch.optim.Adam(params, lr=0.01, fused=True)

        def batch(shape: tuple[int, ...]) -> ModelInputs:
            return model_inputs(
                color=torch.randn(*shape, 4, 48, 64, generator=generator),
                depth=torch.randn(*shape, 1, 48, 64, generator=generator),
                vision_delta=torch.randn(*shape, 1280, generator=generator),
                language_delta=torch.randn(*shape, 50, generator=generator),
            )

        inputs = batch((SEEDS, BATCH))
        labels = torch.randint(0, 2, (SEEDS * BATCH,), generator=generator)

        def step(
            optimizer: torch.optim.Optimizer = optimizer,
            inputs: dict[str, torch.Tensor] = inputs,
            labels: torch.Tensor = labels,
            stacked: StackedEgoModels = stacked,
        ) -> None:
            optimizer.zero_grad()
            logits = stacked.train_logits(inputs)
            nn.functional.cross_entropy(logits.reshape(-1, 2), labels).backward()
            optimizer.step()

        for _ in range(max(10, steps // 4)):  # warm up (allocator, caches)
            step()
        started = time.perf_counter()
        for _ in range(steps):
            step()
        result[f"{name} step ms"] = (time.perf_counter() - started) / steps * 1000
        shared = batch((EVAL_TRIALS,))
        with torch.no_grad():
            stacked.eval_logits(shared)
            started = time.perf_counter()
            for _ in range(5):
                stacked.eval_logits(shared)
        result[f"{name} eval ms"] = (time.perf_counter() - started) / 5 * 1000
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.inner:
        print(json.dumps(_measure(args.steps)))
        return
    rows = []
    for backend in ("c", "torch"):
        run = subprocess.run(
            [sys.executable, __file__, "--inner", "--steps", str(args.steps)],
            env=os.environ | {"INON_CONV_BACKEND": backend},
            capture_output=True,
            text=True,
            check=True,
        )
        rows.append(json.loads(run.stdout.strip().splitlines()[-1]))
    keys = [k for k in rows[0] if k != "backend"]
    print(f"{SEEDS} seeds x batch {BATCH}; evaluation of {EVAL_TRIALS} trials; 1 thread")
    print(f"{'':18}" + "".join(f"{row['backend']:>10}" for row in rows) + "   speed-up")
    for key in keys:
        values = [row[key] for row in rows]
        print(
            f"{key:18}" + "".join(f"{v:10.1f}" for v in values) + f"   {values[1] / values[0]:.1f}x"
        )


if __name__ == "__main__":
    main()
