"""The typed results reproduce the files the experiments wrote, byte for byte: read back
(`records_from_json`) and written again (`ResultsDocument.to_json`, as the writers do), each
results file of a real results folder is the same text."""

from __future__ import annotations

import json
from pathlib import Path

from inon.records import ResultsDocument, records_from_json


def test_every_results_file_is_written_again_byte_for_byte(source_results: Path) -> None:
    names = sorted(path.name for path in source_results.glob("*.json"))
    assert names == ["allpairs.json", "robotpairs_ego.json", "robotpairs_no_ego.json"]
    for name in names:
        text = (source_results / name).read_text()
        document = json.loads(text)
        typed = ResultsDocument(
            document["experiment"], document["meta"], records_from_json(document["records"])
        )
        assert json.dumps(typed.to_json(), indent=2) + "\n" == text, name
