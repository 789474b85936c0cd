from __future__ import annotations

import io
import struct
from typing import Any

import numpy as np
import pytest
from PIL import Image as PILImage
from rosbags.typesys import Stores, get_typestore

from inon.ingest.bagwriter import raw_image_message
from inon.ingest.errors import IngestError
from inon.ingest.images import decode_color, decode_depth, decode_intrinsics

TYPES = get_typestore(Stores.ROS2_HUMBLE).types
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"


def header() -> Any:
    return TYPES["std_msgs/msg/Header"](
        stamp=TYPES["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="camera"
    )


def raw_image(pixels: np.ndarray, encoding: str, padding: int = 0, bigendian: bool = False) -> Any:
    # Padding bytes that are not zero: a decoder that read them as pixels would show it.
    return raw_image_message(TYPES, header(), pixels, encoding, padding, bigendian, fill=77)


RGB = np.random.default_rng(1).integers(0, 256, size=(5, 7, 3), dtype=np.uint8)


@pytest.mark.parametrize("padding", [0, 3])
def test_raw_color_encodings_decode_to_rgb(padding: int) -> None:
    alpha = np.full((5, 7, 1), 9, dtype=np.uint8)
    cases = {
        "rgb8": RGB,
        "bgr8": RGB[:, :, ::-1],
        "rgba8": np.concatenate([RGB, alpha], axis=2),
        "bgra8": np.concatenate([RGB[:, :, ::-1], alpha], axis=2),
    }
    for encoding, pixels in cases.items():
        decoded = decode_color(raw_image(pixels, encoding, padding), IMAGE)
        np.testing.assert_array_equal(decoded, RGB, err_msg=encoding)
    mono = decode_color(raw_image(RGB[:, :, :1], "mono8", padding), IMAGE)
    np.testing.assert_array_equal(mono, np.repeat(RGB[:, :, :1], 3, axis=2))


@pytest.mark.parametrize(("bigendian", "padding"), [(False, 0), (True, 2), (False, 5)])
def test_raw_depth_in_millimetres_and_metres(bigendian: bool, padding: int) -> None:
    millimetres = np.array([[0, 500, 1234], [65535, 1, 800]], dtype=np.uint16)
    metres = decode_depth(raw_image(millimetres[:, :, None], "16UC1", padding, bigendian), IMAGE)
    assert metres.dtype == np.float32 and np.isnan(metres[0, 0])
    np.testing.assert_allclose(
        metres[~np.isnan(metres)], millimetres[millimetres > 0] / 1000.0, rtol=1e-6
    )
    floats = np.array([[0.0, np.nan, 0.75], [1.5, -1.0, 2.0]], dtype=np.float32)
    decoded = decode_depth(raw_image(floats[:, :, None], "32FC1", padding, bigendian), IMAGE)
    np.testing.assert_array_equal(np.isnan(decoded), [[True, True, False], [False, True, False]])
    assert decoded[0, 2] == np.float32(0.75) and decoded[1, 2] == np.float32(2.0)


@pytest.mark.parametrize("image_format", ["png", "jpeg"])
def test_compressed_color(image_format: str) -> None:
    smooth = np.repeat(np.linspace(0, 255, 16, dtype=np.uint8)[None, :, None], 8, axis=0)
    smooth = np.repeat(smooth, 3, axis=2)
    buffer = io.BytesIO()
    PILImage.fromarray(smooth).save(buffer, format=image_format.upper(), quality=95)
    message = TYPES[COMPRESSED](
        header=header(), format=image_format, data=np.frombuffer(buffer.getvalue(), dtype=np.uint8)
    )
    decoded = decode_color(message, COMPRESSED)
    assert decoded.shape == (8, 16, 3)
    tolerance = 0 if image_format == "png" else 8
    assert np.abs(decoded.astype(int) - smooth.astype(int)).max() <= tolerance


def compressed_depth(
    values: np.ndarray, fmt: str, quant_a: float = 0.0, quant_b: float = 0.0
) -> Any:
    buffer = io.BytesIO()
    PILImage.fromarray(values).save(buffer, format="PNG")
    data = struct.pack("<iff", 0, quant_a, quant_b) + buffer.getvalue()
    return TYPES[COMPRESSED](header=header(), format=fmt, data=np.frombuffer(data, dtype=np.uint8))


def test_compressed_depth_16uc1_and_inverse_depth_32fc1() -> None:
    millimetres = np.array([[0, 600], [750, 2000]], dtype=np.uint16)
    metres = decode_depth(compressed_depth(millimetres, "16UC1; compressedDepth png"), COMPRESSED)
    np.testing.assert_allclose(metres, [[np.nan, 0.6], [0.75, 2.0]], rtol=1e-6)
    # compressed_depth_image_transport quantises 32FC1 as a / depth + b in 16 bits.
    quant_a, quant_b = 100.0, -9.0  # depth_max 10 m: b = 1 - a / depth_max
    true_depth = np.array([[1.0, 2.0], [0.5, 4.0]])
    quantised = np.rint(quant_a / true_depth + quant_b).astype(np.uint16)
    quantised[0, 0] = 0
    decoded = decode_depth(
        compressed_depth(quantised, "32FC1; compressedDepth", quant_a, quant_b), COMPRESSED
    )
    assert np.isnan(decoded[0, 0])
    np.testing.assert_allclose(decoded[~np.isnan(decoded)], true_depth.ravel()[1:], rtol=1e-2)


@pytest.mark.parametrize(
    ("message", "decoder", "message_type", "reason"),
    [
        (raw_image(RGB, "yuv422"), decode_color, IMAGE, "unknown colour encoding 'yuv422'"),
        (raw_image(RGB[:, :, :1], "8UC1"), decode_depth, IMAGE, "unknown depth encoding"),
        (raw_image(RGB, "rgb8"), decode_color, IMAGE, None),
    ],
)
def test_unknown_encodings_are_refused(
    message: Any, decoder: Any, message_type: str, reason: str | None
) -> None:
    if reason is None:
        message.data = message.data[:-30]  # truncated pixel data
        reason = "image data has"
    with pytest.raises(IngestError, match=reason):
        decoder(message, message_type)


def test_intrinsics_are_scaled_to_the_frame() -> None:
    info = TYPES["sensor_msgs/msg/CameraInfo"](
        header=header(),
        height=960,
        width=1280,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.array([900.0, 0, 639.5, 0, 901.0, 479.5, 0, 0, 1]),
        r=np.eye(3).ravel(),
        p=np.zeros(12),
        binning_x=0,
        binning_y=0,
        roi=TYPES["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )
    assert decode_intrinsics(info, 1280, 960) == (900.0, 901.0, 639.5, 479.5)
    fx, fy, cx, cy = decode_intrinsics(info, 640, 480)
    assert (fx, fy, cx, cy) == pytest.approx((450.0, 450.5, 319.5, 239.5))
