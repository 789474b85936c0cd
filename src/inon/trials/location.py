"""Where the target object (O_T) is in a robot's scans: the place it aimed at, as the robot
says it (`inon predict`'s options, the service's form fields, a ROS trigger), and where that
place lies in the scans a detector reads.

A location (`inon.trials.TargetLocation`, the form a trial records too) is

- a pixel (u, v) of the colour image: column u, row v, pixel centres at whole numbers (as
  OpenCV and a ROS CameraInfo's K count them), so (0, 0) is the top-left pixel's centre;
- a box (u0, v0, u1, v1) of the colour image: the pixels u0 <= u < u1, v0 <= v < v1 (its
  edges the outer pixels' edges), so (0, 0, W, H) is the whole image;
- a 3D point (x, y, z) in metres in the colour camera's optical frame (x right, y down, z
  forward: a ROS *_optical_frame) with the intrinsics (fx, fy, cx, cy) of that image, which
  project it to the pixel u = fx x / z + cx, v = fy y / z + cy.

A pixel or a box names the image it is in (`image_size`); a request's is the image sent with
it. One that gives several forms (a simulated trial records all three) is read by its box,
else its pixel, else its point.

The text form `parse_location` reads is numbers separated by commas: "U,V", "U0,V0,U1,V1",
"X,Y,Z" with "FX,FY,CX,CY" (a ROS trigger's JSON may give lists of numbers instead). Every
refusal is a `TrialsError` with one line: a field that is not numbers, a NaN, a box inverted
or empty, a point behind the camera or without intrinsics, two locations at once; and, once
the scans are known (`in_image`), a location outside the image.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from inon.errors import echo
from inon.trials.errors import TrialsError
from inon.trials.trial import Intrinsics, TargetLocation

LocationKind = Literal["pixel", "box", "point"]
_SIZES = {"pixel": 2, "box": 4, "point": 3}
_NAMES = {"pixel": "U,V", "box": "U0,V0,U1,V1", "point": "X,Y,Z", "intrinsics": "FX,FY,CX,CY"}

__all__ = [
    "ImageLocation",
    "LocationRequest",
    "TargetLocation",
    "in_image",
    "location_fields",
    "parse_location",
    "parse_numbers",
]


@dataclass(frozen=True)
class ImageLocation:
    """A target location in the pixels of the scans given: the point (u, v) it names (pixel
    centres at whole numbers) and, for a box, the box's edges (u0, v0, u1, v1)."""

    u: float
    v: float
    box: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class LocationRequest:
    """A location as a request gives it, before the scans it refers to are read: checked on
    its own (see the module docstring); `located` makes it a `TargetLocation` of the image."""

    kind: LocationKind
    values: tuple[float, ...]
    intrinsics: Intrinsics | None = None

    def located(self, width: int, height: int) -> TargetLocation:
        """The `TargetLocation` in a width x height colour image (a TrialsError when it lies
        outside it)."""
        if self.kind == "point":
            x, y, z = self.values
            location = TargetLocation(point_m=(x, y, z), intrinsics=self.intrinsics)
        elif self.kind == "pixel":
            u, v = self.values
            location = TargetLocation(pixel=(u, v), image_size=(width, height))
        else:
            u0, v0, u1, v1 = self.values
            location = TargetLocation(box=(u0, v0, u1, v1), image_size=(width, height))
        in_image(location, width, height)
        return location


def parse_location(
    *,
    pixel: object = None,
    box: object = None,
    point: object = None,
    intrinsics: object = None,
) -> LocationRequest | None:
    """At most one of pixel / box / point, each a "A,B,..." string or a list of numbers (the
    CLI's options, the service's form fields, a ROS trigger's JSON); intrinsics with a point
    only. None when none is given."""
    given = {"pixel": pixel, "box": box, "point": point}
    named = [name for name, value in given.items() if value is not None and value != ""]
    if len(named) > 1:
        raise TrialsError(f"give one target location, not {' and '.join(named)}")
    has_intrinsics = intrinsics is not None and intrinsics != ""
    if not named:
        if has_intrinsics:
            raise TrialsError("intrinsics go with a target point: give the point X,Y,Z too")
        return None
    kind: LocationKind = "pixel" if named[0] == "pixel" else "box" if named[0] == "box" else "point"
    values = _field(f"target {kind}", given[kind], _SIZES[kind])
    if kind == "box":
        u0, v0, u1, v1 = values
        if u0 >= u1 or v0 >= v1:
            raise TrialsError(
                f"target box ({_shown(values)}) is inverted or empty: give U0,V0,U1,V1 with "
                "U0 < U1 and V0 < V1"
            )
    if kind != "point":
        if has_intrinsics:
            raise TrialsError(f"intrinsics go with a target point only, not a {kind}")
        return LocationRequest(kind, values)
    if values[2] <= 0:
        raise TrialsError(
            f"target point ({_shown(values)}) is behind the camera (z = {values[2]:g} m): give "
            "it in the colour camera's optical frame, z forward"
        )
    if not has_intrinsics:
        raise TrialsError(
            "a target point needs the intrinsics FX,FY,CX,CY of the colour image to project it"
        )
    fx, fy, cx, cy = _field("intrinsics", intrinsics, 4)
    if fx <= 0 or fy <= 0:
        raise TrialsError(f"intrinsics ({_shown((fx, fy, cx, cy))}): FX and FY must be positive")
    return LocationRequest(kind, values, (fx, fy, cx, cy))


def in_image(location: TargetLocation, width: int, height: int) -> ImageLocation:
    """Where `location` lies in scans of width x height pixels: read by its box, else its
    pixel, else its point (projected with its intrinsics), in the image it names (scaled to
    the scans when it names another size: a full-size trial's location on its pooled scans).
    A TrialsError when it lies outside that image or cannot be placed."""
    size = location.image_size
    if location.box is None and location.pixel is None:
        if location.intrinsics is None:
            raise TrialsError(
                "a target point needs the intrinsics FX,FY,CX,CY of the colour image to project it"
            )
        size = size or (width, height)
    elif size is None:
        raise TrialsError("a target pixel or box needs the image size it refers to")
    own_width, own_height = size
    scale = width / own_width
    if not math.isclose(scale, height / own_height, rel_tol=1e-9):
        raise TrialsError(
            f"the target location refers to a {own_width}x{own_height} image, which the "
            f"{width}x{height} scans do not scale to"
        )

    def scaled(u: float) -> float:  # pixel centres at whole numbers in both grids
        return (u + 0.5) * scale - 0.5

    if location.box is not None:
        u0, v0, u1, v1 = location.box
        if u0 < 0 or v0 < 0 or u1 > own_width or v1 > own_height or u0 >= u1 or v0 >= v1:
            raise TrialsError(
                f"target box ({_shown(location.box)}) is outside the {own_width}x{own_height} "
                f"image or empty (it must lie within 0,0,{own_width},{own_height})"
            )
        box = (u0 * scale, v0 * scale, u1 * scale, v1 * scale)
        return ImageLocation((box[0] + box[2]) / 2 - 0.5, (box[1] + box[3]) / 2 - 0.5, box)
    if location.pixel is not None:
        u, v = location.pixel
        what = f"target pixel ({_shown(location.pixel)})"
    else:
        assert location.point_m is not None and location.intrinsics is not None
        x, y, z = location.point_m
        fx, fy, cx, cy = location.intrinsics
        u, v = fx * x / z + cx, fy * y / z + cy
        what = (
            f"target point ({_shown(location.point_m)}) projects to pixel ({u:.1f}, {v:.1f}), which"
        )
    if not (-0.5 <= u < own_width - 0.5 and -0.5 <= v < own_height - 0.5):
        raise TrialsError(
            f"{what} is outside the {own_width}x{own_height} image (pixels 0..{own_width - 1}, "
            f"0..{own_height - 1})"
        )
    return ImageLocation(scaled(u), scaled(v))


def location_fields(location: TargetLocation) -> dict[str, str]:
    """The service's form fields (and the CLI's option values) naming a location, by the form
    `in_image` reads: {"target_box": "U0,V0,U1,V1"}, {"target_pixel": "U,V"} or
    {"target_point": "X,Y,Z", "intrinsics": "FX,FY,CX,CY"}."""
    if location.box is not None:
        return {"target_box": _joined(location.box)}
    if location.pixel is not None:
        return {"target_pixel": _joined(location.pixel)}
    assert location.point_m is not None
    if location.intrinsics is None:
        raise TrialsError("a target point needs the intrinsics FX,FY,CX,CY to be sent")
    return {"target_point": _joined(location.point_m), "intrinsics": _joined(location.intrinsics)}


def parse_numbers(what: str, text: str, count: int) -> tuple[float, ...]:
    """count numbers from "A,B,..." (spaces allowed), each finite."""
    parts = [part.strip() for part in str(text).split(",")]
    try:
        values = tuple(float(part) for part in parts)
    except ValueError:
        raise TrialsError(
            f"{what} must be {count} numbers separated by commas, got {echo(text)}"
        ) from None
    return _numbers(what, values, count)


def _field(what: str, value: object, count: int) -> tuple[float, ...]:
    if isinstance(value, str):
        return parse_numbers(what, value, count)
    return _numbers(what, value, count)


def _numbers(what: str, values: object, count: int) -> tuple[float, ...]:
    expected = _NAMES.get(what.removeprefix("target "), f"{count} values")
    if not isinstance(values, Sequence) or isinstance(values, str):
        raise TrialsError(f"{what} must be {count} numbers ({expected}), got {echo(values)}")
    if len(values) != count or any(isinstance(v, bool) for v in values):
        raise TrialsError(f"{what} must be {count} numbers ({expected}), got {echo(values)}")
    try:
        numbers = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise TrialsError(
            f"{what} must be {count} numbers ({expected}), got {echo(values)}"
        ) from None
    if not all(math.isfinite(v) for v in numbers):
        raise TrialsError(f"{what} must be finite numbers, got {_shown(numbers)}")
    return numbers


def _joined(values: Sequence[float]) -> str:
    return ",".join(repr(float(v)) for v in values)


def _shown(values: Sequence[float]) -> str:
    return ", ".join(f"{v:g}" for v in values)
