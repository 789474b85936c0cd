"""The typed results of `inon experiment robustness` (`inon.experiments.studies.robustness`):
per test set and detector the accuracy on the test fold's Robot Pairs beside the set's majority
class,
and the hardest trials with where the detector looked. Built typed, turned into JSON once by
`RobustnessResults.to_json`, read back (checked) by `RobustnessResults.from_json`."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Literal

from inon.choices import RELATIONS, Relation
from inon.experiments.engine.record_json import record_json
from inon.records import RecordError, checked_object, is_number

# in-domain: a detector's own training set's test fold; evaluation: another set of the
# training domains (e.g. a hard set whose answers are balanced); shift: a held-out domain.
SetKind = Literal["in-domain", "evaluation", "shift"]
SET_KINDS: tuple[SetKind, ...] = ("in-domain", "evaluation", "shift")
EXPERIMENT = "robustness"


def _numbers(value: Any, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or not all(is_number(v) for v in value):
        raise RecordError(f"{where} is not a list of numbers")
    return tuple(float(v) for v in value)


def _relation(value: Any, where: str) -> Relation:
    for relation in RELATIONS:
        if value == relation:
            return relation
    raise RecordError(f"{where}: relation must be one of {RELATIONS}, got {value!r}")


@dataclass(frozen=True)
class Majority:
    """One test set's answer counts for one relation: the test fold's pairs and trials, the
    share of pairs whose label is yes, and the accuracy of always giving the set's own more
    common answer (the constant a detector must beat on that set)."""

    relation: Relation
    pairs: int
    trials: int
    yes_share: float
    answer: Literal["yes", "no"]
    accuracy: float

    @classmethod
    def from_json(cls, value: Any, where: str) -> Majority:
        value = checked_object(value, where)
        for key in ("pairs", "trials"):
            if not isinstance(value.get(key), int):
                raise RecordError(f"{where}: {key} is not a count")
        if not (is_number(value.get("yes_share")) and is_number(value.get("accuracy"))):
            raise RecordError(f"{where}: yes_share and accuracy must be numbers")
        answer = value.get("answer")
        if answer not in ("yes", "no"):
            raise RecordError(f"{where}: answer must be yes or no")
        return cls(
            _relation(value.get("relation"), where),
            value["pairs"],
            value["trials"],
            float(value["yes_share"]),
            "yes" if answer == "yes" else "no",
            float(value["accuracy"]),
        )


def majority_text(majority: Majority | None) -> str:
    """A set's majority class as the tables show it: its accuracy and answer (— without)."""
    return "—" if majority is None else f"{majority.accuracy:.3f} ({majority.answer})"


@dataclass(frozen=True)
class TestSet:
    """A trial set the detectors are tested on (its test fold): in-domain (the test fold of
    a detector's own training set), an evaluation set of the training domains, or a held-out
    shift; with what its producer recorded
    (the simulator's camera, sensor and domain settings) and its majority class."""

    name: str
    path: str
    kind: SetKind
    producer: dict[str, object] | None  # the set's producer record (JSON as it is)
    majority: tuple[Majority, ...]

    def majority_of(self, relation: str) -> Majority | None:
        return next((m for m in self.majority if m.relation == relation), None)

    @classmethod
    def from_json(cls, value: Any, where: str) -> TestSet:
        value = checked_object(value, where)
        if not isinstance(value.get("name"), str) or not isinstance(value.get("path"), str):
            raise RecordError(f"{where}: name and path must be text")
        kind = value.get("kind")
        if kind not in SET_KINDS:
            raise RecordError(f"{where}: kind must be one of {SET_KINDS}")
        producer = value.get("producer")
        if producer is not None and not isinstance(producer, dict):
            raise RecordError(f"{where}: producer must be an object")
        found = value.get("majority")
        if not isinstance(found, list):
            raise RecordError(f"{where}: majority is not a list")
        return cls(
            value["name"],
            value["path"],
            next(k for k in SET_KINDS if k == kind),
            producer,
            tuple(Majority.from_json(m, f"{where}.majority[{i}]") for i, m in enumerate(found)),
        )


@dataclass(frozen=True)
class Detector:
    """A detector under test: trained here on a set's train pairs (each seed's weights from
    the epoch with the best accuracy on that set's dev pairs) or loaded from a model folder;
    `in_domain` names the test set of its own training domain (None: unknown)."""

    name: str
    source: Literal["trained", "model folder"]
    path: str
    row: str
    seeds: tuple[int, ...]
    epochs: dict[str, tuple[int, ...]]  # relation -> the epoch dev chose, per seed
    in_domain: str | None

    @classmethod
    def from_json(cls, value: Any, where: str) -> Detector:
        value = checked_object(value, where)
        for key in ("name", "path", "row"):
            if not isinstance(value.get(key), str):
                raise RecordError(f"{where}: {key} must be text")
        source = value.get("source")
        if source not in ("trained", "model folder"):
            raise RecordError(f"{where}: source must be 'trained' or 'model folder'")
        in_domain = value.get("in_domain")
        if in_domain is not None and not isinstance(in_domain, str):
            raise RecordError(f"{where}: in_domain must be a set's name or null")
        epochs = checked_object(value.get("epochs", {}), f"{where}.epochs")
        return cls(
            value["name"],
            "trained" if source == "trained" else "model folder",
            value["path"],
            value["row"],
            tuple(int(s) for s in _numbers(value.get("seeds"), f"{where}.seeds")),
            {
                _relation(r, where): tuple(int(v) for v in _numbers(e, f"{where}.epochs"))
                for r, e in epochs.items()
            },
            in_domain,
        )


@dataclass(frozen=True)
class Cell:
    """One detector on one test set for one relation: pair accuracy (each pair's answer the
    majority vote of its trials' answers) per seed, its mean and std, and the trial accuracy
    (every trial on its own) averaged over seeds."""

    detector: str
    test_set: str
    relation: Relation
    mean: float
    std: float
    per_seed: tuple[float, ...]
    trial_accuracy: float

    @classmethod
    def from_json(cls, value: Any, where: str) -> Cell:
        value = checked_object(value, where)
        if not isinstance(value.get("detector"), str) or not isinstance(value.get("test_set"), str):
            raise RecordError(f"{where}: detector and test_set must be text")
        for key in ("mean", "std", "trial_accuracy"):
            if not is_number(value.get(key)):
                raise RecordError(f"{where}: {key} is not a number")
        return cls(
            value["detector"],
            value["test_set"],
            _relation(value.get("relation"), where),
            float(value["mean"]),
            float(value["std"]),
            _numbers(value.get("per_seed"), f"{where}.per_seed"),
            float(value["trial_accuracy"]),
        )


@dataclass(frozen=True)
class HardTrial:
    """A test trial a detector got most wrong: its P(yes) averaged over seeds against its
    label, and what the detector looked at (`box`: x0, y0, x1, y1 in the full-size image's
    pixels, and what gave it)."""

    detector: str
    test_set: str
    relation: Relation
    key: str
    grasped: str
    target: str
    label: int
    p_yes: float
    box: tuple[int, int, int, int]
    box_source: str

    @classmethod
    def from_json(cls, value: Any, where: str) -> HardTrial:
        value = checked_object(value, where)
        for key in ("detector", "test_set", "key", "grasped", "target", "box_source"):
            if not isinstance(value.get(key), str):
                raise RecordError(f"{where}: {key} must be text")
        if value.get("label") not in (0, 1) or not is_number(value.get("p_yes")):
            raise RecordError(f"{where}: label must be 0 or 1 and p_yes a number")
        box = _numbers(value.get("box"), f"{where}.box")
        if len(box) != 4:
            raise RecordError(f"{where}: box must be x0, y0, x1, y1")
        return cls(
            value["detector"],
            value["test_set"],
            _relation(value.get("relation"), where),
            value["key"],
            value["grasped"],
            value["target"],
            int(value["label"]),
            float(value["p_yes"]),
            (int(box[0]), int(box[1]), int(box[2]), int(box[3])),
            value["box_source"],
        )


@dataclass(frozen=True)
class RobustnessResults:
    """The whole output: settings (meta), the test sets, the detectors, every cell and the
    hardest trials."""

    meta: dict[str, Any]
    sets: tuple[TestSet, ...]
    detectors: tuple[Detector, ...]
    cells: tuple[Cell, ...]
    hardest: tuple[HardTrial, ...]

    def cell(self, detector: str, test_set: str, relation: str) -> Cell | None:
        return next(
            (
                c
                for c in self.cells
                if (c.detector, c.test_set, c.relation) == (detector, test_set, relation)
            ),
            None,
        )

    def test_set(self, name: str) -> TestSet | None:
        return next((s for s in self.sets if s.name == name), None)

    def relations(self) -> tuple[Relation, ...]:
        found = {c.relation for c in self.cells}
        return tuple(r for r in RELATIONS if r in found)

    def table_rows(self) -> Iterator[tuple[TestSet, Relation, Majority | None]]:
        """A results table's rows: each test set and relation, with the set's majority class."""
        for test_set in self.sets:
            for relation in self.relations():
                yield test_set, relation, test_set.majority_of(relation)

    def to_json(self) -> dict[str, Any]:
        """The results file's JSON: the experiment's name, then every field as it is, each
        record key for key in its fields' order (`record_json`)."""
        return {"experiment": EXPERIMENT, **record_json(self)}

    @classmethod
    def from_json(cls, value: Any) -> RobustnessResults:
        value = checked_object(value, "robustness results")
        if value.get("experiment") != EXPERIMENT:
            raise RecordError("not robustness results: 'experiment' is not 'robustness'")
        lists = {}
        for key in ("sets", "detectors", "cells", "hardest"):
            found = value.get(key)
            if not isinstance(found, list):
                raise RecordError(f"robustness results: {key} is not a list")
            lists[key] = found
        return cls(
            checked_object(value.get("meta") or {}, "meta"),
            tuple(TestSet.from_json(v, f"sets[{i}]") for i, v in enumerate(lists["sets"])),
            tuple(
                Detector.from_json(v, f"detectors[{i}]") for i, v in enumerate(lists["detectors"])
            ),
            tuple(Cell.from_json(v, f"cells[{i}]") for i, v in enumerate(lists["cells"])),
            tuple(HardTrial.from_json(v, f"hardest[{i}]") for i, v in enumerate(lists["hardest"])),
        )
