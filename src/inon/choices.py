"""The choices every stage shares, declared once as `Literal` types (the CLI validates them).

A function that takes a relation or a fold is annotated with these types; the tuples list the
values in their usual order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal, TypeVar

Relation = Literal["in", "on"]
Fold = Literal["train", "dev", "test"]
EvalFold = Literal["dev", "test"]
LabelSource = Literal["robot", "trials"]  # the robot's pair labels, or each trial's own
Crop = Literal["full", "turntable", "object"]  # how an object photo is cropped (features.vision)
ExecutorKind = Literal["local", "ray"]  # where parallel work runs (inon.parallel)
Resolution = Literal["full", "pooled"]  # a trial dataset's frames: as recorded, or 64x48
# Where M_att's window goes in a trial: found in its pre scan, or at its recorded target location
Locations = Literal["found", "given"]

RELATIONS: tuple[Relation, ...] = ("in", "on")
FOLDS: tuple[Fold, ...] = ("train", "dev", "test")
EVAL_FOLDS: tuple[EvalFold, ...] = ("dev", "test")
LABEL_SOURCES: tuple[LabelSource, ...] = ("robot", "trials")
CROPS: tuple[Crop, ...] = ("full", "turntable", "object")
DEFAULT_CROP: Crop = "full"  # chosen on All Pairs dev, see inon.features.vision
EXECUTOR_KINDS: tuple[ExecutorKind, ...] = ("local", "ray")
RESOLUTIONS: tuple[Resolution, ...] = ("full", "pooled")
LOCATIONS: tuple[Locations, ...] = ("found", "given")

C = TypeVar("C", bound=str)


def one_of(value: str, choices: Sequence[C]) -> C | None:
    """The choice `value` names, typed as the choices are, or None when it names none."""
    for choice in choices:
        if choice == value:
            return choice
    return None


def parser(choices: Sequence[C]) -> Callable[[str], C]:
    """A command-line parser (typer's `parser=`) for one of `choices`: the choice a value
    names, or a ValueError naming the choices (typer shows it as a usage error)."""

    def parse(value: str) -> C:
        found = one_of(value, choices)
        if found is None:
            raise ValueError(f"must be one of {', '.join(choices)}, not {value!r}")
        return found

    return parse


label_source = parser(LABEL_SOURCES)  # --labels
executor_kind = parser(EXECUTOR_KINDS)  # --executor
photo_crop = parser(CROPS)  # --crop
locations_source = parser(LOCATIONS)  # --locations
