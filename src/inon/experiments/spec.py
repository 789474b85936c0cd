"""The paper's tables as data: each row names its inputs and whether object layers are pretrained.

Adding a row to a table is one line. An ablated input is zeroed at train and test time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources


@dataclass(frozen=True)
class Row:
    label: str  # the paper's row name, also the key of its numbers in paper_numbers.json
    ego: bool
    language: bool
    vision: bool
    pretrained: bool = False
    # The egocentric detector: "paper" (M_ego, `inon.models.ego`) or "attention" (M_att,
    # `inon.models.ego_attention`, trained with ATTENTION_TRAINING).
    detector: str = "paper"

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
        return self.language or self.vision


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
# Table I: egocentric alone, with object data, with pretrained object data.
ATTENTION_ROW = Row("Ego att", True, False, False, detector="attention")
TABLE_I_ROWS = (
    Row("Ego", True, False, False),
    Row("Ego+L+V", True, True, True),
    Row("Ego+L+V pre", True, True, True, True),
    ATTENTION_ROW,  # not the paper's: beside its M_ego
)
# M_att's training (chosen on train pairs held out by target; the paper's M_ego keeps the
# paper's batch 8 and lr 0.01): fewer, larger steps at a lower rate.
ATTENTION_TRAINING = {"batch_size": 32, "lr": 0.003}
BASELINES = ("MC", "Random")


@cache
def paper_numbers() -> dict:
    """The paper's reported [mean, std] per table, fold, row and relation."""
    raw = resources.files("inon.experiments").joinpath("paper_numbers.json").read_text()
    return json.loads(raw)


def paper_value(table: str, fold: str, label: str, relation: str) -> tuple[float, float] | None:
    value = paper_numbers().get(table, {}).get(fold, {}).get(label, {}).get(relation)
    return None if value is None else (float(value[0]), float(value[1]))
