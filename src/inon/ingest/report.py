"""What an ingestion run did: trials added, trials already there, inputs skipped and why."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class Skipped:
    """An input (a file, or one trial inside a file) left out, and why."""

    source: str
    reason: str

    def line(self) -> str:
        return f"{self.source}: {self.reason}"


@dataclass
class IngestReport:
    dataset: Path
    added: list[str] = field(default_factory=list)
    already_present: list[str] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.skipped

    def summary_lines(self) -> list[str]:
        lines = [
            f"{self.dataset}: {len(self.added)} trial(s) added, "
            f"{len(self.already_present)} already present, {len(self.skipped)} skipped"
        ]
        lines += [f"  skipped {item.line()}" for item in self.skipped]
        return lines
