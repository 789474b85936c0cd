"""A model folder's records: its manifest (`model.json`: the format version, every part with
its size and sha256, the folder's id, the model card) and the training record each set of
models carries (row, labels, seed, data set, temperatures, each relation's kept figures).

Read and written by `inon.modelfolder`, which owns the folder; nothing here touches weights.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from inon import __version__
from inon.choices import RELATIONS
from inon.models.ego import ModelError
from inon.records import Calibration, RecordError

FORMAT = "inon-model-folder"
FORMAT_VERSION = 1
MANIFEST_NAME = "model.json"
RETRAIN = "train it again with `inon experiment train-model`"


class ModelFolderError(ModelError):
    """A model folder that cannot be saved or loaded (its path names the folder or the part)."""


@dataclass(frozen=True)
class Part:
    """One file of a model folder: its name, size in bytes and sha256."""

    name: str
    size: int
    sha256: str


@dataclass(frozen=True)
class Provenance:
    """How a model was trained: the command, the source commit, the training data's digest
    (sha256 of its trial index)."""

    command: str | None = None
    git_commit: str | None = None
    trials: str | None = None
    trials_sha256: str | None = None


@dataclass(frozen=True)
class RelationFigures:
    """One relation's kept model: the epoch chosen on dev, its dev and test accuracy and its
    calibration (None where the trainer recorded none)."""

    best_epoch: int | None = None
    dev_accuracy: float | None = None
    test_accuracy: float | None = None
    calibration: Calibration | None = None


@dataclass(frozen=True)
class TrainingRecord:
    """What the trainer recorded with one set of models (the scans' models or the prior):
    the row, labels, seed, data set and settings, the fitted temperatures and, per relation,
    the kept epoch's figures. `raw` keeps the record as saved."""

    row: str | None = None
    labels: str | None = None
    seed: int | None = None
    dataset: str | None = None
    train_config: dict[str, object] | None = None
    temperature: dict[str, float] = field(default_factory=dict)
    relations: dict[str, RelationFigures] = field(default_factory=dict)
    raw: dict[str, object] = field(default_factory=dict)

    @classmethod
    def from_json(cls, value: Mapping[str, Any], where: Path) -> TrainingRecord:
        try:
            relations = {}
            for relation, info in dict(value.get("relations") or {}).items():
                found = info.get("calibration")
                epoch, dev, test = (info.get(k) for k in _FIGURES)
                relations[str(relation)] = RelationFigures(
                    best_epoch=None if epoch is None else int(epoch),
                    dev_accuracy=None if dev is None else float(dev),
                    test_accuracy=None if test is None else float(test),
                    calibration=Calibration.from_json(found, f"{relation} calibration")
                    if found
                    else None,
                )
            seed = value.get("seed")
            config = value.get("train_config")
            return cls(
                row=None if value.get("row") is None else str(value["row"]),
                labels=None if value.get("labels") is None else str(value["labels"]),
                seed=None if seed is None else int(seed),
                dataset=None if value.get("dataset") is None else str(value["dataset"]),
                train_config=None if config is None else dict(config),
                temperature={
                    str(r): float(t) for r, t in dict(value.get("temperature") or {}).items()
                },
                relations=relations,
                raw=dict(value),
            )
        except (AttributeError, TypeError, ValueError, RecordError) as error:
            raise ModelFolderError(f"malformed training record: {error}", where) from error


@dataclass(frozen=True)
class Manifest:
    """`model.json`: the format version, the folder's id (sha256 of its parts' names and
    digests), its parts, and the model card (row, detector, relations, provenance)."""

    id: str
    parts: tuple[Part, ...]
    row: str | None
    detector: str
    relations: tuple[str, ...]
    provenance: Provenance
    inon_version: str = __version__
    created: str = ""
    format_version: int = FORMAT_VERSION

    def to_json(self) -> dict[str, object]:
        return {
            "format": FORMAT,
            "format_version": self.format_version,
            "id": self.id,
            "inon_version": self.inon_version,
            "created": self.created,
            "row": self.row,
            "detector": self.detector,
            "relations": list(self.relations),
            "provenance": {
                "command": self.provenance.command,
                "git_commit": self.provenance.git_commit,
                "trials": self.provenance.trials,
                "trials_sha256": self.provenance.trials_sha256,
            },
            "parts": [{"name": p.name, "size": p.size, "sha256": p.sha256} for p in self.parts],
        }

    @classmethod
    def read(cls, folder: Path) -> Manifest:
        path = folder / MANIFEST_NAME
        try:
            value = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            if any((folder / f"{r}.safetensors").is_file() for r in RELATIONS):
                raise ModelFolderError(
                    f"this model folder has no {MANIFEST_NAME} (it was saved by an earlier "
                    f"inon), so its parts cannot be checked to belong together: {RETRAIN}",
                    folder,
                ) from None
            raise ModelFolderError(
                f"not a saved inon model folder (no {MANIFEST_NAME}; {RETRAIN})", folder
            ) from None
        except (OSError, UnicodeDecodeError, ValueError) as error:
            raise ModelFolderError(f"unreadable manifest: {error}", path) from error
        if not isinstance(value, dict) or value.get("format") != FORMAT:
            raise ModelFolderError(f"not an inon model manifest (format {FORMAT!r})", path)
        version = value.get("format_version")
        if not isinstance(version, int) or version > FORMAT_VERSION:
            raise ModelFolderError(
                f"model folder format version {version!r} is newer than this inon's "
                f"({FORMAT_VERSION}): upgrade inon",
                path,
            )
        try:
            given = value["provenance"]
            parts = tuple(
                Part(str(p["name"]), int(p["size"]), str(p["sha256"])) for p in value["parts"]
            )
            manifest = cls(
                id=str(value["id"]),
                parts=parts,
                row=None if value.get("row") is None else str(value["row"]),
                detector=str(value["detector"]),
                relations=tuple(str(r) for r in value["relations"]),
                provenance=Provenance(
                    **{k: None if given.get(k) is None else str(given[k]) for k in _PROVENANCE}
                ),
                inon_version=str(value.get("inon_version", "")),
                created=str(value.get("created", "")),
                format_version=version,
            )
        except (KeyError, TypeError, ValueError, AttributeError) as error:
            raise ModelFolderError(f"malformed manifest: {error!r}", path) from error
        if manifest.id != folder_id(manifest.parts):
            raise ModelFolderError(
                "the manifest's id does not match its parts: it is damaged; " + RETRAIN, path
            )
        return manifest


_PROVENANCE = ("command", "git_commit", "trials", "trials_sha256")
_FIGURES = ("best_epoch", "dev_accuracy", "test_accuracy")


def folder_id(parts: Sequence[Part]) -> str:
    """The id of a folder holding these parts: sha256 of their sorted names and digests."""
    digest = hashlib.sha256()
    for part in sorted(parts, key=lambda p: p.name):
        digest.update(f"{part.name}\0{part.sha256}\n".encode())
    return digest.hexdigest()


def part_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
