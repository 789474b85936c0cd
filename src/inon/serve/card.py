"""The model card (`GET /v1/model`): what the served model is, from what it was trained, how
it was calibrated and how well it did on the test fold, read from the model folder's typed
records (`inon.modelfolder`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path

from inon import __version__
from inon.predict import Predictor

_CALIBRATION_KEYS = (
    "temperature",
    "fitted_on",
    "note",
    "ece_dev_before",
    "ece_dev_after",
    "ece_test_before",
    "ece_test_after",
)


def model_card(predictor: Predictor, model_dir: str | Path | None = None) -> dict[str, object]:
    folder = predictor.folder
    training = folder.training
    relations: dict[str, object] = {}
    for relation in predictor.saved.models:
        figures = training.relations.get(relation)
        calibration: Mapping[str, object] = (
            {}
            if figures is None or figures.calibration is None
            else (figures.calibration.to_json())
        )
        relations[relation] = {
            "best_epoch": None if figures is None else figures.best_epoch,
            "dev_accuracy": None if figures is None else figures.dev_accuracy,
            "test_accuracy": None if figures is None else figures.test_accuracy,
            "calibration": {k: calibration[k] for k in _CALIBRATION_KEYS if k in calibration}
            or None,
        }
    manifest = folder.manifest
    return {
        "model_dir": None if model_dir is None else str(model_dir),
        "model": folder.name,
        "shipped": folder.shipped,
        "id": manifest.id,
        "inon_version": __version__,
        "row": training.row,
        "relations": relations,
        "architecture": asdict(predictor.saved.config),
        "encoders": dict(predictor.saved.encoders),
        # As each answer says it: every relation temperature-scaled on dev.
        "calibrated": all(r in predictor.temperature for r in relations),
        "training": {
            "dataset": training.dataset,
            "labels": training.labels,
            "seed": training.seed,
            "train_config": training.train_config,
            "data_manifest_sha256": predictor.saved.manifest_sha256,
        },
        "trained_by": asdict(manifest.provenance),
        "parts": {part.name: part.sha256 for part in manifest.parts},
        "objects": len(predictor.objects.names),
    }
