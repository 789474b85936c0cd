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
Crop = Literal["full", "turntable", "object"]  # how an object photo is cropped (features.vision)

RELATIONS: tuple[Relation, ...] = ("in", "on")
FOLDS: tuple[Fold, ...] = ("train", "dev", "test")
EVAL_FOLDS: tuple[EvalFold, ...] = ("dev", "test")
LABEL_SOURCES: tuple[LabelSource, ...] = ("robot", "trials")
CROPS: tuple[Crop, ...] = ("full", "turntable", "object")
DEFAULT_CROP: Crop = "full"  # chosen on All Pairs dev, see inon.features.vision

_LABEL_SOURCES: dict[str, LabelSource] = {source: source for source in LABEL_SOURCES}


def label_source(value: str) -> LabelSource:
    """`value` as a LabelSource, or a ValueError naming the choices (the CLI's parser)."""
    try:
        return _LABEL_SOURCES[value]
    except KeyError:
        raise ValueError(f"must be one of {', '.join(LABEL_SOURCES)}, not {value!r}") from None
