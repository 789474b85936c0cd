"""The object-data prior saved beside an egocentric model: M_obj for IN and ON, read with no
scan at all ("will A go in B?", asked before the drop).

Saved form: `prior-<relation>.safetensors` per relation in the model folder, each an
`inon.models.checkpoint` (kind `inon-object-prior`) recording the architecture (embedding
sizes), the encoder names whose embeddings it reads, and what the trainer adds (row, epoch,
temperature). Loading never runs code.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from inon.choices import RELATIONS
from inon.models.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from inon.models.ego import ModelError
from inon.models.object_data import ObjectDataClassifier

PRIOR_KIND = "inon-object-prior"


def prior_path(directory: str | Path, relation: str) -> Path:
    return Path(directory) / f"prior-{relation}.safetensors"


@dataclass(frozen=True)
class SavedPrior:
    """The prior's models by relation, the encoders their inputs come from, and metadata."""

    models: dict[str, ObjectDataClassifier]
    encoders: dict[str, str]
    vision_dim: int
    language_dim: int
    metadata: dict[str, Any] = field(default_factory=dict)

    def temperature(self, relation: str) -> float:
        return float((self.metadata.get("temperature") or {}).get(relation, 1.0))

    @property
    def calibrated(self) -> bool:
        """Whether every relation's temperature was fitted on dev (not left at 1 because the
        dev pairs were all of one class)."""
        relations = self.metadata.get("relations") or {}
        temperatures = self.metadata.get("temperature") or {}
        for relation in self.models:
            calibration = (relations.get(relation) or {}).get("calibration") or {}
            if relation not in temperatures or calibration.get("fitted_on", "dev") is None:
                return False
        return True


def save_prior(
    directory: str | Path,
    models: Mapping[str, ObjectDataClassifier],
    *,
    encoders: Mapping[str, str],
    metadata: Mapping[str, Any] | None = None,
) -> None:
    """Write one checkpoint per relation (atomically); a relation absent from `models` that an
    earlier save left is removed, so the folder holds one consistent prior."""
    unknown = sorted(set(models) - set(RELATIONS))
    if unknown or not models:
        raise ModelError(f"a prior needs models for some of {RELATIONS}, got {sorted(models)}")
    if not encoders.get("vision") or not encoders.get("language"):
        raise ModelError("a prior must record its vision and language encoder names", directory)
    for absent in RELATIONS:
        if absent not in models:
            prior_path(directory, absent).unlink(missing_ok=True)
    for relation, model in models.items():
        encoder = model.encoder
        meta = {
            "kind": PRIOR_KIND,
            "relation": relation,
            "relations": sorted(models),
            "vision_dim": encoder.vision_dim,
            "language_dim": encoder.language_dim,
            "hidden": encoder.out_dim,
            "encoders": dict(encoders),
            "metadata": dict(metadata or {}),
        }
        save_checkpoint(prior_path(directory, relation), model.state_dict(), meta)


def load_prior(directory: str | Path) -> SavedPrior | None:
    """The prior saved in a model folder, or None when the folder has none."""
    present = {r: prior_path(directory, r) for r in RELATIONS if prior_path(directory, r).is_file()}
    if not present:
        return None
    models: dict[str, ObjectDataClassifier] = {}
    metas: list[dict[str, Any]] = []
    for relation, path in present.items():
        try:
            state, meta = load_checkpoint(path)
        except CheckpointError as error:
            raise ModelError(error.reason, error.path) from error
        if meta.get("kind") != PRIOR_KIND or meta.get("relation") != relation:
            raise ModelError(f"not the {relation.upper()} object-data prior", path)
        if meta.get("relations") != sorted(present):
            raise ModelError(
                f"belongs to a save of {meta.get('relations')} but the folder holds "
                f"{sorted(present)}: save the model again",
                path,
            )
        try:
            model = ObjectDataClassifier(
                int(meta["vision_dim"]), int(meta["language_dim"]), hidden=int(meta["hidden"])
            )
            model.load_state_dict(state, strict=True)
        except (KeyError, TypeError, ValueError, RuntimeError) as error:
            raise ModelError(
                f"the prior's weights do not fit its metadata: {error}", path
            ) from error
        model.eval()
        models[relation] = model
        metas.append(meta)
    first = metas[0]
    for meta, path in zip(metas, present.values(), strict=True):
        for key in ("encoders", "vision_dim", "language_dim", "metadata"):
            if meta.get(key) != first.get(key):
                raise ModelError(f"the prior's relations disagree on {key}", path)
    return SavedPrior(
        models=models,
        encoders={str(k): str(v) for k, v in dict(first["encoders"]).items()},
        vision_dim=int(first["vision_dim"]),
        language_dim=int(first["language_dim"]),
        metadata=dict(first.get("metadata") or {}),
    )
