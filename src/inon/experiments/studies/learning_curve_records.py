"""The sim-to-real learning curve's results (`inon experiment learning-curve`,
`inon.experiments.studies.learning_curve`): a `LearningCurve` of `CurvePoint`s, with
`CurveFigures` per model compared. Turned into JSON by `to_json` (key for key as written
before these types) and read back, checked, by `from_json` (`inon.records.RecordError`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NotRequired, TypedDict, cast

from inon.choices import RELATIONS, Relation
from inon.records import RecordError, checked_object, is_number


class CurveFiguresJSON(TypedDict):
    mean: float
    std: float
    per_seed: list[float]
    dev_mean: float
    dev_std: float
    dev_per_seed: list[float]
    epochs: list[int]


class CurvePointJSON(TypedDict):
    relation: Relation
    pairs: int
    scratch: CurveFiguresJSON
    pretrained: CurveFiguresJSON
    joint: NotRequired[CurveFiguresJSON]


class LearningCurveJSON(TypedDict):
    experiment: str
    meta: dict[str, object]
    majority_class: dict[str, dict[str, float]]
    points: list[CurvePointJSON]


def _numbers(value: Any, where: str, key: str) -> tuple[Any, ...]:
    if not isinstance(value, list) or not all(map(is_number, value)):
        raise RecordError(f"{where}: {key} is not a list of numbers")
    return tuple(value)


@dataclass(frozen=True)
class CurveFigures:
    """One model's figures at one point of a learning curve: per seed the test accuracy at
    the epoch chosen on dev, that dev accuracy and that epoch; the test and dev mean and
    standard deviation over seeds."""

    mean: float
    std: float
    per_seed: tuple[float, ...]
    dev_mean: float
    dev_std: float
    dev_per_seed: tuple[float, ...]
    epochs: tuple[int, ...]

    def to_json(self) -> CurveFiguresJSON:
        return CurveFiguresJSON(
            mean=self.mean,
            std=self.std,
            per_seed=list(self.per_seed),
            dev_mean=self.dev_mean,
            dev_std=self.dev_std,
            dev_per_seed=list(self.dev_per_seed),
            epochs=list(self.epochs),
        )

    @classmethod
    def from_json(cls, value: Any, where: str) -> CurveFigures:
        value = checked_object(value, where)
        for key in ("mean", "std", "dev_mean", "dev_std"):
            if not is_number(value.get(key)):
                raise RecordError(f"{where}: {key} is not a number")
        return cls(
            float(value["mean"]),
            float(value["std"]),
            _numbers(value.get("per_seed"), where, "per_seed"),
            float(value["dev_mean"]),
            float(value["dev_std"]),
            _numbers(value.get("dev_per_seed"), where, "dev_per_seed"),
            _numbers(value.get("epochs"), where, "epochs"),
        )


CURVE_KINDS = ("scratch", "pretrained", "joint")  # the models a learning curve compares


@dataclass(frozen=True)
class CurvePoint:
    """A learning curve at `pairs` fine-tuning pairs of one relation: M_ego from scratch,
    pretrained then fine-tuned, and (a joint curve) trained on both sets together."""

    relation: Relation
    pairs: int
    scratch: CurveFigures
    pretrained: CurveFigures
    joint: CurveFigures | None = None

    def of(self, kind: str) -> CurveFigures | None:
        """The figures of one of `CURVE_KINDS`."""
        return {"scratch": self.scratch, "pretrained": self.pretrained, "joint": self.joint}[kind]

    def to_json(self) -> CurvePointJSON:
        out = CurvePointJSON(
            relation=self.relation,
            pairs=self.pairs,
            scratch=self.scratch.to_json(),
            pretrained=self.pretrained.to_json(),
        )
        if self.joint is not None:
            out["joint"] = self.joint.to_json()
        return out

    @classmethod
    def from_json(cls, value: Any, index: int) -> CurvePoint:
        """Point `index` of a learning curve's "points", checked."""
        where = f"point {index}"
        value = checked_object(value, where)
        if value.get("relation") not in RELATIONS:
            raise RecordError(f"{where}: relation {value.get('relation')!r} not in {RELATIONS}")
        if not isinstance(value.get("pairs"), int):
            raise RecordError(f"{where}: pairs is not a number of pairs")
        for kind in ("scratch", "pretrained"):
            if kind not in value:
                raise RecordError(f"{where} has no {kind!r}")
        joint = value.get("joint")
        return cls(
            cast(Relation, value["relation"]),
            int(value["pairs"]),
            CurveFigures.from_json(value["scratch"], f"{where} scratch"),
            CurveFigures.from_json(value["pretrained"], f"{where} pretrained"),
            None if joint is None else CurveFigures.from_json(joint, f"{where} joint"),
        )


@dataclass(frozen=True)
class LearningCurve:
    """A learning curve's results file: meta (settings, the pretraining set; JSON as it is),
    each relation's majority class, and the points."""

    meta: dict[str, Any]
    # Per relation, per fold (dev, test): the accuracy of always giving the train majority.
    majority_class: dict[str, dict[str, float]]
    points: tuple[CurvePoint, ...]

    def to_json(self) -> LearningCurveJSON:
        return LearningCurveJSON(
            experiment="learning_curve",
            meta=self.meta,
            majority_class=self.majority_class,
            points=[point.to_json() for point in self.points],
        )

    @classmethod
    def from_json(cls, value: Any) -> LearningCurve:
        if not isinstance(value, dict) or not isinstance(value.get("points"), list):
            raise RecordError("not a learning curve: no 'points' list")
        meta, majority = value.get("meta") or {}, value.get("majority_class") or {}
        if not isinstance(meta, dict) or not isinstance(majority, dict):
            raise RecordError("'meta' and 'majority_class' must be objects")
        points = tuple(CurvePoint.from_json(p, i) for i, p in enumerate(value["points"]))
        return cls(meta, majority, points)
