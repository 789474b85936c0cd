"""Speed of M_att training (`inon.models.ego_attention`): one Adam step of 10 stacked seeds x
batch 32 (ATTENTION_TRAINING's batch), and one evaluation pass over 540 trials, with the
convolutions' input in the channels-last layout (what M_att uses) against PyTorch's default
layout. The two run alternately in one process, so a loaded machine slows both alike. One
thread, as each experiment worker uses.

    .venv/bin/python benchmarks/bench_att_step.py [--steps 30] [--rounds 4]
"""

from __future__ import annotations

import argparse
import statistics
import time

SEEDS, BATCH, EVAL_TRIALS = 10, 32, 540


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=4)
    args = parser.parse_args()

    import torch
    from torch import Tensor
    from torch.nn import functional

    from inon.features.relief import RELIEF_CHANNELS, WINDOW
    from inon.models.ego_attention import (
        MOUTH_CHANNEL,
        OUTLINE_CHANNEL,
        AttentionConfig,
        StackedAttentionModels,
        build_attention_model,
    )

    class DefaultLayout(StackedAttentionModels):
        """M_att's stacked seeds with the convolutions' input left in the default layout."""

        def _conv(self, name: str, x: Tensor, shared: bool) -> Tensor:
            weight = self._params[f"{name}.weight"]
            flat = weight.reshape(-1, *weight.shape[2:])
            bias = self._params[f"{name}.bias"].reshape(-1)
            groups = 1 if shared else self.n_seeds
            return functional.conv2d(x.contiguous(), flat, bias, padding=1, groups=groups)

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    generator = torch.Generator().manual_seed(0)

    def relief(*shape: int) -> Tensor:
        x = torch.randn(*shape, RELIEF_CHANNELS, WINDOW, WINDOW, generator=generator)
        masks = [OUTLINE_CHANNEL, MOUTH_CHANNEL]
        x[..., masks, :, :] = (x[..., masks, :, :] > 0).float()
        return x

    train_x, shared_x = relief(SEEDS, BATCH), relief(EVAL_TRIALS)
    labels = torch.randint(0, 2, (SEEDS * BATCH,), generator=generator)
    models = [build_attention_model(AttentionConfig(), seed) for seed in range(SEEDS)]
    kinds = {"channels-last": StackedAttentionModels, "default layout": DefaultLayout}
    step_ms: dict[str, list[float]] = {name: [] for name in kinds}
    eval_ms: dict[str, list[float]] = {name: [] for name in kinds}
    for _ in range(args.rounds):
        for name, kind in kinds.items():
            stacked = kind(models)
            params = [param for _, param in stacked.named_parameters()]
            optimizer = torch.optim.Adam(params, lr=0.003, fused=True)

            def step(
                stacked: StackedAttentionModels = stacked, opt: torch.optim.Optimizer = optimizer
            ) -> None:
                opt.zero_grad()
                logits = stacked.train_logits({"relief": train_x})
                functional.cross_entropy(logits.reshape(-1, 2), labels).backward()
                opt.step()

            for _ in range(5):  # warm up
                step()
            started = time.perf_counter()
            for _ in range(args.steps):
                step()
            step_ms[name].append((time.perf_counter() - started) / args.steps * 1000)
            with torch.no_grad():
                started = time.perf_counter()
                stacked.eval_logits({"relief": shared_x})
                eval_ms[name].append((time.perf_counter() - started) * 1000)
    print(f"M_att, {SEEDS} seeds x batch {BATCH}; evaluation of {EVAL_TRIALS} trials; 1 thread")
    print(f"{'':16}{'step ms':>10}{'eval ms':>10}   (median of {args.rounds} rounds)")
    for name in kinds:
        per_step, evaluation = statistics.median(step_ms[name]), statistics.median(eval_ms[name])
        print(f"{name:16}{per_step:10.1f}{evaluation:10.1f}")
    ratio = statistics.median(step_ms["default layout"]) / statistics.median(
        step_ms["channels-last"]
    )
    print(f"speed-up of a training step: {ratio:.2f}x")


if __name__ == "__main__":
    main()
