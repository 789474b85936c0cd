"""A summary of a trial dataset, read from its index (trial files are only looked for, not
opened: `TrialDataset.verify` reads them)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from inon.trials.dataset import TrialDataset


def source_kind(source: str) -> str:
    """The kind of a source string: "rosbag:/x.bag" -> "rosbag"."""
    return source.split(":", 1)[0] if ":" in source else source


@dataclass(frozen=True)
class DatasetSummary:
    path: str
    resolution: str
    trials: int
    pairs: int
    trials_per_pair: dict[int, int]  # number of trials -> number of pairs with that many
    label_in: dict[str, int]  # "1" / "0" / "unknown" -> count of trials
    label_on: dict[str, int]
    frame_sizes: dict[str, int]  # "WxH" -> count of trials
    sources: dict[str, int]  # source kind -> count of trials
    missing_files: list[str]  # keys the index names whose file is not there
    producer: dict[str, object] | None = field(default=None)  # what made it (index.json says)

    def lines(self) -> list[str]:
        def counts(mapping: dict[str, int] | dict[int, int]) -> str:
            return ", ".join(f"{name}: {count}" for name, count in mapping.items()) or "none"

        per_pair = (
            ", ".join(f"{pairs} pair(s) with {n}" for n, pairs in self.trials_per_pair.items())
            or "none"
        )
        return [
            f"dataset     {self.path}",
            f"resolution  {self.resolution}",
            f"trials      {self.trials}",
            f"pairs       {self.pairs}",
            f"per pair    {per_pair}",
            f"label in    {counts(self.label_in)}",
            f"label on    {counts(self.label_on)}",
            f"frames      {counts(self.frame_sizes)}",
            f"sources     {counts(self.sources)}",
            f"files       {self._files_line()}",
            f"made by     {self._producer_line()}",
        ]

    def _producer_line(self) -> str:
        found = self.producer
        if found is None:
            return "not recorded"
        settings = found.get("settings")
        if found.get("kind") == "inon.sim" and isinstance(settings, dict):
            named = (
                "drop_gap_m",
                "friction_scale",
                "placement_error_per_m",
                "container_mass_scale",
            )
            shown = ", ".join(f"{name} {settings.get(name)!r}" for name in named)
            return f"inon.sim, seed {found.get('seed')!r}: {shown} (all in index.json)"
        return f"{found.get('kind', 'unknown')} (in index.json)"

    def _files_line(self) -> str:
        if not self.missing_files:
            return "all present"
        return (
            f"{len(self.missing_files)} missing, e.g. {self.missing_files[0]} "
            f"(`inon trials verify {self.path}` checks every file)"
        )


def _label_counts(values: list[int | None]) -> dict[str, int]:
    counter = Counter("unknown" if value is None else str(value) for value in values)
    return {name: counter[name] for name in ("1", "0", "unknown") if counter[name]}


def summarize(dataset: TrialDataset) -> DatasetSummary:
    rows = dataset.index
    per_pair = Counter(len(keys) for keys in dataset.pairs().values())
    return DatasetSummary(
        path=str(dataset.path),
        resolution=dataset.resolution,
        trials=len(rows),
        pairs=len(dataset.pairs()),
        trials_per_pair=dict(sorted(per_pair.items())),
        label_in=_label_counts([row["label_in"] for row in rows]),
        label_on=_label_counts([row["label_on"] for row in rows]),
        frame_sizes=dict(Counter(f"{row['width']}x{row['height']}" for row in rows).most_common()),
        sources=dict(Counter(source_kind(row["source"]) for row in rows).most_common()),
        missing_files=[row["key"] for row in rows if not dataset.trial_path(row["key"]).is_file()],
        producer=dataset.producer,
    )
