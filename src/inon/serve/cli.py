"""`inon serve` and `inon ros`: thin commands over `inon.serve.app` and `inon.serve.ros`.

The web framework and rospy are imported inside the commands, so `inon --help` stays quick.
"""

from __future__ import annotations

import socket
import sys
from pathlib import Path
from typing import Annotated

import typer

from inon._cli_util import reports_errors
from inon.cli_options import DataRoot, ModelOption, Registry
from inon.objects import ObjectRegistry
from inon.serve.access_token import TOKEN_ENV, read_token
from inon.serve.errors import ServeError

DEFAULT_KEEP_MAX_MB = 2048.0

KeepDir = Annotated[
    Path | None,
    typer.Option(
        "--keep",
        help="Folder to keep every answer in, with its scans, for /review and `inon trials "
        "from-kept` (default: kept/ under inon's data folder, $INON_CACHE or ~/.cache/inon).",
    ),
]
NoKeep = Annotated[bool, typer.Option("--no-keep", help="Keep no answers.")]
KeepMaxMb = Annotated[
    float,
    typer.Option(
        "--keep-max-mb",
        min=1.0,
        help="Size cap of the kept scans: over it the oldest unlabelled answers are dropped "
        "(never a labelled one).",
    ),
]


def keep_folder(keep: Path | None) -> Path:
    """The kept answers' folder: --keep, else the default under inon's data folder."""
    if keep is not None:
        return keep
    from inon.serve.kept import default_keep_dir

    return default_keep_dir()


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket (port 0: any free port), so the port is known before serving."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host.strip("[]"), port))
    except OSError as error:
        sock.close()
        raise ServeError(f"cannot listen on {host}:{port}: {error.strerror or error}") from error
    sock.listen(2048)
    sock.set_inheritable(True)
    return sock


@reports_errors
def serve_command(
    model: ModelOption = None,
    host: Annotated[
        str,
        typer.Option(
            "--host", help="Address to listen on; beyond loopback an access token is required."
        ),
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", min=0, max=65535, help="0: any free port.")] = 8000,
    token_file: Annotated[
        Path | None,
        typer.Option(
            "--token-file",
            help=f"File whose first line is the access token (or set ${TOKEN_ENV}). Clients "
            "send it as 'Authorization: Bearer TOKEN'; checked on all but /v1/health.",
        ),
    ] = None,
    max_upload_mb: Annotated[
        float, typer.Option("--max-upload-mb", min=0.01, help="Largest request body accepted.")
    ] = 16.0,
    samples: Annotated[
        bool,
        typer.Option("--samples/--no-samples", help="Offer simulated sample trials on the page."),
    ] = True,
    root: DataRoot = None,
    access_log: Annotated[
        bool, typer.Option("--access-log/--no-access-log", help="Log every request.")
    ] = False,
    registry: Registry = None,
    workers: Annotated[
        int,
        typer.Option(
            "--workers",
            min=1,
            max=64,
            help="Worker processes (each loads the model; use one per core to use them all).",
        ),
    ] = 1,
    max_batch: Annotated[
        int,
        typer.Option(
            "--max-batch",
            min=1,
            max=256,
            help="Most concurrent scan predictions answered in one model call (1: each alone).",
        ),
    ] = 16,
    keep: KeepDir = None,
    no_keep: NoKeep = False,
    keep_max_mb: KeepMaxMb = DEFAULT_KEEP_MAX_MB,
) -> None:
    """Serve the model over HTTP: answers in milliseconds, the model loaded once; the page to
    try it at http://HOST:PORT/, the API under /v1 (its docs at /v1/docs)."""
    from inon.serve.security import check_binding
    from inon.serve.workers import (  # prometheus_client: 40 ms, not for `--help`
        UVICORN_SPEED,
        ServeSettings,
        build_app,
        serve_workers,
        uvicorn_logging,
    )

    token = read_token(token_file)
    check_binding(host, token)
    if model is not None and not model.is_dir():
        raise ServeError("no model folder here (train one with inon experiment train-model)", model)
    settings = ServeSettings(
        model=None if model is None else str(model),
        root=None if root is None else str(root),
        registry=None if registry is None else str(registry),
        token_file=None if token_file is None else str(token_file),
        max_upload_bytes=int(max_upload_mb * 1024 * 1024),
        samples=samples,
        max_batch=max_batch,
        keep=None if no_keep else str(keep_folder(keep)),
        keep_max_bytes=int(keep_max_mb * 1024 * 1024),
    )
    if workers == 1:
        app = build_app(settings)  # the model loads before the port is announced
    sock = bind_socket(host, port)
    bound_host, bound_port = sock.getsockname()[:2]
    shown = f"[{bound_host}]" if ":" in bound_host else bound_host
    # The first line on stdout says where it listens (scripts and tests read it). With several
    # workers, requests wait in the socket's queue until the first worker has loaded the model.
    print(f"inon serve: listening on http://{shown}:{bound_port}/", flush=True)
    shown_model = "the shipped detector" if model is None else model
    print(
        f"inon serve: model {shown_model}, {workers} worker process(es), "
        f"token {'required' if token else 'not required (loopback only)'}, "
        f"answers kept {'nowhere (--no-keep)' if no_keep else f'in {keep_folder(keep)}'}",
        file=sys.stderr,
        flush=True,
    )
    if workers > 1:
        serve_workers(settings, sock, workers=workers, access_log=access_log)
        return
    import uvicorn

    config = uvicorn.Config(
        app,
        **UVICORN_SPEED,
        **uvicorn_logging(access_log),
        timeout_graceful_shutdown=5,
    )
    uvicorn.Server(config).run(sockets=[sock])


@reports_errors
def ros_command(
    model: ModelOption = None,
    color_topic: Annotated[
        str, typer.Option("--color-topic", help="sensor_msgs/Image colour topic.")
    ] = "/camera/color/image_raw",
    depth_topic: Annotated[
        str,
        typer.Option("--depth-topic", help="sensor_msgs/Image depth topic (16UC1 mm or 32FC1 m)."),
    ] = "/camera/depth/image_rect_raw",
    name: Annotated[str, typer.Option("--name", help="The node's name.")] = "inon",
    grasped: Annotated[
        str | None, typer.Option("--grasped", help="O_G when triggers do not name it.")
    ] = None,
    target: Annotated[
        str | None, typer.Option("--target", help="O_T when triggers do not name it.")
    ] = None,
    min_confidence: Annotated[
        float | None,
        typer.Option(
            "--min-confidence", min=0.5, max=1.0, help="Decide yes/no at this confidence."
        ),
    ] = None,
    root: DataRoot = None,
    registry: Registry = None,
    keep: KeepDir = None,
    no_keep: NoKeep = False,
    keep_max_mb: KeepMaxMb = DEFAULT_KEEP_MAX_MB,
) -> None:
    """A ROS 1 node: keeps the latest colour and depth frames, takes the pre and post scans on
    ~trigger ("pre" / "post" or JSON with the objects) and publishes the answer of `inon
    predict` as JSON on ~answer. Needs a running master ($ROS_MASTER_URI)."""
    from inon.serve.ros import import_rospy, run_node

    import_rospy()  # a clear error before the model loads
    import torch

    from inon.predict import Predictor

    torch.set_num_threads(1)
    predictor = Predictor.load(model, root=root, registry=ObjectRegistry.open(registry))
    keeper = None
    if not no_keep:
        from inon.serve.keeper import Keeper
        from inon.serve.kept import KeptStore

        store = KeptStore(keep_folder(keep), max_bytes=int(keep_max_mb * 1024 * 1024))
        keeper = Keeper(store, predictor.model_name)
    run_node(
        predictor,
        name=name,
        color_topic=color_topic,
        depth_topic=depth_topic,
        grasped=grasped,
        target=target,
        min_confidence=min_confidence,
        keeper=keeper,
    )
