"""What a trial dataset's `verify` and `repair` found."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from inon.trials.index import BROKEN_DIR


@dataclass
class VerifyReport:
    """What `TrialDataset.verify` found: (key, problem) per bad trial, and stray files."""

    dataset: Path
    checked: int = 0
    bad: list[tuple[str, str]] = field(default_factory=list)
    unindexed: list[str] = field(default_factory=list)  # trial files the index does not name
    temporary: list[str] = field(default_factory=list)  # leftovers of interrupted writes

    @property
    def ok(self) -> bool:
        return not self.bad

    def summary(self) -> str:
        return (
            f"{self.dataset}: {self.checked} trial(s) checked, {len(self.bad)} bad, "
            f"{len(self.unindexed)} file(s) not in the index, "
            f"{len(self.temporary)} temporary file(s)"
        )

    def advice(self) -> str | None:
        if self.bad:
            return (
                "rerun the command that wrote them (it re-creates missing and broken trials), "
                "or `inon trials repair` to rebuild the index from the readable files"
            )
        if self.unindexed:
            return "`inon trials repair` adds the files the index does not name"
        return None


@dataclass
class RepairReport:
    dataset: Path
    indexed: int = 0
    was_indexed: int = 0
    moved: list[tuple[str, str]] = field(default_factory=list)  # (file, why) moved to broken/
    removed_temporary: int = 0

    def lines(self) -> list[str]:
        lines = [
            f"{self.dataset}: {file}: {why} (moved to {BROKEN_DIR}/)" for file, why in self.moved
        ]
        lines.append(
            f"{self.dataset}: index rebuilt from the files: {self.indexed} trial(s) "
            f"(the index named {self.was_indexed}), {len(self.moved)} unreadable file(s) moved "
            f"to {BROKEN_DIR}/, {self.removed_temporary} temporary file(s) removed"
        )
        return lines
