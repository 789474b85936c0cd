"""Apply the model-choice rule to `inon experiment learning-curve --joint` results.

The rule, written before the runs: per row and relation, the models are scratch,
pretrained (fine-tuned), pretrained alone and joint. A model other than scratch qualifies
iff its dev mean (10 seeds, each seed's best dev epoch) is at least scratch's dev mean plus
one dev pair; of those that qualify the highest dev is chosen; if none does, scratch is.
Only then is the chosen model's test set against the majority class.

usage: python docs/research/egocentric-attention/pretrain_choose.py RESULTS/learning_curve.json [...]
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path
from typing import Any

# Dev pairs of the default simulated Robot Pairs set (315 pairs: the paper's folds).
DEV_PAIRS = {"in": 47, "on": 58}
MODELS = ("scratch", "pretrained", "pretrained alone", "joint")


def models_of(result: dict[str, Any], point: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """{model: {dev, dev_std, test, test_std}} of one learning-curve point."""
    relation = point["relation"]
    out: dict[str, dict[str, Any]] = {
        name: {
            "dev": point[name]["dev_mean"],
            "dev_std": point[name]["dev_std"],
            "test": point[name]["mean"],
            "test_std": point[name]["std"],
        }
        for name in ("scratch", "pretrained", "joint")
        if name in point
    }
    alone = result["meta"]["pretrain"]["best_epochs_and_dev"][relation]
    out["pretrained alone"] = {
        "dev": statistics.fmean(alone["dev"]),
        "dev_std": statistics.pstdev(alone["dev"]),
        "test": statistics.fmean(alone["test"]),
        "test_std": statistics.pstdev(alone["test"]),
    }
    return out


def choose(models: dict[str, dict[str, Any]], relation: str) -> tuple[str, float]:
    """The chosen model by the rule, and the dev bar a model had to reach."""
    bar = models["scratch"]["dev"] + 1 / DEV_PAIRS[relation]
    qualified = [m for m in MODELS[1:] if m in models and models[m]["dev"] >= bar - 1e-9]
    if not qualified:
        return "scratch", bar
    return max(qualified, key=lambda m: models[m]["dev"]), bar


def main(paths: list[str]) -> None:
    for path in paths:
        result = json.loads(Path(path).read_text())
        row = result["meta"]["model"]
        for point in result["points"]:
            relation = point["relation"]
            models = models_of(result, point)
            chosen, bar = choose(models, relation)
            majority = result["majority_class"][relation]["test"]
            print(f"## {row} {relation.upper()} ({path}): qualifying dev bar {bar:.3f}")
            print("| model | dev | test, honest |")
            print("|---|---:|---:|")
            for name in MODELS:
                m = models[name]
                mark = " (chosen)" if name == chosen else ""
                print(
                    f"| {name}{mark} | {m['dev']:.3f} ± {m['dev_std']:.3f} "
                    f"| {m['test']:.3f} ± {m['test_std']:.3f} |"
                )
            print(f"| majority class (train pairs' answer) | | {majority:.3f} |")
            print(f"| the other constant answer | | {1 - majority:.3f} |\n")


if __name__ == "__main__":
    main(sys.argv[1:])
