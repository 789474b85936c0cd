"""The choices every stage shares, declared once as `Literal` types (the CLI validates them).

A function that takes a relation or a fold is annotated with these types; the tuples list the
values in their usual order.
"""

from __future__ import annotations

from typing import Literal

Relation = Literal["in", "on"]
Fold = Literal["train", "dev", "test"]
EvalFold = Literal["dev", "test"]
LabelSource = Literal["robot", "trials"]  # the robot's pair labels, or each trial's own

RELATIONS: tuple[Relation, ...] = ("in", "on")
FOLDS: tuple[Fold, ...] = ("train", "dev", "test")
EVAL_FOLDS: tuple[EvalFold, ...] = ("dev", "test")
LABEL_SOURCES: tuple[LabelSource, ...] = ("robot", "trials")
