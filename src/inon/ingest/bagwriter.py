"""Write drop-trial bags (ROS 1, ROS 2 sqlite3 or mcap) with rosbags.

Used by the tests and the benchmark to make real bag files from synthetic scenes, and by anyone
who needs a bag in the robot's layout: colour and depth image topics plus camera_info.
"""

from __future__ import annotations

import io
import struct
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from PIL import Image as PILImage

from inon.ingest.bags import DEFAULT_COLOR_TOPIC, DEFAULT_DEPTH_TOPIC

Storage = Literal["ros1", "sqlite3", "mcap"]
STORAGES: tuple[Storage, ...] = ("ros1", "sqlite3", "mcap")


@dataclass(frozen=True)
class BagFrame:
    """One colour frame (HxWx3 uint8 RGB) and one depth frame (HxW uint16 millimetres)."""

    timestamp_ns: int
    rgb: np.ndarray
    depth_mm: np.ndarray


@dataclass(frozen=True)
class BagLayout:
    """How frames are encoded and on which topics (the defaults: the robot's RealSense)."""

    color_topic: str = DEFAULT_COLOR_TOPIC
    depth_topic: str = DEFAULT_DEPTH_TOPIC
    info_topic: str | None = "/camera/depth/camera_info"
    # rgb8, bgr8, rgba8, bgra8, mono8, or "jpeg"/"png" for a CompressedImage; any other
    # string is written as raw 3-channel bytes under that encoding name (a bad-input case).
    color_encoding: str = "rgb8"
    # 16UC1 (mm), 32FC1 (m), or "compressedDepth" (16UC1 in a PNG after a 12-byte header).
    depth_encoding: str = "16UC1"
    row_padding: int = 0  # extra bytes at the end of each raw image row (step > width * bpp)
    bigendian: bool = False  # multi-byte raw depth written big-endian
    write_depth: bool = True
    chunk_bytes: int | None = None  # ROS 1 chunk threshold; rosbags' default when None
    ros1_compression: Literal["bz2", "lz4"] | None = None  # ROS 1 chunk compression


def _stamp(types: dict[str, Any], timestamp_ns: int, ros1: bool, frame_id: str) -> Any:
    stamp = types["builtin_interfaces/msg/Time"](
        sec=timestamp_ns // 1_000_000_000, nanosec=timestamp_ns % 1_000_000_000
    )
    header_type = types["std_msgs/msg/Header"]
    if ros1:
        return header_type(seq=0, stamp=stamp, frame_id=frame_id)
    return header_type(stamp=stamp, frame_id=frame_id)


def raw_image_message(
    types: dict[str, Any],
    header: Any,
    pixels: np.ndarray,
    encoding: str,
    padding: int = 0,
    bigendian: bool = False,
    fill: int = 0,
) -> Any:
    """A sensor_msgs/Image of `pixels` (HxWxC) under `encoding`, each row followed by `padding`
    bytes of value `fill` (a reader must skip them: step is the padded row's length)."""
    height, width = pixels.shape[:2]
    if pixels.dtype.itemsize > 1:
        pixels = pixels.astype(pixels.dtype.newbyteorder(">" if bigendian else "<"))
    rows = np.ascontiguousarray(pixels).reshape(height, -1).view(np.uint8).reshape(height, -1)
    if padding:
        rows = np.concatenate([rows, np.full((height, padding), fill, dtype=np.uint8)], axis=1)
    return types["sensor_msgs/msg/Image"](
        header=header,
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=int(bigendian),
        step=rows.shape[1],
        data=rows.reshape(-1),
    )


def _color_message(types: dict[str, Any], header: Any, rgb: np.ndarray, layout: BagLayout) -> Any:
    encoding = layout.color_encoding
    if encoding in ("jpeg", "png"):
        buffer = io.BytesIO()
        PILImage.fromarray(rgb).save(buffer, format=encoding.upper(), quality=95)
        return types["sensor_msgs/msg/CompressedImage"](
            header=header,
            format=f"rgb8; {encoding} compressed rgb8",
            data=np.frombuffer(buffer.getvalue(), dtype=np.uint8),
        )
    if encoding in ("bgr8", "bgra8"):
        pixels = rgb[:, :, ::-1]
    elif encoding == "mono8":
        pixels = rgb.mean(axis=2, keepdims=True).astype(np.uint8)
    else:
        pixels = rgb
    if encoding in ("rgba8", "bgra8"):
        alpha = np.full(rgb.shape[:2] + (1,), 255, dtype=np.uint8)
        pixels = np.concatenate([pixels, alpha], axis=2)
    return raw_image_message(types, header, pixels, encoding, layout.row_padding)


def _depth_message(
    types: dict[str, Any], header: Any, depth_mm: np.ndarray, layout: BagLayout
) -> Any:
    if layout.depth_encoding == "compressedDepth":
        buffer = io.BytesIO()
        PILImage.fromarray(depth_mm.astype(np.uint16)).save(buffer, format="PNG")
        data = struct.pack("<iff", 0, 0.0, 0.0) + buffer.getvalue()
        return types["sensor_msgs/msg/CompressedImage"](
            header=header,
            format="16UC1; compressedDepth png",
            data=np.frombuffer(data, dtype=np.uint8),
        )
    pixels: np.ndarray
    if layout.depth_encoding == "32FC1":
        pixels = (depth_mm.astype(np.float32) / 1000.0)[:, :, None]
    else:
        pixels = depth_mm.astype(np.uint16)[:, :, None]
    return raw_image_message(
        types, header, pixels, layout.depth_encoding, layout.row_padding, layout.bigendian
    )


def _camera_info(
    types: dict[str, Any],
    header: Any,
    width: int,
    height: int,
    intrinsics: tuple[float, float, float, float],
    ros1: bool,
) -> Any:
    fx, fy, cx, cy = intrinsics
    matrices = {
        "d": np.zeros(5, dtype=np.float64),
        "k": np.array([fx, 0, cx, 0, fy, cy, 0, 0, 1], dtype=np.float64),
        "r": np.eye(3, dtype=np.float64).reshape(-1),
        "p": np.array([fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0], dtype=np.float64),
    }
    if ros1:
        matrices = {name.upper(): value for name, value in matrices.items()}
    return types["sensor_msgs/msg/CameraInfo"](
        header=header,
        height=height,
        width=width,
        distortion_model="plumb_bob",
        binning_x=0,
        binning_y=0,
        roi=types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
        **matrices,
    )


def write_bag(
    path: str | Path,
    frames: Iterable[BagFrame],
    storage: Storage = "ros1",
    layout: BagLayout = BagLayout(),
    intrinsics: tuple[float, float, float, float] | None = (615.0, 615.0, 320.0, 240.0),
) -> Path:
    """Write `frames` (in time order) to a new bag at `path`; returns the path.

    ROS 1 writes one .bag file; sqlite3 and mcap write a ROS 2 bag directory. Camera info is
    written once, with the first frame, when `intrinsics` and `layout.info_topic` are given.
    """
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if storage == "sqlite3" and any(char in str(path.resolve()) for char in "#?%"):
        # rosbags' sqlite3 writer opens a file: URI, which '#' would cut short: write under a
        # plain name beside the target, then rename the folder (the .db3 keeps the plain name).
        if path.exists():
            raise FileExistsError(f"{path} exists already, not overwriting")
        plain = Path(tempfile.mkdtemp(prefix=".bag-", dir=path.parent)) / "bag"
        write_bag(plain, frames, storage, layout, intrinsics)
        plain.rename(path)
        plain.parent.rmdir()
        return path
    ros1 = storage == "ros1"
    typestore = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = typestore.types
    color_type = (
        "sensor_msgs/msg/CompressedImage"
        if layout.color_encoding in ("jpeg", "png")
        else "sensor_msgs/msg/Image"
    )
    depth_type = (
        "sensor_msgs/msg/CompressedImage"
        if layout.depth_encoding == "compressedDepth"
        else "sensor_msgs/msg/Image"
    )
    if ros1:
        writer: Any = Writer1(path)
        if layout.chunk_bytes is not None:
            writer.chunk_threshold = layout.chunk_bytes
        if layout.ros1_compression is not None:
            writer.set_compression(Writer1.CompressionFormat[layout.ros1_compression.upper()])
        serialize = typestore.serialize_ros1
    else:
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
        serialize = typestore.serialize_cdr
    with writer:
        color_connection = writer.add_connection(
            layout.color_topic, color_type, typestore=typestore
        )
        depth_connection = (
            writer.add_connection(layout.depth_topic, depth_type, typestore=typestore)
            if layout.write_depth
            else None
        )
        info_connection = None
        if intrinsics is not None and layout.info_topic is not None:
            info_connection = writer.add_connection(
                layout.info_topic, "sensor_msgs/msg/CameraInfo", typestore=typestore
            )
        for number, frame in enumerate(frames):
            timestamp = frame.timestamp_ns
            color = _color_message(
                types, _stamp(types, timestamp, ros1, "camera_color"), frame.rgb, layout
            )
            writer.write(color_connection, timestamp, serialize(color, color.__msgtype__))
            if depth_connection is not None:
                depth = _depth_message(
                    types, _stamp(types, timestamp, ros1, "camera_depth"), frame.depth_mm, layout
                )
                writer.write(depth_connection, timestamp, serialize(depth, depth.__msgtype__))
            if number == 0 and info_connection is not None and intrinsics is not None:
                height, width = frame.depth_mm.shape
                info = _camera_info(
                    types,
                    _stamp(types, timestamp, ros1, "camera_depth"),
                    width,
                    height,
                    intrinsics,
                    ros1,
                )
                writer.write(info_connection, timestamp, serialize(info, info.__msgtype__))
    return path


def synthetic_frames(
    count: int,
    height: int = 480,
    width: int = 640,
    seed: int = 0,
    start_ns: int = 1_600_000_000_000_000_000,
    period_ns: int = 33_333_333,
) -> Iterable[BagFrame]:
    """`count` frames of a table top whose object moves: a scene that changes between frames.

    Depth is a tilted plane 0.6-0.9 m with a box closer to the camera and an invalid (0) strip
    at the left edge, as a RealSense returns; colour is a gradient with the box in red.
    """
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:height, 0:width]
    plane_mm = (600 + 300 * rows / max(height - 1, 1)).astype(np.uint16)
    base_rgb = np.stack(
        [
            cols * 255 // max(width - 1, 1),
            rows * 255 // max(height - 1, 1),
            np.full_like(rows, 128),
        ],
        axis=2,
    ).astype(np.uint8)
    box = max(height // 6, 1)
    for number in range(count):
        top = int(rng.integers(0, max(height - box, 1)))
        left = int(rng.integers(0, max(width - box, 1)))
        depth = plane_mm.copy()
        depth[top : top + box, left : left + box] -= 150
        depth[:, : max(width // 20, 1)] = 0
        rgb = base_rgb.copy()
        rgb[top : top + box, left : left + box] = (200, 30, 30)
        yield BagFrame(start_ns + number * period_ns, rgb, depth)
