"""The typed results write the JSON the files hold, key for key and in order, and read back
what they wrote."""

from __future__ import annotations

import json

import pytest

from inon.experiments.studies.learning_curve_records import CurveFigures, CurvePoint, LearningCurve
from inon.records import (
    FoldCoverage,
    Record,
    RecordError,
    ResultsDocument,
    Stats,
    records_from_json,
)


def _record() -> Record:
    return Record(
        "robotpairs",
        "test",
        "L+V",
        "on",
        Stats(0.8, 0.1, (0.7, 0.9)),
        Stats(0.75, 0.05, (0.7, 0.8), (3, 1)),
        (0.79, 0.04),
        pairs=(("a", "b", 1), ("c", "d", 0)),
        predictions=((1, 0), (1, 1)),
        on_reading="labelled",
        details={"train_accuracy": {"at_dev_epoch": {"mean": 0.9}}, "curves": {"dev": []}},
    )


def test_a_record_keeps_the_written_key_order_and_reads_back() -> None:
    record = _record()
    value = record.to_json()
    # The reading comes last, after the details: where every writer put it.
    assert list(value) == [
        "table",
        "fold",
        "row",
        "relation",
        "paper_protocol",
        "paper",
        "honest",
        "pairs",
        "predictions",
        "train_accuracy",
        "curves",
        "on_reading",
    ]
    assert Record.from_json(json.loads(json.dumps(value)), 0) == record
    with pytest.raises(RecordError, match="record 3 has no 'paper_protocol'"):
        Record.from_json({k: v for k, v in value.items() if k != "paper_protocol"}, 3)


def test_a_document_turns_typed_meta_into_json_in_place() -> None:
    coverage = FoldCoverage("in", "dev", 5, 4, 8, ("x + y",))
    meta = {"dataset": "d", "coverage": (coverage,), "rows": ["L+V"]}
    value = ResultsDocument("robotpairs_ego", meta, (_record(),)).to_json()
    assert list(value["meta"]) == ["dataset", "coverage", "rows"]
    assert value["meta"]["coverage"] == [
        {
            "relation": "in",
            "fold": "dev",
            "expected": 5,
            "found": 4,
            "trials": 8,
            "missing": ["x + y"],
        }
    ]
    assert FoldCoverage.from_json(value["meta"]["coverage"][0], "coverage 0") == coverage
    assert records_from_json(json.loads(json.dumps(value))["records"]) == (_record(),)


def test_a_learning_curve_reads_back_and_names_a_bad_point() -> None:
    figures = CurveFigures(0.6, 0.1, (0.5, 0.7), 0.65, 0.05, (0.6, 0.7), (1, 0))
    curve = LearningCurve(
        {"model": "Ego"}, {"in": {"test": 0.5}}, (CurvePoint("in", 3, figures, figures),)
    )
    value = json.loads(json.dumps(curve.to_json()))
    assert value["experiment"] == "learning_curve" and "joint" not in value["points"][0]
    assert LearningCurve.from_json(value) == curve
    value["points"][0]["scratch"]["epochs"] = "one"
    with pytest.raises(RecordError, match="point 0 scratch: epochs is not a list of numbers"):
        LearningCurve.from_json(value)
