"""The candidate changes tried for M_att's ON evaluated on dev only.

    .venv/bin/python docs/research/egocentric-attention/att_on_candidates.py prep TRIAL_SET FOLDER
    .venv/bin/python docs/research/egocentric-attention/att_on_candidates.py run FOLDER NAME [key=value ...]
    .venv/bin/python docs/research/egocentric-attention/att_on_candidates.py stats FOLDER

`prep` computes the examples of both relations once (as `inon experiment robotpairs --trials
TRIAL_SET --labels trials` does) and keeps them in FOLDER. `run` trains M_att for one
relation, 10 seeds x 30 epochs at M_att's batch 32 and rate .003, evaluates dev after every
epoch and nothing else (the test fold is never computed), and writes FOLDER/cand-NAME.json:
the mean over the seeds of each seed's best dev accuracy (the honest protocol's dev figure),
the epochs chosen and the wrong dev pairs per seed by target. `stats` trains nothing: for ON's
train and dev trials (never test) it prints how well each of `inside_share`'s two shares
(changed, raised) tells ON from not ON (ROC AUC), how many trials of each label have a raised
share under .12 (the mask oracle's ON threshold), and the train no-trials by target. Options:

    relation=in|on   balance=yes|no (class-balanced loss)   summ=default|change
    share=off|changed|raised (AttentionConfig.inside_share)   augment=none|flip
    seeds=10   epochs=30

With relation=in balance=no or relation=on balance=yes (and the rest left as they are) it gives
the dev figures of `inon experiment robotpairs --trials TRIAL_SET --labels trials --row
"Ego att"` on the code it runs with, bit for bit.
"""

from __future__ import annotations

import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch
from torch import nn

from inon.choices import FOLDS, Relation
from inon.experiments.engine.context import prepare
from inon.experiments.tables.egocentric.examples import (
    examples_file,
    labelled_examples,
    load_examples,
    save_examples,
)
from inon.models.ego import EgoConfig, build_ego_model
from inon.models.ego_attention import AttentionConfig, build_attention_model, inside_scalars
from inon.train.augment import Augmentation
from inon.train.loop import Examples
from inon.train.protocol import run_seeds


def prep(dataset: str, out: str) -> None:
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    _, prepared = labelled_examples(dataset, prepare(None), "trials", ["in", "on"])
    for relation, by_fold in prepared.examples.items():
        for fold, examples in by_fold.items():
            save_examples(examples_file(folder, relation, fold), examples)
    (folder / "pairs.json").write_text(json.dumps(prepared.pairs))
    print({r: {f: len(e) for f, e in b.items()} for r, b in prepared.examples.items()})


def run(out: str, name: str, *options: str) -> None:
    opts = dict(option.split("=", 1) for option in options)
    relation: Relation = "on" if opts.get("relation", "on") == "on" else "in"
    change = opts.get("summ", "default") == "change"
    share = opts.get("share", "off")
    folder = Path(out)
    loaded = {f: load_examples(examples_file(folder, relation, f)) for f in FOLDS}
    examples = {  # M_att reads the relief input only
        f: Examples({"relief": e.inputs["relief"]}, e.labels, e.groups) for f, e in loaded.items()
    }
    pairs = json.loads((folder / "pairs.json").read_text())[relation]["dev"]

    def build(seed: int) -> nn.Module:
        if change or share != "off":
            config = AttentionConfig(change_summaries=change, inside_share=share)
            return build_attention_model(config, seed)
        return build_ego_model(EgoConfig(detector="attention"), seed)

    start = time.process_time()
    runs = run_seeds(
        build,
        examples["train"],
        {"dev": examples["dev"]},
        tuple(range(1, int(opts.get("seeds", 10)) + 1)),
        epochs=int(opts.get("epochs", 30)),
        batch_size=32,
        lr=0.003,
        keep_state_for=None,
        augment=Augmentation(flip=True) if opts.get("augment") == "flip" else None,
        balance_classes=opts.get("balance", "no") == "yes",
    )
    dev = runs.per_seed_paper("dev")  # each seed's best dev epoch: the honest dev figure
    wrong: dict[str, float] = defaultdict(float)
    predictions = runs.honest_predictions("dev")
    for seed in predictions:
        for (_, target, label), said in zip(pairs, seed, strict=True):
            wrong[target] += (said != label) / len(predictions)
    result = {
        "name": name,
        "options": opts,
        "dev_mean": float(np.mean(dev)),
        "dev_std": float(np.std(dev)),
        "dev_per_seed": dev,
        "epochs_chosen": runs.honest_epochs("dev"),
        "final_train_loss": [h.train_loss[-1] for h in runs.histories],
        "dev_wrong_per_seed_by_target": dict(wrong),
        "cpu_s": time.process_time() - start,
    }
    (folder / f"cand-{name}.json").write_text(json.dumps(result, indent=1))
    print(json.dumps({k: v for k, v in result.items() if k != "dev_per_seed"}, indent=1))


def _auc(score: np.ndarray, label: np.ndarray) -> float:
    """ROC AUC: the chance a random yes-trial scores above a random no-trial (ties half)."""
    yes, no = score[label == 1], score[label == 0]
    return float((yes[:, None] > no).mean() + 0.5 * (yes[:, None] == no).mean())


def stats(out: str) -> None:
    folder = Path(out)
    pairs = json.loads((folder / "pairs.json").read_text())["on"]
    for fold in ("train", "dev"):
        examples = load_examples(examples_file(folder, "on", fold))
        relief, label = examples.inputs["relief"][:, None], examples.labels.numpy()
        share = {
            kind: inside_scalars(relief, raised=kind == "raised")[:, 0, 0].numpy()
            for kind in ("changed", "raised")
        }
        low = share["raised"] < 0.12
        found: dict[str, object] = {
            f"auc_{kind}": round(_auc(value, label), 3) for kind, value in share.items()
        }
        found |= {
            "raised_below_.12": {
                "no": int((low & (label == 0)).sum()),
                "yes": int((low & (label == 1)).sum()),
            },
            "trials": {"no": int((label == 0).sum()), "yes": int((label == 1).sum())},
        }
        if fold == "train":
            by_target: dict[str, int] = defaultdict(int)
            groups = examples.groups.numpy()
            for group, (_, target, _) in zip(
                sorted(set(groups.tolist())), pairs[fold], strict=True
            ):
                by_target[target] += int(((groups == group) & (label == 0)).sum())
            found["no_trials_by_target"] = {t: n for t, n in by_target.items() if n}
        print(fold, json.dumps(found))


if __name__ == "__main__":
    torch.set_num_threads(1)
    command, *arguments = sys.argv[1:]
    if command == "prep":
        prep(*arguments)
    elif command == "stats":
        stats(*arguments)
    else:
        run(*arguments)
