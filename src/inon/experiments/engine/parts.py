"""Finished pieces of a long experiment, kept so that a rerun skips them.

A sweep (`inon experiment ego-diagnosis`, `inon experiment learning-curve`) trains many
(setting, seeds) units one after the other; each finished unit is written at once, atomically
(temp + rename), as one JSON file in a parts folder beside the results. A rerun with the same
inputs reads it instead of training it again, so an interrupted sweep resumes where it
stopped. A unit's file is named after the unit and a digest of everything its result depends
on (`key`: the dataset's content, the row, the training settings, the unit's seeds), and it
holds that key: a changed input never reuses an old part, and a file another key wrote is left
alone.

Seeds are trained stacked (`inon.train.protocol.run_seeds`: one model per seed, trained
together), and the stacked model's dropout masks come from the stack's first seed, so a seed's
result depends on which seeds it was trained with. A unit is therefore (setting, a run of
seeds): `seed_runs(seeds, per_run)` splits the seeds into runs of `per_run` (all of them by
default, the fastest; 1 makes every (setting, seed) its own unit), and a part is reused only
for the same run of seeds.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from inon._io import write_json
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.keys import stage_key


def seed_runs(seeds: Sequence[int], per_run: int | None = None) -> list[tuple[int, ...]]:
    """The seeds in consecutive runs of `per_run` (None: one run of all of them)."""
    seeds = tuple(seeds)
    if not seeds:
        raise ExperimentError("no seeds")
    if per_run is None:
        return [seeds]
    if per_run < 1:
        raise ExperimentError(f"seeds per run must be at least 1, got {per_run}")
    return [seeds[i : i + per_run] for i in range(0, len(seeds), per_run)]


class Parts:
    """The finished units of one experiment in `folder` (None: keep nothing, resume nothing)."""

    def __init__(self, folder: Path | None, common: Mapping[str, object]) -> None:
        self.folder = folder
        self.common = common  # what every unit depends on (dataset, row, settings)
        self.reused = 0
        self.written = 0

    def _path(self, name: str, key: str) -> Path:
        assert self.folder is not None
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
        return self.folder / f"{safe}-{key}.json"

    def key(self, name: str, unit: Mapping[str, object]) -> str:
        return stage_key(self.common, name, unit)

    def get(self, name: str, unit: Mapping[str, object]) -> Any | None:
        """The record a run with these inputs wrote for unit `name`, else None."""
        if self.folder is None:
            return None
        key = self.key(name, unit)
        path = self._path(name, key)
        if not path.is_file():
            return None
        try:
            found = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise ExperimentError(
                f"a finished part cannot be read ({error}); delete it to train it again", path
            ) from None
        if not isinstance(found, dict) or found.get("key") != key or "record" not in found:
            raise ExperimentError(
                "not a finished part of this experiment; delete it to train it again", path
            )
        self.reused += 1
        return found["record"]

    def put(self, name: str, unit: Mapping[str, object], record: Any) -> None:
        """Keep unit `name`'s record (atomically)."""
        if self.folder is None:
            return
        key = self.key(name, unit)
        write_json(
            self._path(name, key), {"key": key, "name": name, "unit": unit, "record": record}
        )
        self.written += 1
