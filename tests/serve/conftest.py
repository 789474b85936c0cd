"""Fixtures of the service tests: a model really trained (train-model, 2 epochs) on the small
trial dataset, and that model served by a real uvicorn on 127.0.0.1 in a thread."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from inon.client import InonClient
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import prepare
from inon.experiments.training.predictor import train_predictor
from inon.predict import Predictor
from inon.serve.app import create_app
from servecases import running
from threads import one_thread


@pytest.fixture(scope="session", autouse=True)
def served_on_one_thread() -> Iterator[None]:
    with one_thread():  # as `inon serve` runs
        yield


@pytest.fixture(scope="session")
def served_model(
    tmp_path_factory: pytest.TempPathFactory, small_trials: Path, ycb_root: Path
) -> Path:
    """A calibrated Ego+L+V model folder, as `inon experiment train-model` writes it."""
    folder = tmp_path_factory.mktemp("served") / "model"
    train_predictor(
        small_trials,
        folder,
        ctx=prepare(ycb_root),
        row_label="Ego+L+V",
        config=TrainConfig(seeds=(1,), epochs=2),
    )
    return folder


@pytest.fixture(scope="session")
def predictor(served_model: Path, ycb_root: Path) -> Predictor:
    return Predictor.load(served_model, root=ycb_root)


@pytest.fixture(scope="module")
def service(predictor: Predictor, served_model: Path) -> Iterator[str]:
    """The model served without a token (loopback), with an 8 MiB upload limit."""
    app = create_app(predictor, model_dir=served_model, max_upload_bytes=8 * 1024 * 1024)
    with running(app) as url:
        yield url


@pytest.fixture()
def client(service: str) -> Iterator[InonClient]:
    with InonClient(service) as connection:
        yield connection
