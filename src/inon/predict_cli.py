"""`inon predict`: the command over `inon.predict.Predictor`.

torch and the models are imported when the command runs, not to show its `--help`.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from inon._cli_util import reports_errors
from inon.cli_options import DataRoot, ModelOption, Registry
from inon.objects import ObjectRegistry
from inon.objects.errors import NameResolutionError
from inon.objects.names import resolve_typed_name
from inon.trials.errors import TrialsError

if TYPE_CHECKING:
    from inon.trials.location import LocationRequest


def _resolve_name(typed: str, names: Sequence[str]) -> str:

    try:
        return resolve_typed_name(typed, names)
    except NameResolutionError as error:
        from inon.predict import PredictError

        raise PredictError(str(error)) from None


def _target_location(
    pixel: str | None, box: str | None, point: str | None, intrinsics: str | None
) -> LocationRequest | None:
    from inon.predict import PredictError
    from inon.trials.location import parse_location

    try:
        return parse_location(pixel=pixel, box=box, point=point, intrinsics=intrinsics)
    except TrialsError as error:
        raise PredictError(error.reason) from None


@reports_errors
def predict_command(
    grasped: Annotated[str, typer.Option("--grasped", help="Grasped object (O_G), by name.")],
    target: Annotated[str, typer.Option("--target", help="Target object (O_T), by name.")],
    pre: Annotated[
        list[Path] | None,
        typer.Option(
            "--pre",
            help="Pre scan: a bag (its first frame), or an RGB image and a depth map "
            "(give --pre twice, in either order). Colour: 8-bit PNG/JPEG or HxWx3 uint8 .npy; "
            "depth: 16-bit PNG or integer .npy in mm, or float .npy in metres.",
        ),
    ] = None,
    post: Annotated[
        list[Path] | None,
        typer.Option("--post", help="Post scan: a bag (its last frame), or image + depth map."),
    ] = None,
    bag: Annotated[
        Path | None,
        typer.Option("--bag", help="One bag holding both scans (first frame pre, last post)."),
    ] = None,
    model: ModelOption = None,
    root: DataRoot = None,
    registry: Registry = None,
    min_confidence: Annotated[
        float | None,
        typer.Option(
            "--min-confidence",
            min=0.5,
            max=1.0,
            help="Answer yes/no only when this confident (calibrated), else abstain; also "
            "prints the test coverage and accuracy measured at this setting.",
        ),
    ] = None,
    target_pixel: Annotated[
        str | None,
        typer.Option(
            "--target-pixel",
            metavar="U,V",
            help="Where the target is (the place the robot aimed at): a pixel of the colour "
            "image, column U and row V, pixel centres at whole numbers. Example: 352,221.",
            rich_help_panel="Target location (one of)",
        ),
    ] = None,
    target_box: Annotated[
        str | None,
        typer.Option(
            "--target-box",
            metavar="U0,V0,U1,V1",
            help="Where the target is: a box of the colour image, pixels U0 <= u < U1 and "
            "V0 <= v < V1. Example: 280,150,440,310.",
            rich_help_panel="Target location (one of)",
        ),
    ] = None,
    target_point: Annotated[
        str | None,
        typer.Option(
            "--target-point",
            metavar="X,Y,Z",
            help="Where the target is: a 3D point in metres in the colour camera's optical "
            "frame (x right, y down, z forward); give --intrinsics too. Example: 0.02,-0.01,0.55.",
            rich_help_panel="Target location (one of)",
        ),
    ] = None,
    intrinsics: Annotated[
        str | None,
        typer.Option(
            "--intrinsics",
            metavar="FX,FY,CX,CY",
            help="The colour image's intrinsics in pixels, to project --target-point. "
            "Example: 615.0,615.5,320.5,240.5.",
            rich_help_panel="Target location (one of)",
        ),
    ] = None,
) -> None:
    """P(in) and P(on) for one drop trial (calibrated when the model was), printed as JSON.

    With no scan at all (no --bag, --pre or --post), the answer comes from the two objects'
    data alone (the object-data prior saved with the model: "will A go in B?" before the
    drop), and the JSON says "scan_used": false.

    With a target location (--target-pixel, --target-box, or --target-point with
    --intrinsics) the detector looks at the target there; without one it finds the target in
    the pre scan, and abstains when it finds several candidates. The JSON's "looked_at" is
    the box it read, in the colour image's pixels."""
    import torch

    from inon.ingest.scans import read_bag_scans, read_scan
    from inon.predict import PredictError, Predictor

    if bag is not None and (pre or post):
        raise PredictError("give either --bag or --pre and --post, not both")
    if bag is None and bool(pre) != bool(post):
        raise PredictError("give both --pre and --post scans (or --bag, or no scan at all)")
    request = _target_location(target_pixel, target_box, target_point, intrinsics)
    if request is not None and bag is None and not pre:
        raise PredictError("a target location needs scans (--bag, or --pre and --post)")
    # One trial through two small nets: extra intra-op threads cost more than they give.
    torch.set_num_threads(1)
    predictor = Predictor.load(model, root=root, registry=ObjectRegistry.open(registry))
    # One rule with ingest: a name that is not exact is read as the closest object and said so.
    typed = {"grasped": grasped, "target": target}
    names = {role: _resolve_name(name, predictor.objects.names) for role, name in typed.items()}
    renamed = {role: name for role, name in typed.items() if names[role] != name}
    for role, name in renamed.items():
        print(f"note: {role} {name!r} read as {names[role]!r}", file=sys.stderr)
    if bag is None and not pre:
        prediction = predictor.predict_prior(**names)
    else:
        if bag is not None:
            pre_scan, post_scan = read_bag_scans(bag)
        else:
            pre_scan = read_scan(pre or [], which="pre")
            post_scan = read_scan(post or [], which="post")
        location = None
        if request is not None:
            height, width = pre_scan.rgb.shape[:2]
            try:
                location = request.located(width, height)
            except TrialsError as error:
                raise PredictError(error.reason) from None
        prediction = predictor.predict(pre_scan, post_scan, **names, target_location=location)
    answer = predictor.answer(prediction, min_confidence)
    if renamed:
        answer["typed"] = renamed
    print(json.dumps(answer, allow_nan=False))
