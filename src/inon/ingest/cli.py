"""CLI commands of inon.ingest (registered by inon.cli)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from inon._cli_util import executor_config, failed, transient_bar
from inon.cli_options import DataRoot, Executor, RayAddress, Registry
from inon.data import known_objects
from inon.errors import InonError
from inon.ingest.report import IngestReport
from inon.ingest.topics import DEFAULT_COLOR_TOPIC, DEFAULT_DEPTH_SCALE, DEFAULT_DEPTH_TOPIC
from inon.objects import ObjectRegistry

# Commands import the readers inside, so `--help` loads no numpy, PIL or rosbags
# (tests/test_cli.py).
app = typer.Typer(help="Ingest ROS bags or the paper's trial JSON files.", no_args_is_help=True)

_EXIT_NOTE = (
    "Each bad input is reported with its file and reason and the rest go on; "
    "the command exits with status 1 if anything was skipped."
)


def _object_names(data_root: Path | None, registry: Path | None) -> tuple[str, ...]:
    """The paper's objects and the registered ones: what typed names resolve against."""

    return known_objects(data_root, ObjectRegistry.open(registry)).names


def _finish(report: IngestReport) -> None:
    lines = report.summary_lines()
    typer.echo(lines[0])
    for line in lines[1:]:
        typer.echo(line, err=True)
    if not report.ok:
        raise typer.Exit(code=1)


@app.command(
    "bags",
    help=f"Ingest ROS 1 (.bag) and ROS 2 (sqlite3, mcap) bags into a trial "
    f"dataset, one trial per bag: pre = first frame, post = last frame of each topic. "
    f"The pair and trial come from the bag name OBJA#OBJB#TRIAL or from --pairs. "
    f"Trials already in the dataset are skipped, so a rerun resumes. {_EXIT_NOTE}",
)
def bags(
    paths: Annotated[
        list[Path],
        typer.Argument(
            help="Bag files, ROS 2 bag folders, or folders holding bags (searched recursively)."
        ),
    ],
    out: Annotated[
        Path, typer.Option("--out", help="Trial dataset directory (created if missing).")
    ],
    color_topic: Annotated[
        str, typer.Option(help="Colour image topic (sensor_msgs/Image or CompressedImage).")
    ] = DEFAULT_COLOR_TOPIC,
    depth_topic: Annotated[
        str, typer.Option(help="Depth image topic (16UC1 mm, 32FC1 m, or compressedDepth).")
    ] = DEFAULT_DEPTH_TOPIC,
    info_topic: Annotated[
        str | None,
        typer.Option(
            help="camera_info topic for intrinsics (default: camera_info beside depth, else "
            "colour)."
        ),
    ] = None,
    pre_time: Annotated[
        float | None,
        typer.Option(
            help="Take the pre frames nearest this time "
            "(seconds from the bag's start) instead of the first."
        ),
    ] = None,
    post_time: Annotated[
        float | None,
        typer.Option(
            help="Take the post frames nearest this time "
            "(seconds from the bag's start) instead of the last."
        ),
    ] = None,
    pairs: Annotated[
        Path | None,
        typer.Option(
            "--pairs",
            help="CSV file,grasped,target,trial[,label_in,label_on] naming each bag's trial.",
        ),
    ] = None,
    pooled: Annotated[
        bool, typer.Option("--pooled", help="Store 64x48 pooled trials instead of full resolution.")
    ] = False,
    workers: Annotated[
        int, typer.Option("--workers", min=1, help="Bags read in parallel processes.")
    ] = 1,
    executor: Executor = "local",
    ray_address: RayAddress = None,
    data_root: DataRoot = None,
    registry: Registry = None,
) -> None:
    from inon.ingest.pipeline import BagOptions, ingest_bags

    options = BagOptions(
        color_topic=color_topic,
        depth_topic=depth_topic,
        info_topic=info_topic,
        pre_time=pre_time,
        post_time=post_time,
        resolution="pooled" if pooled else "full",
    )
    try:
        where = executor_config(executor, workers, ray_address)
        names = _object_names(data_root, registry)
        with transient_bar("bags") as bar:
            report = ingest_bags(
                paths,
                out,
                names,
                options,
                pairs_csv=pairs,
                executor=where,
                on_planned=bar.set_total,
                on_done=lambda _bag: bar.advance(),
            )
    except InonError as error:
        raise failed(error) from error
    _finish(report)


@app.command(
    "legacy-json",
    help=f"Ingest the paper's downsampled trial JSON files into a "
    f"pooled (64x48) trial dataset. Depth maps are taken as the average raw 16UC1 "
    f"depth in millimetres and multiplied by --depth-scale to get metres; 0 and NaN "
    f"mean no return. Hand-typed object names are resolved against the catalog. "
    f"Several files merge; a trial given by two files is kept from the first and "
    f"reported. {_EXIT_NOTE}",
)
def legacy_json(
    files: Annotated[list[Path], typer.Argument(help="Trial JSON files.")],
    out: Annotated[
        Path, typer.Option("--out", help="Pooled trial dataset directory (created if missing).")
    ],
    depth_scale: Annotated[
        float, typer.Option(help="Metres per depth map unit (0.001: millimetres).")
    ] = DEFAULT_DEPTH_SCALE,
    data_root: DataRoot = None,
    registry: Registry = None,
) -> None:
    from inon.ingest.legacy import ingest_legacy_json

    try:
        names = _object_names(data_root, registry)
        with transient_bar("files", total=len(files)) as bar:
            report = ingest_legacy_json(
                files,
                out,
                names,
                depth_scale=depth_scale,
                on_file=lambda _path, _count: bar.advance(),
            )
    except InonError as error:
        raise failed(error) from error
    _finish(report)
