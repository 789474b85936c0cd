"""The saved detector folder: its one owner.

A model folder holds the egocentric models' weights (`in.safetensors`, `on.safetensors`), the
object-data prior that answers with no scan (`prior-in.safetensors`, `prior-on.safetensors`),
the object embeddings both read (`object_embeddings.safetensors`), the training summary
(`training_summary.json`) and its manifest, `model.json`: the format version, every part with
its size and sha256, the folder's id (a digest of its parts) and the model card (what was
trained, by which command from which commit on which data, and how well it did).

Saving writes the whole folder beside its destination (`.NAME.new-*`), manifest last, then
swaps it in by rename: the old folder is moved aside (`.NAME.old-*`), the new one moved in and
the old one removed. A crash or a full disk at any moment leaves the old folder or the new
one, never a mix; what a killed save left behind is cleaned up (or, when it died between the
two renames, moved back into place) by the next save or load (`recover`).

Loading checks the manifest against the folder: every listed part present with its sha256,
nothing else beside them. A folder whose parts do not belong together (a prior from one
training beside weights of another) or that is damaged is refused with one error naming the
folder and the part.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
import torch

from inon._io import write_json
from inon.choices import RELATIONS
from inon.features.objects import ObjectEmbeddings
from inon.modelmanifest import (
    MANIFEST_NAME,
    RETRAIN,
    Manifest,
    ModelFolderError,
    Part,
    Provenance,
    TrainingRecord,
    folder_id,
    part_sha256,
)
from inon.models.ego import (
    EgoModel,
    ModelError,
    SavedEgoModels,
    load_ego_models,
    load_tensors,
    save_ego_models,
)
from inon.models.object_data import ObjectDataClassifier
from inon.models.object_prior import SavedPrior, load_prior, prior_path, save_prior

SUMMARY_NAME = "training_summary.json"
EMBEDDINGS = "object_embeddings"  # <EMBEDDINGS>.safetensors
_NEW, _OLD = "new", "old"  # .NAME.new-PID-RANDOM (being written), .NAME.old-PID-RANDOM (aside)
# Files a folder saved without a manifest may hold (replaced whole by a save; never loaded).
_PART_NAMES = frozenset(
    {f"{r}.safetensors" for r in RELATIONS}
    | {prior_path(".", r).name for r in RELATIONS}
    | {f"{EMBEDDINGS}.safetensors", SUMMARY_NAME, MANIFEST_NAME}
)
_SHIPPED = Path(__file__).resolve().parent / "detector"


# -- the loaded folder ----------------------------------------------------------------------


@dataclass(frozen=True)
class ModelFolder:
    """A loaded, verified model folder."""

    path: Path
    manifest: Manifest
    ego: SavedEgoModels
    training: TrainingRecord
    prior: SavedPrior | None
    prior_training: TrainingRecord | None
    embeddings: ObjectEmbeddings | None
    shipped: bool = False

    @property
    def name(self) -> str:
        """How an answer names the model that gave it: its id (`shipped-` before it for the
        detector shipped with inon)."""
        return ("shipped-" if self.shipped else "") + self.manifest.id[:12]


def shipped_model_dir() -> Path:
    """The detector shipped inside the package (`make model` re-creates it)."""
    return _SHIPPED


def load_model_folder(
    directory: str | Path | None = None,
    *,
    expect_encoders: Mapping[str, str] | None = None,
    expect_manifest_sha256: str | None = None,
) -> ModelFolder:
    """Load and verify a model folder (None: the shipped detector).

    expect_encoders / expect_manifest_sha256: what the caller will feed the models with; a
    folder trained with other object encoders or other object data is refused.
    """
    shipped = directory is None
    folder = _SHIPPED if directory is None else Path(directory)
    if shipped and not (folder / MANIFEST_NAME).is_file():
        raise ModelFolderError(
            "this inon ships no detector (`make model` builds one); give --model DIR", folder
        )
    if not shipped:
        recover(folder)
    if not folder.is_dir():
        raise ModelFolderError(f"no model folder here ({RETRAIN})", folder)
    manifest = Manifest.read(folder)
    listed = {p.name for p in manifest.parts}
    extra = sorted(p.name for p in folder.iterdir() if p.name not in listed | {MANIFEST_NAME})
    if extra:
        raise ModelFolderError(
            f"{extra[0]} is not a part of this model (its manifest does not list it): it comes "
            f"from another save; {RETRAIN}",
            folder / extra[0],
        )
    for part in manifest.parts:
        if not (folder / part.name).is_file():
            raise ModelFolderError(
                f"a part of this model is missing: {RETRAIN}", folder / part.name
            )
    # Each part's own checks first (they say what is wrong with a damaged file), then the
    # manifest's digests (which also catch a valid part from another training).
    ego = load_ego_models(
        folder, expect_encoders=expect_encoders, expect_manifest_sha256=expect_manifest_sha256
    )
    prior = load_prior(folder)
    for part in manifest.parts:
        path = folder / part.name
        if path.stat().st_size != part.size or part_sha256(path) != part.sha256:
            raise ModelFolderError(
                "this part's sha256 differs from the one its manifest records: it is damaged "
                f"or comes from another training; {RETRAIN}",
                path,
            )
    training = TrainingRecord.from_json(ego.metadata, folder / f"{ego_relation(ego)}.safetensors")
    prior_training = (
        None
        if prior is None
        else TrainingRecord.from_json(prior.metadata, prior_path(folder, next(iter(prior.models))))
    )
    embeddings = None
    if ego.config.object_data or prior is not None:
        embeddings = _load_embeddings(folder, ego, prior)
    return ModelFolder(
        path=folder,
        manifest=manifest,
        ego=ego,
        training=training,
        prior=prior,
        prior_training=prior_training,
        embeddings=embeddings,
        shipped=shipped,
    )


def ego_relation(saved: SavedEgoModels) -> str:
    return next(r for r in RELATIONS if r in saved.models)


def _load_embeddings(
    directory: Path, saved: SavedEgoModels, prior: SavedPrior | None
) -> ObjectEmbeddings:
    path = directory / f"{EMBEDDINGS}.safetensors"
    tensors = load_tensors(directory, EMBEDDINGS)
    names = tuple(str(n) for n in saved.metadata.get("object_names", ()))
    vision, language = tensors.get("vision"), tensors.get("language")
    if vision is None or language is None or not (len(names) == len(vision) == len(language)):
        raise ModelFolderError(
            "saved object embeddings are incomplete: need vision and language tensors with one "
            "row per name in the model's metadata.object_names",
            path,
        )
    wanted = [(saved.config.vision_dim, saved.config.language_dim)] * saved.config.object_data
    if prior is not None:
        wanted.append((prior.vision_dim, prior.language_dim))
    for dims in wanted:
        if (vision.shape[1], language.shape[1]) != dims:
            raise ModelFolderError(
                f"saved object embeddings are {vision.shape[1]}/{language.shape[1]}-d but the "
                f"model takes {dims[0]}/{dims[1]}-d",
                path,
            )
    encoders = saved.encoders or (prior.encoders if prior is not None else {})
    return ObjectEmbeddings(
        names=names,
        vision=vision.numpy(),
        language=language.numpy(),
        vision_encoder=encoders.get("vision", ""),
        language_encoder=encoders.get("language", ""),
    )


# -- saving ---------------------------------------------------------------------------------


def check_replaceable(directory: str | Path) -> None:
    """Refuse a destination that exists and holds anything but a model folder's parts (a
    save replaces the folder whole), before any training time is spent."""
    folder = Path(directory)
    if folder.exists() and not folder.is_dir():
        raise ModelFolderError("exists and is not a folder: choose another --model", folder)
    if folder.is_dir():
        foreign = sorted(
            p.name for p in folder.iterdir() if p.name not in _PART_NAMES and p.suffix != ".tmp"
        )
        if foreign:
            raise ModelFolderError(
                f"holds {len(foreign)} file(s) that are not a model's (e.g. {foreign[0]}); a "
                "save replaces the folder whole: move them or choose another folder",
                folder,
            )


class FolderContents(TypedDict, total=False):
    """What a model folder keeps beside its models (keywords of `save_model_folder`)."""

    embeddings: ObjectEmbeddings | None
    metadata: Mapping[str, Any] | None
    prior: Mapping[str, ObjectDataClassifier] | None
    prior_metadata: Mapping[str, Any] | None
    summary: Mapping[str, Any] | None
    provenance: Provenance | None


def save_model_folder(
    directory: str | Path,
    models: Mapping[str, EgoModel],
    *,
    embeddings: ObjectEmbeddings | None = None,
    metadata: Mapping[str, Any] | None = None,
    prior: Mapping[str, ObjectDataClassifier] | None = None,
    prior_metadata: Mapping[str, Any] | None = None,
    summary: Mapping[str, Any] | None = None,
    provenance: Provenance | None = None,
    manifest_sha256: str | None = None,
) -> Path:
    """Save trained models ({"in": ..., "on": ...}) as a model folder, replacing any folder
    at `directory` whole (written beside it, then renamed into place).

    Object-data models, and a `prior` (object-data models that answer with no scan), keep
    the object embeddings they were trained with beside the weights, so prediction needs
    neither the encoders nor their weights. `summary`: the training summary
    (training_summary.json); `provenance`: how the models were trained (the model card).
    """
    folder = Path(directory)
    object_data = any(model.config.object_data for model in models.values()) or bool(prior)
    if object_data and embeddings is None:
        raise ModelFolderError("saving an object-data model needs its embeddings", folder)
    check_replaceable(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    recover(folder)
    token = f"{os.getpid()}-{secrets.token_hex(4)}"
    staging = _sibling(folder, _NEW, token)
    try:
        staging.mkdir()
        manifest = _write_parts(
            staging,
            models,
            embeddings=embeddings if object_data else None,
            metadata=metadata,
            prior=prior,
            prior_metadata=prior_metadata,
            summary=summary,
            provenance=provenance or Provenance(),
            manifest_sha256=manifest_sha256,
        )
        _fsync(staging)
        _swap_in(staging, folder, _sibling(folder, _OLD, token), manifest.id)
    except OSError as error:
        shutil.rmtree(staging, ignore_errors=True)
        raise ModelFolderError(
            f"cannot write the model folder ({error.strerror or error}); the folder there "
            "before is unchanged",
            folder,
        ) from error
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return folder


def _write_parts(
    staging: Path,
    models: Mapping[str, EgoModel],
    *,
    embeddings: ObjectEmbeddings | None,
    metadata: Mapping[str, Any] | None,
    prior: Mapping[str, ObjectDataClassifier] | None,
    prior_metadata: Mapping[str, Any] | None,
    summary: Mapping[str, Any] | None,
    provenance: Provenance,
    manifest_sha256: str | None,
) -> Manifest:
    info = dict(metadata or {})
    extra: dict[str, dict[str, torch.Tensor]] = {}
    if embeddings is not None:
        extra[EMBEDDINGS] = {
            "vision": torch.from_numpy(np.ascontiguousarray(embeddings.vision, np.float32)),
            "language": torch.from_numpy(np.ascontiguousarray(embeddings.language, np.float32)),
        }
        info["object_names"] = list(embeddings.names)
    encoders = None if embeddings is None else embeddings.encoders
    if prior:
        if encoders is None:
            raise ModelFolderError("saving a prior needs its embeddings", staging)
        save_prior(staging, prior, encoders=encoders, metadata=prior_metadata)
    save_ego_models(
        staging,
        models,
        encoders=encoders,
        manifest_sha256=manifest_sha256,
        metadata=info,
        extra_tensors=extra,
    )
    if summary is not None:
        write_json(staging / SUMMARY_NAME, dict(summary))
    parts = tuple(
        Part(p.name, p.stat().st_size, part_sha256(p))
        for p in sorted(staging.iterdir())
        if p.name != MANIFEST_NAME
    )
    config = next(iter(models.values())).config
    manifest = Manifest(
        id=folder_id(parts),
        parts=parts,
        row=None if info.get("row") is None else str(info["row"]),
        detector=config.detector,
        relations=tuple(r for r in RELATIONS if r in models),
        provenance=provenance,
        created=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    )
    write_json(staging / MANIFEST_NAME, manifest.to_json())  # last: a folder with it is whole
    return manifest


def _sibling(folder: Path, kind: str, token: str) -> Path:
    return folder.with_name(f".{folder.name}.{kind}-{token}")


def _swap_in(staging: Path, folder: Path, aside: Path, new_id: str) -> None:
    moved_aside = False
    if folder.exists():
        os.rename(folder, aside)
        moved_aside = True
    try:
        os.rename(staging, folder)
    except FileNotFoundError:
        # A load that found the folder missing in between finished the swap itself.
        if not (folder / MANIFEST_NAME).is_file() or Manifest.read(folder).id != new_id:
            raise
    _fsync(folder.parent)
    if moved_aside:
        shutil.rmtree(aside, ignore_errors=True)


def _fsync(directory: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system syncs a folder
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # this process is not saving this folder while it recovers it
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def leftovers(directory: str | Path) -> list[Path]:
    """What saves of `directory` left beside it (folders being written or moved aside)."""
    folder = Path(directory)
    if not folder.parent.is_dir():
        return []
    prefixes = tuple(f".{folder.name}.{kind}-" for kind in (_NEW, _OLD))
    return sorted(p for p in folder.parent.iterdir() if p.name.startswith(prefixes))


def recover(directory: str | Path) -> None:
    """Finish or undo what a killed save of `directory` left: when the folder is missing (the
    save died between moving the old folder aside and moving the new one in), the complete
    new folder is moved in, else the old one back; then every leftover of a save that no
    longer runs is removed."""
    folder = Path(directory)
    found = leftovers(folder)
    if not found:
        return
    try:
        if not folder.exists():
            complete = [p for p in found if _kind(p) == _NEW and _whole(p)]
            aside = [p for p in found if _kind(p) == _OLD]
            chosen = complete or aside
            if chosen:
                os.rename(chosen[-1], folder)
                _fsync(folder.parent)
        for path in leftovers(folder):
            if not _alive(_pid(path)):
                shutil.rmtree(path, ignore_errors=True)
    except OSError as error:
        raise ModelFolderError(
            f"cannot recover what an interrupted save left beside it: {error.strerror or error}",
            folder,
        ) from error


def _kind(path: Path) -> str:
    return path.name.rsplit(".", 1)[-1].split("-", 1)[0]


def _pid(path: Path) -> int:
    try:
        return int(path.name.rsplit(".", 1)[-1].split("-")[1])
    except (IndexError, ValueError):
        return -1


def _whole(path: Path) -> bool:
    try:
        manifest = Manifest.read(path)
    except ModelError:
        return False
    return all((path / p.name).is_file() for p in manifest.parts)


def source_commit() -> str | None:
    """The git commit of the inon source tree this runs from (with `+dirty` when it has
    uncommitted changes), or None when it is not a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no", "--", "."],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None
