"""One drop trial: the pre- and post-manipulation RGB-D scans of a grasped and a target object."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from inon.trials.errors import TrialsError

# The paper's downsampled form: 640x480 average-pooled by 10x10.
POOLED_HEIGHT = 48
POOLED_WIDTH = 64
POOL_FACTOR = 10

Intrinsics = tuple[float, float, float, float]

_FORBIDDEN_NAME_CHARS = ("#", "/", "\\", "\0")


def check_name(field: str, value: object) -> None:
    """An object name usable in a trial key: non-empty, without '#', '/', '\\' or NUL."""
    if not isinstance(value, str) or not value.strip():
        raise TrialsError(f"{field} must be a non-empty object name, got {value!r}")
    for char in _FORBIDDEN_NAME_CHARS:
        if char in value:
            # '#' separates the parts of a key and '/' would escape the trials/ folder.
            raise TrialsError(f"{field} {value!r} must not contain {char!r}")


def _check_label(field: str, value: object) -> None:
    if value is not None and (isinstance(value, bool) or value not in (0, 1)):
        raise TrialsError(f"{field} must be 1, 0 or None, got {value!r}")


def _readonly_rgb(field: str, image: object) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise TrialsError(f"{field} must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise TrialsError(
            f"{field} must be an HxWx3 uint8 array, got shape {image.shape} dtype {image.dtype}"
        )
    view = image.view()
    view.flags.writeable = False
    return view


def normalize_depth(depth: np.ndarray) -> np.ndarray:
    """Depth as float32 metres with every invalid pixel (0, negative, inf, NaN) set to NaN."""
    metres = np.asarray(depth, dtype=np.float32)
    # Depth that is already normalised (NaN its only invalid value) is returned as it is:
    # two quick scans instead of a select over every pixel (a 640x480 frame passes here more
    # than once on its way to a prediction).
    if not (metres <= 0).any() and not np.isinf(metres).any():
        return metres
    valid = (metres > 0) & (metres < np.inf)
    return np.where(valid, metres, np.float32(np.nan))


# A RealSense D415 reads up to about 10 m; a tabletop scan's typical depth is well under it.
MAX_TABLETOP_DEPTH_M = 20.0
# ... and nothing nearer than about 10 cm (its minimum range): a median of a few millimetres
# is metres written as integer millimetres (1 m -> 1 mm) or metres divided by 1000 twice.
MIN_TABLETOP_DEPTH_M = 0.05


def check_depth_scan(field: str, metres: np.ndarray) -> None:
    """Refuse depth that cannot be a tabletop scan in metres: no valid pixel at all (all NaN,
    zero, negative or infinite), a median depth beyond MAX_TABLETOP_DEPTH_M (millimetres
    read as metres), or one nearer than MIN_TABLETOP_DEPTH_M (metres read as millimetres)."""
    sample = metres[::4, ::4] if metres.size > 4096 else metres  # the median of a grid
    valid = sample[np.isfinite(sample)]
    if valid.size == 0 and not np.isfinite(metres).any():
        raise TrialsError(
            f"{field} has no valid depth pixel (all NaN, zero, negative or infinite): "
            "not a depth scan"
        )
    if valid.size and (median := float(np.median(valid))) > MAX_TABLETOP_DEPTH_M:
        raise TrialsError(
            f"{field} has a median depth of {median:.0f} m, which cannot be a tabletop scan: "
            "millimetres read as metres? (divide by 1000)"
        )
    if valid.size and median < MIN_TABLETOP_DEPTH_M:
        raise TrialsError(
            f"{field} has a median depth of {median * 1000:.1f} mm, nearer than any depth "
            "camera sees: metres stored as integer millimetres, or divided by 1000 twice?"
        )


def _readonly_depth(field: str, depth: object) -> np.ndarray:
    if not isinstance(depth, np.ndarray):
        raise TrialsError(f"{field} must be a numpy array, got {type(depth).__name__}")
    if depth.ndim != 2:
        raise TrialsError(f"{field} must be an HxW array, got shape {depth.shape}")
    if depth.dtype.kind != "f":
        # Integer depth is nearly always raw 16UC1 millimetres; refuse to guess the unit.
        raise TrialsError(
            f"{field} must hold float metres, got dtype {depth.dtype} "
            "(convert 16UC1 millimetres by dividing by 1000)"
        )
    metres = normalize_depth(depth)
    check_depth_scan(field, metres)
    if metres is depth:
        metres = depth.view()
    metres.flags.writeable = False
    return metres


def _check_intrinsics(value: object) -> Intrinsics | None:
    if value is None:
        return None
    try:
        if not isinstance(value, Iterable):
            raise TypeError(value)
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError) as error:
        raise TrialsError(f"intrinsics must be (fx, fy, cx, cy) or None, got {value!r}") from error
    if len(values) != 4 or not all(np.isfinite(values)) or values[0] <= 0 or values[1] <= 0:
        raise TrialsError(f"intrinsics must be finite (fx, fy, cx, cy), fx, fy > 0, got {value!r}")
    return values


def _finite(field: str, values: object, length: int) -> tuple[float, ...]:
    try:
        if not isinstance(values, Iterable) or isinstance(values, str):
            raise TypeError(values)
        found = tuple(float(v) for v in values)
    except (TypeError, ValueError) as error:
        raise TrialsError(f"{field} must be {length} numbers, got {values!r}") from error
    if len(found) != length or not all(np.isfinite(found)):
        raise TrialsError(f"{field} must be {length} finite numbers, got {values!r}")
    return found


@dataclass(frozen=True)
class TargetLocation:
    """Where O_T is in a trial's pre scan, in any of three forms (each optional, one at least):
    `pixel` (u, v) and `box` (u_min, v_min, u_max, v_max) in the pixel coordinates of the
    full-size colour image of `image_size` (width, height; pixel centres at whole numbers, a
    box's edges the outer pixels' edges), and `point_m` (x, y, z) in metres in the camera frame
    (OpenCV axes: x right, y down, z forward), with `intrinsics` (fx, fy, cx, cy) of that image
    to project it when no trial gives them. `inon.trials.location` reads one from a robot's
    request and places it in the scans a detector reads."""

    pixel: tuple[float, float] | None = None
    box: tuple[float, float, float, float] | None = None
    point_m: tuple[float, float, float] | None = None
    image_size: tuple[int, int] | None = None
    intrinsics: Intrinsics | None = None

    def __post_init__(self) -> None:
        set_field = object.__setattr__
        if self.pixel is None and self.box is None and self.point_m is None:
            raise TrialsError("a target location needs a pixel, a box or a 3D point")
        if self.pixel is not None:
            set_field(self, "pixel", _finite("target pixel", self.pixel, 2))
        if self.box is not None:
            box = _finite("target box", self.box, 4)
            if box[2] < box[0] or box[3] < box[1]:
                raise TrialsError(f"target box must be (u_min, v_min, u_max, v_max), got {box}")
            set_field(self, "box", box)
        if self.point_m is not None:
            point = _finite("target point", self.point_m, 3)
            if point[2] <= 0:
                raise TrialsError(f"target point must lie in front of the camera, got {point}")
            set_field(self, "point_m", point)
        if (self.pixel is not None or self.box is not None) and self.image_size is None:
            raise TrialsError("a target pixel or box needs the image size it refers to")
        if self.image_size is not None:
            size = _finite("image size", self.image_size, 2)
            if size[0] < 1 or size[1] < 1 or size != tuple(round(v) for v in size):
                raise TrialsError(f"image size must be two whole numbers >= 1, got {size}")
            set_field(self, "image_size", (int(size[0]), int(size[1])))
        set_field(self, "intrinsics", _check_intrinsics(self.intrinsics))

    def to_json(self) -> dict[str, list[float] | list[int]]:
        out: dict[str, list[float] | list[int]] = {}
        for name in ("pixel", "box", "point_m", "image_size", "intrinsics"):
            value = getattr(self, name)
            if value is not None:
                out[name] = list(value)
        return out

    @classmethod
    def from_json(cls, document: object) -> TargetLocation:
        if not isinstance(document, dict):
            raise TrialsError(f"a target location is a JSON object, got {document!r}")
        unknown = set(document) - {"pixel", "box", "point_m", "image_size", "intrinsics"}
        if unknown:
            raise TrialsError(f"a target location has unknown fields {sorted(unknown)}")
        return cls(**document)


DomainValues = dict[str, int | str]  # the domain values a simulated trial was drawn with


class RGBDScan(Protocol):
    """One RGB-D frame: a colour image and its depth map (a simulated frame, a robot's scan)."""

    @property
    def rgb(self) -> np.ndarray: ...

    @property
    def depth(self) -> np.ndarray: ...


def _check_domains(value: object) -> DomainValues | None:
    if value is None:
        return None
    if not isinstance(value, dict) or not all(
        isinstance(k, str) and isinstance(v, int | str) and not isinstance(v, bool)
        for k, v in value.items()
    ):
        raise TrialsError(f"domains must map names to whole numbers or names, got {value!r}")
    return dict(value)


@dataclass(frozen=True, eq=False)
class Trial:
    """A drop trial. Arrays are read-only; depth is float32 metres with NaN for invalid pixels.

    Construction validates every field and normalises depth (0, negative and non-finite values,
    as sensors report missing returns, become NaN), so a Trial that exists is consistent; depth
    that cannot be a tabletop scan in metres is refused (`check_depth_scan`).
    """

    grasped: str
    target: str
    trial: int
    pre_rgb: np.ndarray
    post_rgb: np.ndarray
    pre_depth: np.ndarray
    post_depth: np.ndarray
    intrinsics: Intrinsics | None
    label_in: int | None
    label_on: int | None
    source: str
    # Optional (trial format version 2): where O_T is (the simulator records the truth), and
    # the simulator's domain values this trial was drawn with.
    target_location: TargetLocation | None = None
    domains: DomainValues | None = None

    def __post_init__(self) -> None:
        check_name("grasped", self.grasped)
        check_name("target", self.target)
        if isinstance(self.trial, bool) or not isinstance(self.trial, int | np.integer):
            raise TrialsError(f"trial must be an int, got {self.trial!r}")
        if self.trial < 0:
            raise TrialsError(f"trial must be >= 0, got {self.trial}")
        _check_label("label_in", self.label_in)
        _check_label("label_on", self.label_on)
        if not isinstance(self.source, str) or not self.source:
            raise TrialsError(f"source must be a non-empty string, got {self.source!r}")
        pre_rgb = _readonly_rgb("pre_rgb", self.pre_rgb)
        post_rgb = _readonly_rgb("post_rgb", self.post_rgb)
        pre_depth = _readonly_depth("pre_depth", self.pre_depth)
        post_depth = _readonly_depth("post_depth", self.post_depth)
        size = pre_rgb.shape[:2]
        for field, array in (
            ("post_rgb", post_rgb),
            ("pre_depth", pre_depth),
            ("post_depth", post_depth),
        ):
            if array.shape[:2] != size:
                raise TrialsError(
                    f"{field} is {array.shape[0]}x{array.shape[1]} (HxW) but pre_rgb is "
                    f"{size[0]}x{size[1]}: all four frames of a trial must have one size"
                )
        set_field = object.__setattr__  # frozen: normalised values are set once, here
        set_field(self, "trial", int(self.trial))
        set_field(self, "pre_rgb", pre_rgb)
        set_field(self, "post_rgb", post_rgb)
        set_field(self, "pre_depth", pre_depth)
        set_field(self, "post_depth", post_depth)
        set_field(self, "intrinsics", _check_intrinsics(self.intrinsics))
        if self.target_location is not None and not isinstance(
            self.target_location, TargetLocation
        ):
            raise TrialsError(
                f"target_location must be a TargetLocation, got {self.target_location!r}"
            )
        set_field(self, "domains", _check_domains(self.domains))
        for label in ("label_in", "label_on"):
            value = getattr(self, label)
            set_field(self, label, None if value is None else int(value))

    @classmethod
    def of_scans(
        cls,
        *,
        grasped: str,
        target: str,
        trial: int,
        pre: RGBDScan,
        post: RGBDScan,
        intrinsics: Intrinsics | None,
        label_in: int | None,
        label_on: int | None,
        source: str,
        target_location: TargetLocation | None = None,
        domains: DomainValues | None = None,
    ) -> Trial:
        """The trial whose pre and post scans are `pre` and `post` (each a colour image and
        its depth map)."""
        return cls(
            grasped,
            target,
            trial,
            pre.rgb,
            post.rgb,
            pre.depth,
            post.depth,
            intrinsics,
            label_in,
            label_on,
            source,
            target_location,
            domains,
        )

    @property
    def key(self) -> str:
        return make_key(self.grasped, self.target, self.trial)

    @property
    def height(self) -> int:
        return int(self.pre_rgb.shape[0])

    @property
    def width(self) -> int:
        return int(self.pre_rgb.shape[1])

    def replace(self, **changes: object) -> Trial:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


def make_key(grasped: str, target: str, trial: int) -> str:
    return f"{grasped}#{target}#{trial}"


# Integers below 2**24 are exact in float32, and so is every partial sum of them: a float32
# matrix product adds such integers exactly, in whatever order it adds them.
_FLOAT32_EXACT = 2**24


@functools.lru_cache(maxsize=8)
def _column_summer(factor: int, channels: int) -> np.ndarray:
    """(factor * channels, channels) float32 0/1 matrix: a block row's interleaved
    (column, channel) values -> its per-channel sums."""
    summer = np.zeros((factor * channels, channels), np.float32)
    for column in range(factor):
        summer[column * channels + np.arange(channels), np.arange(channels)] = 1.0
    summer.flags.writeable = False
    return summer


def _sum_blocks(array: np.ndarray, factor: int, dtype: type[np.generic]) -> np.ndarray:
    """Sums of factor x factor blocks of an (H, W, ...) array, in `dtype`.

    Rows are added first (whole contiguous rows at a time, in order). The columns of each block are
    then added by one float32 matrix product where the sums are integers below 2**24 (exact),
    else as `factor` strided additions. Both are many times faster than one reduction over
    axes (1, 3) of a reshaped view (pooling was most of a 640x480 prediction); integer sums
    are exact either way.
    """
    height, width = array.shape[0] // factor, array.shape[1] // factor
    row_sums = array.reshape(height, factor, -1).sum(axis=1, dtype=dtype)
    channels = int(np.prod(array.shape[2:], dtype=np.int64))
    if np.issubdtype(array.dtype, np.integer) and np.issubdtype(dtype, np.integer):
        largest = factor * factor * int(np.iinfo(array.dtype).max)
        if largest < _FLOAT32_EXACT:
            blocks = row_sums.reshape(height * width, factor * channels).astype(np.float32)
            sums = (blocks @ _column_summer(factor, channels)).astype(dtype)
            return sums.reshape((height, width, *array.shape[2:]))
    blocks = row_sums.reshape(height, width, factor, -1)
    summed = blocks[:, :, 0].copy()
    for k in range(1, factor):
        summed += blocks[:, :, k]
    return summed.reshape((height, width, *array.shape[2:]))


def _pool_rgb(image: np.ndarray, factor: int) -> np.ndarray:
    # Integer sums are exact, and an exact sum divided in float32 then rounded is what the
    # float32 mean of each block gave before.
    exact = np.uint16 if factor * factor * 255 <= np.iinfo(np.uint16).max else np.uint32
    sums = _sum_blocks(image, factor, exact)
    return np.rint(sums.astype(np.float32) / np.float32(factor * factor)).astype(np.uint8)


def _zero_invalid(depth: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """float32 depth with its invalid (NaN) pixels 0.0: an AND of the bits with a mask of
    all ones or all zeros, several times faster than np.where and faster than np.fmax."""
    mask = valid.astype(np.int32)
    np.negative(mask, out=mask)  # 1 -> -1: all 32 bits set
    np.bitwise_and(depth.view(np.int32), mask, out=mask)
    return mask.view(np.float32)


def _pool_depth(depth: np.ndarray, factor: int) -> np.ndarray:
    valid = np.isfinite(depth)
    exact = np.uint8 if factor * factor <= np.iinfo(np.uint8).max else np.uint32
    counts = _sum_blocks(valid.view(np.uint8), factor, exact)
    # float64 sums of float32 depths are exact at tabletop ranges, so the order of the
    # additions does not change them.
    known = depth if valid.all() else _zero_invalid(depth, valid)
    sums = _sum_blocks(known, factor, np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        pooled = (sums / counts).astype(np.float32)
    pooled[counts == 0] = np.nan  # a block with no valid pixel stays invalid
    return pooled


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def pool_frame(rgb: np.ndarray, depth: np.ndarray, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """One frame of a Trial (its validated colour and depth, H and W multiples of `factor`)
    average-pooled by factor x factor blocks, as `pool` pools it; read-only arrays that are
    again a valid Trial's (the mean of depths > 0 is > 0), so they are not checked again."""
    return _read_only(_pool_rgb(rgb, factor)), _read_only(_pool_depth(depth, factor))


def pool(trial: Trial, factor: int = POOL_FACTOR) -> Trial:
    """Average-pool a trial by factor x factor blocks (640x480 -> 64x48 with the default 10).

    RGB is the mean of each block, rounded. Depth is the mean of the valid (non-NaN) pixels of
    each block; a block with none stays NaN. Intrinsics are scaled so that pixel centres map
    onto the pooled grid: fx' = fx/k, fy' = fy/k, cx' = (cx + 0.5)/k - 0.5 (same for cy).
    """
    if factor < 1:
        raise TrialsError(f"pool factor must be >= 1, got {factor}")
    if factor == 1:
        return trial
    if trial.height % factor or trial.width % factor:
        raise TrialsError(
            f"trial {trial.key} is {trial.height}x{trial.width} (HxW), "
            f"not divisible into {factor}x{factor} blocks"
        )
    intrinsics = None
    if trial.intrinsics is not None:
        fx, fy, cx, cy = trial.intrinsics
        intrinsics = (
            fx / factor,
            fy / factor,
            (cx + 0.5) / factor - 0.5,
            (cy + 0.5) / factor - 0.5,
        )
    pre_rgb, pre_depth = pool_frame(trial.pre_rgb, trial.pre_depth, factor)
    post_rgb, post_depth = pool_frame(trial.post_rgb, trial.post_depth, factor)
    return dataclasses.replace(
        trial,
        pre_rgb=pre_rgb,
        post_rgb=post_rgb,
        pre_depth=pre_depth,
        post_depth=post_depth,
        intrinsics=intrinsics,
    )
