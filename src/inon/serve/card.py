"""The model card (`GET /v1/model`): what the served model is, from what it was trained, how
it was calibrated and how well it did on the test fold, read from the model folder."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from inon import __version__
from inon.predict import Predictor

_CALIBRATION_KEYS = ("temperature", "fitted_on", "ece_test_before", "ece_test_after")


def model_card(predictor: Predictor, model_dir: str | Path | None = None) -> dict[str, Any]:
    saved = predictor.saved
    meta = saved.metadata
    relations: dict[str, Any] = {}
    for relation in saved.models:
        info = (meta.get("relations") or {}).get(relation) or {}
        calibration = info.get("calibration") or {}
        relations[relation] = {
            "best_epoch": info.get("best_epoch"),
            "dev_accuracy": info.get("dev_accuracy"),
            "test_accuracy": info.get("test_accuracy"),
            "calibration": {k: calibration[k] for k in _CALIBRATION_KEYS if k in calibration}
            or None,
        }
    return {
        "model_dir": None if model_dir is None else str(model_dir),
        "inon_version": __version__,
        "row": meta.get("row"),
        "relations": relations,
        "architecture": asdict(saved.config),
        "encoders": dict(saved.encoders),
        "calibrated": bool(predictor.temperature),
        "training": {
            "dataset": meta.get("dataset"),
            "labels": meta.get("labels"),
            "seed": meta.get("seed"),
            "train_config": meta.get("train_config"),
            "data_manifest_sha256": saved.manifest_sha256,
        },
        "objects": len(predictor.objects.names),
    }
