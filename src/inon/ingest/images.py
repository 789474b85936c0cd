"""Decode ROS image messages (sensor_msgs/Image, sensor_msgs/CompressedImage, CameraInfo).

Messages are the objects rosbags deserialises; only their fields are read, so ROS 1 and ROS 2
messages decode alike. Colour comes out as HxWx3 uint8 RGB; depth as HxW float32 metres with
NaN where the sensor had no return (0 in 16UC1, 0 or NaN in 32FC1), millimetres turned into
metres by `inon.ingest.units.metres_from_millimetres`, as every other path does.
"""

from __future__ import annotations

import io
import struct
from typing import Any

import numpy as np
from PIL import Image as PILImage

from inon.ingest.errors import IngestError
from inon.ingest.units import metres_from_millimetres

# encoding -> (channels, numpy dtype of one channel)
_COLOR_ENCODINGS: dict[str, tuple[int, str]] = {
    "rgb8": (3, "u1"),
    "bgr8": (3, "u1"),
    "rgba8": (4, "u1"),
    "bgra8": (4, "u1"),
    "mono8": (1, "u1"),
    "8UC3": (3, "u1"),
    "8UC1": (1, "u1"),
}
_DEPTH_ENCODINGS: dict[str, tuple[int, str]] = {
    "16UC1": (1, "u2"),
    "mono16": (1, "u2"),
    "32FC1": (1, "f4"),
}


def _raw_pixels(message: Any, channels: int, dtype: str) -> np.ndarray:
    """The pixels of a sensor_msgs/Image as an HxWxC array, honouring `step` and endianness."""
    height, width, step = int(message.height), int(message.width), int(message.step)
    item = np.dtype(dtype).newbyteorder(">" if message.is_bigendian else "<")
    row_bytes = width * channels * item.itemsize
    data = np.frombuffer(
        bytes(message.data) if not isinstance(message.data, np.ndarray) else message.data,
        dtype=np.uint8,
    )
    if height <= 0 or width <= 0:
        raise IngestError(f"image has size {width}x{height}")
    if step < row_bytes:
        raise IngestError(f"image step {step} is less than width x pixel size = {row_bytes}")
    if data.size < step * (height - 1) + row_bytes:
        raise IngestError(
            f"image data has {data.size} bytes, {width}x{height} with step {step} "
            f"needs {step * (height - 1) + row_bytes}"
        )
    if data.size < step * height:  # the last row may come without its padding
        data = np.concatenate([data, np.zeros(step * height - data.size, dtype=np.uint8)])
    rows = data[: step * height].reshape(height, step)[:, :row_bytes]
    pixels = np.ascontiguousarray(rows).view(item).reshape(height, width, channels)
    return pixels.astype(item.newbyteorder("="), copy=False)


def _encoded_pixels(
    message: Any, encodings: dict[str, tuple[int, str]], what: str
) -> tuple[str, str, np.ndarray]:
    """A sensor_msgs/Image's encoding, the dtype of one channel and its HxWxC pixels; an
    encoding not in `encodings` is an error naming those a `what` (colour, depth) image has."""
    encoding = str(message.encoding)
    if encoding not in encodings:
        raise IngestError(f"unknown {what} encoding {encoding!r} (known: {', '.join(encodings)})")
    channels, dtype = encodings[encoding]
    return encoding, dtype, _raw_pixels(message, channels, dtype)


def decode_color(message: Any, msgtype: str) -> np.ndarray:
    """An HxWx3 uint8 RGB image from a sensor_msgs/Image or sensor_msgs/CompressedImage."""
    if msgtype.endswith("CompressedImage"):
        return _decode_compressed_color(message)
    encoding, _, pixels = _encoded_pixels(message, _COLOR_ENCODINGS, "colour")
    if pixels.shape[2] == 1:
        return np.repeat(pixels, 3, axis=2)
    if encoding.startswith("bgr"):
        pixels = pixels[:, :, 2::-1]
    return np.ascontiguousarray(pixels[:, :, :3])


def _decode_compressed_color(message: Any) -> np.ndarray:
    fmt = str(message.format).lower()
    if "compresseddepth" in fmt:
        raise IngestError(f"colour topic holds compressed depth (format {message.format!r})")
    try:
        with PILImage.open(io.BytesIO(bytes(message.data))) as image:
            return np.asarray(image.convert("RGB"), dtype=np.uint8).copy()
    except (OSError, ValueError, PILImage.DecompressionBombError) as error:
        raise IngestError(
            f"cannot decode compressed colour image ({message.format!r}): {error}"
        ) from error


def decode_depth(message: Any, msgtype: str) -> np.ndarray:
    """HxW float32 metres (NaN invalid) from an Image (16UC1 mm, 32FC1 m) or compressedDepth."""
    if msgtype.endswith("CompressedImage"):
        return _decode_compressed_depth(message)
    _, dtype, pixels = _encoded_pixels(message, _DEPTH_ENCODINGS, "depth")
    pixels = pixels[:, :, 0]
    if dtype == "u2":
        return metres_from_millimetres(pixels)
    return _invalid_to_nan(pixels.astype(np.float32))


def _invalid_to_nan(metres: np.ndarray) -> np.ndarray:
    metres[~(np.isfinite(metres) & (metres > 0))] = np.nan
    return metres


def _decode_compressed_depth(message: Any) -> np.ndarray:
    """compressed_depth_image_transport: a 12-byte header (int32 format, float32 quantisation
    a, b) then a PNG. 16UC1 PNGs hold millimetres; 32FC1 ones hold inverse depth quantised as
    value = a / depth + b, so depth = a / (value - b), 0 meaning no return."""
    fmt = str(message.format)
    data = bytes(message.data)
    if "compresseddepth" not in fmt.lower():
        raise IngestError(
            f"depth topic holds compressed colour (format {fmt!r}); "
            "depth must be 16UC1, 32FC1 or compressedDepth"
        )
    if len(data) < 12:
        raise IngestError(f"compressedDepth message has {len(data)} bytes, less than its header")
    _, quant_a, quant_b = struct.unpack("<iff", data[:12])
    try:
        with PILImage.open(io.BytesIO(data[12:])) as image:
            values = np.asarray(image)
    except (OSError, ValueError) as error:
        raise IngestError(f"cannot decode compressedDepth PNG: {error}") from error
    if values.ndim != 2:
        raise IngestError(f"compressedDepth PNG has shape {values.shape}, expected one channel")
    source_encoding = fmt.split(";")[0].strip()
    if source_encoding in ("16UC1", "mono16"):
        return metres_from_millimetres(values)
    if source_encoding == "32FC1":
        quantised = values.astype(np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            metres = np.where(quantised > 0, quant_a / (quantised - quant_b), np.nan)
        return _invalid_to_nan(metres.astype(np.float32))
    raise IngestError(f"unknown compressedDepth source encoding {source_encoding!r} in {fmt!r}")


def decode_intrinsics(message: Any, width: int, height: int) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) from a sensor_msgs/CameraInfo, scaled to a width x height frame.

    ROS 2 names the matrix `k`, ROS 1 `K`. When the info describes another resolution (the
    camera info of a binned or resized stream) the intrinsics are scaled to the frame.
    """
    matrix = getattr(message, "k", None)
    if matrix is None:
        matrix = getattr(message, "K", None)
    if matrix is None or len(matrix) != 9:
        raise IngestError("camera_info has no 3x3 K matrix")
    fx, cx, fy, cy = float(matrix[0]), float(matrix[2]), float(matrix[4]), float(matrix[5])
    if not (fx > 0 and fy > 0):
        raise IngestError(f"camera_info K has non-positive focal lengths fx={fx}, fy={fy}")
    info_width, info_height = int(message.width), int(message.height)
    if info_width > 0 and info_height > 0 and (info_width, info_height) != (width, height):
        scale_x, scale_y = width / info_width, height / info_height
        fx, fy = fx * scale_x, fy * scale_y
        cx, cy = (cx + 0.5) * scale_x - 0.5, (cy + 0.5) * scale_y - 0.5
    return fx, fy, cx, cy
