"""What a stage's (or a part's) output depends on, as a short digest."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from inon.trials import TrialDataset
from inon.trials.index import INDEX_NAME, JOURNAL_NAME


def stage_key(*parts: Any) -> str:
    """A short digest of what a stage's output depends on."""
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def dataset_stamp(path: Path) -> dict[str, object]:
    """What identifies a trial dataset's content for resuming: its path and index hash."""
    index = TrialDataset.open(path).path / INDEX_NAME  # a clear error if it is no dataset
    digest = hashlib.sha256(index.read_bytes())
    journal = index.parent / JOURNAL_NAME  # rows an interrupted run added (none once compacted)
    if journal.exists():
        digest.update(journal.read_bytes())
    return {"path": str(path), "index_sha256": digest.hexdigest()}
