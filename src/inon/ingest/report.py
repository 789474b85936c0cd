"""What an ingestion run did: trials added, trials already there, inputs skipped and why, and
every typed object name that was read as another catalog name."""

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
    # read and written here, but indexed first by another process writing the same dataset
    added_elsewhere: list[str] = field(default_factory=list)
    # trials already indexed whose file was missing or broken, written again
    rewritten: list[str] = field(default_factory=list)
    renamed: dict[str, str] = field(default_factory=dict)  # typed name -> catalog name
    retried: list[str] = field(default_factory=list)  # "bag: why", run again after a worker died

    @property
    def ok(self) -> bool:
        return not self.skipped

    def summary_lines(self) -> list[str]:
        extra = ""
        if self.rewritten:
            extra += f" ({len(self.rewritten)} of them re-created: file missing or broken)"
        if self.added_elsewhere:
            extra += f", {len(self.added_elsewhere)} added meanwhile by another process"
        lines = [
            f"{self.dataset}: {len(self.added)} trial(s) added{extra}, "
            f"{len(self.already_present)} already present, {len(self.skipped)} skipped"
        ]
        lines += [
            f"  name {typed!r} read as {name!r} (recorded in each trial's source)"
            for typed, name in sorted(self.renamed.items())
        ]
        lines += [f"  skipped {item.line()}" for item in self.skipped]
        lines += [f"  retried {item}" for item in self.retried]
        return lines
