"""The paper's tables as data: each row names its inputs and whether object layers are pretrained.

Adding a row to a table is one line. An ablated input is zeroed at train and test time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import TypedDict


@dataclass(frozen=True)
class Row:
    label: str  # the paper's row name, also the key of its numbers in paper_numbers.json
    ego: bool
    language: bool
    vision: bool
    pretrained: bool = False
    # The egocentric detector: "paper" (M_ego, `inon.models.ego`) or "attention" (M_att,
    # `inon.models.ego_attention`, trained with `attention_training(relation)`).
    detector: str = "paper"
    # Beyond the paper: geometry G (`inon.features.geometry`) and the physics prior P
    # (`inon.experiments.engine.physics_prior`) as inputs of a third, physical branch of the
    # object-data encoder; a row without them has the paper's encoder exactly.
    geometry: bool = False
    prior: bool = False
    # All Pairs trained on the share of crowd votes (soft targets) instead of the rounded
    # labels; for a "pre" row: pretrained on such an All Pairs row.
    soft: bool = False
    # M_att's widths (conv channels c1, c2, c3, hidden units; `inon.models.ego.EgoConfig`);
    # None: M_att's own.
    attention_widths: tuple[int, int, int, int] | None = None

    @property
    def physical(self) -> bool:
        return self.geometry or self.prior

    @property
    def zeroed_inputs(self) -> tuple[str, ...]:
        """Model inputs replaced by zeros (the ablation)."""
        out = []
        if not self.ego:
            out += ["color", "depth"]
        if not self.language:
            out.append("language_delta")
        if not self.vision:
            out.append("vision_delta")
        return tuple(out)

    @property
    def uses_object_data(self) -> bool:
        return self.language or self.vision or self.physical


def _object_rows(ego: bool) -> list[Row]:
    prefix = "Ego+" if ego else ""
    rows = []
    for language, vision, name in ((True, False, "L"), (False, True, "V"), (True, True, "L+V")):
        rows.append(Row(f"{prefix}{name}", ego, language, vision, False))
        rows.append(Row(f"{prefix}{name} pre", ego, language, vision, True))
    return rows


# Table A1: object data alone on All Pairs (no pretraining: All Pairs is what pretraining uses).
ALLPAIRS_ROWS = (
    Row("L", False, True, False),
    Row("V", False, False, True),
    Row("L+V", False, True, True),
)
# Table A2, the six rows without egocentric input, and the six with it.
ROBOT_NO_EGO_ROWS = tuple(_object_rows(ego=False))
ROBOT_EGO_ROWS = tuple(_object_rows(ego=True))
# Table II (the paper's results table): egocentric alone, with object data, with pretrained
# object data.
ATTENTION_ROW = Row("Ego att", True, False, False, detector="attention")
# M_att twice as wide (conv channels 16, 32, 32 and 64 hidden units, against 8, 16, 16 and 32),
# chosen on the dev-fold shifted sets for the shipped detector (docs/robustness.md); not in the
# paper's tables: `inon experiment train-model` and `robustness` train it by --row.
WIDE_ATTENTION_ROW = Row(
    "Ego att wide", True, False, False, detector="attention", attention_widths=(16, 32, 32, 64)
)
TABLE_II_ROWS = (
    Row("Ego", True, False, False),
    Row("Ego+L+V", True, True, True),
    Row("Ego+L+V pre", True, True, True, True),
    ATTENTION_ROW,  # not the paper's: beside its M_ego
)


class TrainOverrides(TypedDict, total=False):
    """Training settings of one model that differ from the table's (`TrainConfig` fields)."""

    batch_size: int
    lr: float
    balance_classes: bool


# M_att's training (chosen on train pairs held out by target; the paper's M_ego keeps the
# paper's batch 8 and lr 0.01): fewer, larger steps at a lower rate.
ATTENTION_TRAINING: TrainOverrides = {"batch_size": 32, "lr": 0.003}
# And for ON, whose train trials are 88% yes and whose dev errors were 5 false yes to 1 false
# no: each class weighs alike in the loss (adopted on dev by a rule fixed before the run).
ATTENTION_RELATION_TRAINING: dict[str, TrainOverrides] = {"on": {"balance_classes": True}}


def attention_training(relation: str) -> TrainOverrides:
    """M_att's training settings for `relation` that differ from the table's."""
    return ATTENTION_TRAINING | ATTENTION_RELATION_TRAINING.get(relation, {})


BASELINES = ("MC", "Random")
# The physics prior read as an answer, no training (`inon.experiments.engine.physical`).
PHYSICS_ROW = "physics, no training"
# A logistic regression on G and P alone, its L2 penalty chosen on dev
# (`inon.experiments.tables.linear`).
LINEAR_ROW = "G+P linear"


def _physical(label: str, pretrained: bool = False, soft: bool = False) -> Row:
    """A row without egocentric input named by its inputs: L, V, G, P joined with '+'."""
    inputs = label.split()[0].split("+")
    return Row(
        label,
        False,
        "L" in inputs,
        "V" in inputs,
        pretrained,
        geometry="G" in inputs,
        prior="P" in inputs,
        soft=soft,
    )


# Table A1's rows beyond the paper: geometry, the physics prior, soft crowd targets.
ALLPAIRS_PHYSICAL_ROWS = (
    _physical("G"),
    _physical("L+V+G"),
    _physical("L+V+G+P"),
    _physical("L+V soft", soft=True),
    _physical("L+V+G+P soft", soft=True),
)
# M_ego+obj with geometry G beside L+V (the object-data encoder's physical branch), on the
# RGB-D trials; not in the default tables (`inon experiment robotpairs --trials ... --row`).
EGO_GEOMETRY_ROWS = (
    Row("Ego+L+V+G", True, True, True, geometry=True),
    Row("Ego+L+V+G pre", True, True, True, True, geometry=True),
)
# Table A2's object-data rows beyond the paper (Robot Pairs, robot labels).
ROBOT_PHYSICAL_ROWS = (
    _physical("G"),
    _physical("G pre", pretrained=True),
    _physical("L+V+G"),
    _physical("L+V+G pre", pretrained=True),
    _physical("L+V+G+P"),
    _physical("L+V+G+P pre", pretrained=True),
    _physical("L+V+G+P pre-soft", pretrained=True, soft=True),
)


@cache
def paper_numbers() -> dict:
    """The paper's reported [mean, std] per table, fold, row and relation."""
    raw = resources.files("inon.experiments").joinpath("paper_numbers.json").read_text()
    return json.loads(raw)


def paper_value(table: str, fold: str, label: str, relation: str) -> tuple[float, float] | None:
    value = paper_numbers().get(table, {}).get(fold, {}).get(label, {}).get(relation)
    return None if value is None else (float(value[0]), float(value[1]))
