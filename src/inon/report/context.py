"""What every report section reads from: the results, the optional trial dataset and object
table (opened once, on first use), and the images the sections add."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from inon.data import DataError, known_objects
from inon.objects import ObjectRegistry, ObjectTable, RegistryError
from inon.records import RecordError
from inon.report.document import Asset
from inon.report.errors import ReportError
from inon.report.results_reader import Results
from inon.trials import TrialDataset, TrialsError

FIGURES_DIR = "figures"
T = TypeVar("T")
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def safe_name(text: str) -> str:
    """A file name part from an object name or trial key ('#' and the like become '_')."""
    return _UNSAFE.sub("_", text).strip("_") or "item"


@dataclass
class ReportContext:
    results: Results
    trials_path: Path | None = None
    trials_explicit: bool = False  # given by the user: failing to open it is an error
    data_root: Path | None = None
    data_root_explicit: bool = False
    registry: Path | None = None  # the user's object registry (default: the per-user one)
    assets: dict[str, Asset] = field(default_factory=dict)
    _trials: TrialDataset | str | None = None
    _objects: ObjectTable | str | None = None

    def add_asset(self, name: str, data: bytes, mime: str = "image/png") -> Asset:
        """Register an image under figures/<name>; the same name twice keeps the first."""
        path = f"{FIGURES_DIR}/{name}"
        return self.assets.setdefault(path, Asset(path, data, mime))

    def trials(self) -> TrialDataset | str:
        """The trial dataset, or the reason there is none to show."""
        if self._trials is None:
            self._trials = self._open_trials()
        return self._trials

    def _open_trials(self) -> TrialDataset | str:
        if self.trials_path is None:
            return (
                "no trial dataset given (pass --trials DATASET; robotpairs_ego.json names "
                "the one it ran on)"
            )
        try:
            return TrialDataset.open(self.trials_path)
        except TrialsError as error:
            if self.trials_explicit:
                raise
            return f"the trial dataset named by the results cannot be opened: {error}"

    def objects(self) -> ObjectTable | str:
        """The object table (photos, expressions), or the reason it is not available."""
        if self._objects is None:
            try:
                self._objects = known_objects(self.data_root, ObjectRegistry.open(self.registry))
            except (DataError, RegistryError) as error:
                if self.data_root_explicit:
                    raise ReportError(f"cannot load the object table: {error}") from error
                self._objects = f"the object data is not installed ({error}); pass --root DATA"
        return self._objects

    def read_other(
        self,
        name: str,
        parse: Callable[[Any], T],
        errors: tuple[type[Exception], ...] = (RecordError,),
        describe: Callable[[Exception], str] = str,
    ) -> T | None:
        """The results folder's `name` file parsed (checked), or None without it; a parse
        error among `errors` is a ReportError naming the file (its text `describe`d)."""
        found = self.results.other.get(name)
        if found is None:
            return None
        path, doc = found
        try:
            return parse(doc)
        except errors as error:
            raise ReportError(describe(error), path) from None
