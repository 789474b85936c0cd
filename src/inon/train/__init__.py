"""Training: the loop, the paper's protocol, and All Pairs pretraining."""

from inon.train.loop import Examples, History, fit, group_accuracy, predict_proba, vote
from inon.train.protocol import PAPER_SEEDS, SeedRuns, run_seeds, seed_everything

__all__ = [
    "PAPER_SEEDS",
    "Examples",
    "History",
    "SeedRuns",
    "fit",
    "group_accuracy",
    "predict_proba",
    "run_seeds",
    "seed_everything",
    "vote",
]
