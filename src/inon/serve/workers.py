"""`inon serve --workers N`: N uvicorn worker processes answering on one listening socket.

One process answers with one core at a time (Python's global lock); a machine's cores are
used by several. uvicorn's supervisor starts the workers (fresh interpreters, so each loads
the model itself), restarts one that dies, and stops them all on Ctrl-C / SIGTERM. The
workers read what to serve from `ServeSettings` in $INON_SERVE_WORKER, and count their
metrics into one folder (prometheus_client's multiprocess mode), removed when the service
stops, so /v1/metrics reports the whole service whichever worker answers it.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NotRequired, TypedDict

from inon.errors import InonError
from inon.objects import ObjectRegistry
from inon.serve.access_token import read_token
from inon.serve.errors import ServeError
from inon.serve.metrics import MULTIPROCESS_ENV

if TYPE_CHECKING:
    from fastapi import FastAPI

SETTINGS_ENV = "INON_SERVE_WORKER"


class UvicornSpeed(TypedDict):
    """uvicorn's event loop and HTTP parser (keyword arguments of `uvicorn.Config`)."""

    loop: str
    http: str


class UvicornLogging(TypedDict):
    """uvicorn's logging options (keyword arguments of `uvicorn.Config`)."""

    log_level: str | None
    access_log: bool
    log_config: NotRequired[dict[str, object]]  # a `logging.config.dictConfig` document


# uvicorn's C HTTP parser and event loop (both pinned in pyproject.toml), named rather than
# left to "auto", which would fall back to the pure-Python ones (several times slower per
# request) without a word if they were missing.
UVICORN_SPEED: UvicornSpeed = {"loop": "uvloop", "http": "httptools"}


def uvicorn_logging(access_log: bool) -> UvicornLogging:
    """uvicorn's logging options: its own messages from warnings up, and with `access_log`
    one line per request on stdout (uvicorn logs them at INFO, under a warning level they
    were never printed)."""
    if not access_log:
        return {"log_level": "warning", "access_log": False}
    import copy

    from uvicorn.config import LOGGING_CONFIG

    config = copy.deepcopy(LOGGING_CONFIG)
    config["loggers"]["uvicorn"]["level"] = "WARNING"
    config["loggers"]["uvicorn.error"]["level"] = "WARNING"
    config["loggers"]["uvicorn.access"]["level"] = "INFO"
    return {"log_level": None, "log_config": config, "access_log": True}


@dataclass(frozen=True)
class ServeSettings:
    """What a worker serves: `inon serve`'s options (the token itself travels as the file it
    is read from, or as $INON_SERVE_TOKEN, never in these settings)."""

    model: str | None  # None: the detector shipped with inon
    root: str | None = None
    registry: str | None = None
    token_file: str | None = None
    max_upload_bytes: int = 16 * 1024 * 1024
    samples: bool = True
    max_batch: int = 16
    keep: str | None = None  # the kept answers' folder (None: keep nothing)
    keep_max_bytes: int | None = None

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str) -> ServeSettings:
        try:
            return cls(**json.loads(text))
        except (ValueError, TypeError) as error:
            raise ServeError(f"${SETTINGS_ENV} is not valid: {error}", status=500) from error


def build_app(settings: ServeSettings, *, metrics_dir: Path | None = None) -> FastAPI:
    """Load the model and build the service's application (in this process)."""
    # Imported here, so that `inon serve --help` loads no torch or fastapi (tests/test_cli.py).
    import torch

    from inon.predict import Predictor
    from inon.serve.app import create_app
    from inon.serve.keeper import Keeper
    from inon.serve.kept import KeptStore
    from inon.serve.reload import ModelReload
    from inon.serve.samples import SampleTrials

    # One request is two small nets: extra intra-op threads only contend.
    torch.set_num_threads(1)

    def load() -> Predictor:
        return Predictor.load(
            settings.model, root=settings.root, registry=ObjectRegistry.open(settings.registry)
        )

    predictor = load()
    keeper = None
    if settings.keep is not None:
        store = KeptStore(settings.keep, max_bytes=settings.keep_max_bytes)
        keeper = Keeper(store, predictor.model_name)
    return create_app(
        predictor,
        model_dir=settings.model,
        token=read_token(None if settings.token_file is None else Path(settings.token_file)),
        max_upload_bytes=settings.max_upload_bytes,
        samples=SampleTrials(root=None if settings.root is None else Path(settings.root))
        if settings.samples
        else None,
        max_batch=settings.max_batch,
        metrics_dir=metrics_dir,
        keeper=keeper,
        reload=ModelReload(predictor.folder.path, load),
    )


def worker_app() -> FastAPI:
    """The application of one worker process (uvicorn's factory, called in the worker). A
    worker that cannot start says why in one line and exits as uvicorn's startup failure,
    which stops the service (instead of restarting workers that fail the same way)."""
    from uvicorn.config import STARTUP_FAILURE

    try:
        text = os.environ.get(SETTINGS_ENV)
        folder = os.environ.get(MULTIPROCESS_ENV)
        if text is None or folder is None:
            raise ServeError(f"a worker needs ${SETTINGS_ENV} and ${MULTIPROCESS_ENV}")
        return build_app(ServeSettings.from_json(text), metrics_dir=Path(folder))
    except InonError as error:
        print(f"inon serve: worker {os.getpid()}: {error}", file=sys.stderr, flush=True)
        sys.exit(STARTUP_FAILURE)


def serve_workers(
    settings: ServeSettings, sock: socket.socket, *, workers: int, access_log: bool
) -> None:
    """Serve on `sock` with `workers` processes until stopped."""
    import uvicorn
    from uvicorn.config import STARTUP_FAILURE
    from uvicorn.supervisors import Multiprocess

    if workers < 2:
        raise ServeError("serve_workers is for two workers or more", status=500)
    metrics_dir = tempfile.mkdtemp(prefix="inon-serve-metrics-")
    # The workers are spawned with this environment (prometheus_client reads the folder when
    # it is first imported, in each worker).
    os.environ[MULTIPROCESS_ENV] = metrics_dir
    os.environ[SETTINGS_ENV] = settings.to_json()
    config = uvicorn.Config(
        "inon.serve.workers:worker_app",
        factory=True,
        workers=workers,
        **UVICORN_SPEED,
        **uvicorn_logging(access_log),
        timeout_graceful_shutdown=5,
    )

    class Supervisor(Multiprocess):
        """uvicorn's supervisor, remembering a Ctrl-C: the service then ends as every
        command does after one (one line, exit 130), not with status 0."""

        interrupted = False

        def handle_int(self) -> None:
            self.interrupted = True
            super().handle_int()

    supervisor = Supervisor(config, sockets=[sock])
    try:
        supervisor.run()
    finally:
        shutil.rmtree(metrics_dir, ignore_errors=True)
        os.environ.pop(MULTIPROCESS_ENV, None)
        os.environ.pop(SETTINGS_ENV, None)
    if supervisor.interrupted:
        raise KeyboardInterrupt
    if any(process.exitcode == STARTUP_FAILURE for process in supervisor.processes):
        raise ServeError("a worker could not start (its reason is above); the service stopped")
