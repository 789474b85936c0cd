from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bagcases import expected_depth, frames, make_bag
from inon.ingest.bags import find_bags, info_topic_candidates, read_scan_pair
from inon.ingest.bagwriter import STORAGES, BagFrame, BagLayout, Storage
from inon.ingest.errors import IngestError


@pytest.mark.parametrize("storage", STORAGES)
def test_pre_and_post_are_the_first_and_last_frames(tmp_path: Path, storage: Storage) -> None:
    frame_list = frames(5, seed=3)
    bag = make_bag(tmp_path, storage=storage, frame_list=frame_list)
    pre_rgb, post_rgb, pre_depth, post_depth, intrinsics = read_scan_pair(bag)
    np.testing.assert_array_equal(pre_rgb, frame_list[0].rgb)
    np.testing.assert_array_equal(post_rgb, frame_list[-1].rgb)
    np.testing.assert_array_equal(pre_depth, expected_depth(frame_list[0]))
    np.testing.assert_array_equal(post_depth, expected_depth(frame_list[-1]))
    assert intrinsics == (30.0, 31.0, 15.5, 11.5)
    assert not np.array_equal(pre_rgb, post_rgb)


@pytest.mark.parametrize("storage", STORAGES)
def test_frames_nearest_given_times(tmp_path: Path, storage: Storage) -> None:
    frame_list = frames(6, seed=4)  # 0.1 s apart
    bag = make_bag(tmp_path, storage=storage, frame_list=frame_list)
    pre_rgb, post_rgb, pre_depth, _, _ = read_scan_pair(bag, pre_time=0.12, post_time=0.38)
    np.testing.assert_array_equal(pre_rgb, frame_list[1].rgb)
    np.testing.assert_array_equal(post_rgb, frame_list[4].rgb)
    np.testing.assert_array_equal(pre_depth, expected_depth(frame_list[1]))
    with pytest.raises(IngestError, match="outside the bag"):
        read_scan_pair(bag, post_time=9.0)
    with pytest.raises(IngestError, match="same frame"):
        read_scan_pair(bag, pre_time=0.2, post_time=0.21)


def test_ros1_reads_only_the_chunks_holding_the_needed_messages(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from inon.ingest.ros1index import ChunkInfo, IndexEntry, Ros1Bag

    # A small chunk threshold: every message gets a chunk of its own (200 frames, 400 chunks).
    frame_list = frames(200, seed=5, height=8, width=8)
    bag = make_bag(tmp_path, frame_list=frame_list, layout=BagLayout(chunk_bytes=64))
    indexed: list[int] = []
    decompressed: list[int] = []
    original_entries, original_read = Ros1Bag._entries, Ros1Bag.read

    def counting_entries(self: Ros1Bag, chunk: ChunkInfo) -> dict[int, list[IndexEntry]]:
        indexed.append(chunk.position)
        return original_entries(self, chunk)

    def counting_read(self: Ros1Bag, entry: IndexEntry) -> tuple[int, bytes]:
        decompressed.append(entry.chunk_position)
        return original_read(self, entry)

    monkeypatch.setattr(Ros1Bag, "_entries", counting_entries)
    monkeypatch.setattr(Ros1Bag, "read", counting_read)
    pre_rgb, post_rgb, *_ = read_scan_pair(bag)
    np.testing.assert_array_equal(pre_rgb, frame_list[0].rgb)
    np.testing.assert_array_equal(post_rgb, frame_list[-1].rgb)
    with Ros1Bag.open(bag) as opened:
        assert len(opened.chunks) >= 400
    # First and last of two topics and the camera info: a handful of the 400 chunks.
    assert len(set(indexed)) <= 8 and len(decompressed) == 5, (indexed, decompressed)
    pre_rgb, post_rgb, *_ = read_scan_pair(bag, pre_time=5.0, post_time=12.34)
    np.testing.assert_array_equal(pre_rgb, frame_list[50].rgb)
    np.testing.assert_array_equal(post_rgb, frame_list[123].rgb)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_reads_only_messages_near_the_ends(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, storage: Storage
) -> None:
    from rosbags.interfaces import Connection
    from rosbags.rosbag2 import Reader

    bag = make_bag(tmp_path, storage=storage, frame_list=frames(200, seed=5, height=8, width=8))
    yielded = 0
    original = Reader.messages

    def counting(
        self: Reader,
        connections: Collection[Connection],
        start: int | None = None,
        stop: int | None = None,
    ) -> Iterator[tuple[Connection, int, bytes]]:
        nonlocal yielded
        for message in original(self, connections, start, stop):
            yielded += 1
            yield message

    monkeypatch.setattr(Reader, "messages", counting)
    read_scan_pair(bag)
    # First and last of two topics plus camera info, with a little slack for the end window,
    # out of 401 messages.
    assert 5 <= yielded <= 10, yielded


@pytest.mark.parametrize(
    "layout",
    [
        BagLayout(color_encoding="bgr8", depth_encoding="32FC1", ros1_compression="bz2"),
        BagLayout(color_encoding="rgba8", row_padding=4, bigendian=True, ros1_compression="lz4"),
        BagLayout(color_encoding="bgra8", depth_encoding="compressedDepth"),
        BagLayout(
            color_encoding="png",
            color_topic="/camera/color/image_raw/compressed",
            depth_topic="/camera/depth/image_rect_raw/compressedDepth",
        ),
    ],
    ids=["bgr8-32FC1-bz2", "rgba8-padded-bigendian-lz4", "bgra8-compressedDepth", "png"],
)
def test_encodings_round_trip_through_a_bag(tmp_path: Path, layout: BagLayout) -> None:
    frame_list = frames(3, seed=6)
    bag = make_bag(tmp_path, frame_list=frame_list, layout=layout)
    pre_rgb, post_rgb, pre_depth, post_depth, intrinsics = read_scan_pair(
        bag, color_topic=layout.color_topic, depth_topic=layout.depth_topic
    )
    np.testing.assert_array_equal(pre_rgb, frame_list[0].rgb)
    np.testing.assert_array_equal(post_rgb, frame_list[-1].rgb)
    np.testing.assert_allclose(post_depth, expected_depth(frame_list[-1]), rtol=1e-6)
    assert intrinsics is not None  # /camera/depth/camera_info is found beside either topic


def test_without_camera_info_intrinsics_are_none(tmp_path: Path) -> None:
    bag = make_bag(tmp_path, intrinsics=None)
    assert read_scan_pair(bag)[4] is None
    with pytest.raises(IngestError, match="no camera info topic '/cam/info'"):
        read_scan_pair(bag, info_topic="/cam/info")


def _different_sizes() -> list[BagFrame]:
    small = frames(2, height=12, width=16)
    return [replace(frame, depth_mm=small[i].depth_mm) for i, frame in enumerate(frames(2))]


def _zero_depth() -> list[BagFrame]:
    return [replace(frame, depth_mm=np.zeros_like(frame.depth_mm)) for frame in frames(3)]


@pytest.mark.parametrize(
    ("case", "reason"),
    [
        ("missing_topic", "bag has no topic '/camera/depth/image_rect_raw'; it has: "),
        ("single_frame", "holds a single frame"),
        ("different_sizes", "frames differ in size"),
        ("unknown_encoding", "unknown colour encoding 'yuv422'"),
        ("zero_depth", "no valid pixel"),
        ("truncated", "is past the end of the"),
        ("garbage", "impossible header size"),
        ("not_a_bag", "bad magic line"),
        ("unindexed", "bag is not indexed"),
        ("empty", "unreadable bag"),
        ("absent", "no such bag"),
    ],
)
def test_bad_bags_are_reported_with_the_file_and_reason(
    tmp_path: Path, case: str, reason: str
) -> None:
    if case == "missing_topic":
        bag = make_bag(tmp_path, layout=BagLayout(write_depth=False))
    elif case == "single_frame":
        bag = make_bag(tmp_path, frame_list=frames(1))
    elif case == "different_sizes":
        bag = make_bag(tmp_path, frame_list=_different_sizes())
    elif case == "unknown_encoding":
        bag = make_bag(tmp_path, layout=BagLayout(color_encoding="yuv422"))
    elif case == "zero_depth":
        bag = make_bag(tmp_path, frame_list=_zero_depth())
    elif case == "truncated":
        bag = make_bag(tmp_path)
        bag.write_bytes(bag.read_bytes()[: bag.stat().st_size * 2 // 3])
    elif case == "garbage":
        bag = tmp_path / "x#y#1.bag"
        bag.write_bytes(b"#ROSBAG V2.0\n" + np.random.default_rng(0).bytes(5000))
    elif case == "not_a_bag":
        bag = tmp_path / "x#y#1.bag"
        bag.write_bytes(b"P3\n" * 100)
    elif case == "unindexed":  # a recording cut off before rosbag wrote its index
        bag = make_bag(tmp_path)
        data = bytearray(bag.read_bytes())
        index_field = data.index(b"index_pos=") + len(b"index_pos=")
        data[index_field : index_field + 8] = bytes(8)
        bag.write_bytes(bytes(data))
    elif case == "empty":
        bag = tmp_path / "x#y#1.mcap"
        bag.write_bytes(b"")
    else:
        bag = tmp_path / "nothing.bag"
    with pytest.raises(IngestError) as error:
        read_scan_pair(bag)
    assert reason in error.value.reason
    assert error.value.path == bag


def test_damaged_ros2_storage_files_are_reported(tmp_path: Path) -> None:
    ros2: tuple[Storage, ...] = ("sqlite3", "mcap")
    for storage in ros2:
        bag = make_bag(tmp_path, name=f"a#b#{storage}", storage=storage)
        storage_file = next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))
        storage_file.write_bytes(storage_file.read_bytes()[:3000])
        with pytest.raises(IngestError, match="unreadable bag") as error:
            read_scan_pair(bag)
        assert error.value.path == bag


def test_find_bags_expands_folders_and_keeps_ros2_folders_whole(tmp_path: Path) -> None:
    ros1 = make_bag(tmp_path / "a", name="x#y#1")
    ros2 = make_bag(tmp_path / "a" / "deeper", name="x#y#2", storage="mcap")
    (tmp_path / "a" / "notes.txt").write_text("not a bag")
    assert find_bags([tmp_path / "a"]) == [ros2, ros1]  # sorted by name, "deeper" first
    assert find_bags([ros2]) == [ros2]


def test_camera_info_is_looked_for_beside_depth_then_color() -> None:
    assert info_topic_candidates(
        "/camera/color/image_raw/compressed", "/camera/depth/image_rect_raw/compressedDepth"
    ) == ["/camera/depth/camera_info", "/camera/color/camera_info"]


def _image(
    store: Any, time: Any, frame_id: str, encoding: str, step: int, data: np.ndarray, **more: int
) -> Any:
    """A 32x24 ROS 1 Image message of `store`'s own Header and Image types."""
    header = store.types["std_msgs/msg/Header"](seq=0, stamp=time, frame_id=frame_id)
    return store.types["sensor_msgs/msg/Image"](
        header=header,
        height=24,
        width=32,
        encoding=encoding,
        is_bigendian=0,
        step=step,
        data=data,
        **more,
    )


def test_a_bag_that_redefines_a_message_type_is_read_with_its_own_definition(
    tmp_path: Path,
) -> None:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    custom = get_typestore(Stores.EMPTY)
    custom.register(
        get_types_from_msg("uint32 seq\ntime stamp\nstring frame_id", "std_msgs/msg/Header")
    )
    # A locally built Image with one more field: its md5 differs from the stock type's.
    custom.register(
        get_types_from_msg(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
            "uint8 is_bigendian\nuint32 step\nuint8[] data\nuint8 exposure",
            "sensor_msgs/msg/Image",
        )
    )
    stock = get_typestore(Stores.ROS1_NOETIC)
    frame_list = frames(2, seed=9)
    bag = tmp_path / "065-a_cups#024_bowl#1.bag"
    with Writer(bag) as writer:
        color = writer.add_connection(
            "/camera/color/image_raw", "sensor_msgs/msg/Image", typestore=custom
        )
        depth = writer.add_connection(
            "/camera/depth/image_rect_raw", "sensor_msgs/msg/Image", typestore=stock
        )
        for frame in frame_list:
            time = custom.types["builtin_interfaces/msg/Time"](
                sec=1, nanosec=frame.timestamp_ns % 10**9
            )
            data = frame.rgb.reshape(-1)
            image = _image(custom, time, "c", "rgb8", 96, data, exposure=7)
            writer.write(color, frame.timestamp_ns, custom.serialize_ros1(image, image.__msgtype__))
            data = frame.depth_mm.reshape(-1).view(np.uint8)
            depth_image = _image(stock, time, "d", "16UC1", 64, data)
            writer.write(
                depth,
                frame.timestamp_ns,
                stock.serialize_ros1(depth_image, depth_image.__msgtype__),
            )
    pre_rgb, post_rgb, _, post_depth, _ = read_scan_pair(bag)
    np.testing.assert_array_equal(pre_rgb, frame_list[0].rgb)
    np.testing.assert_array_equal(post_rgb, frame_list[1].rgb)
    np.testing.assert_array_equal(post_depth, expected_depth(frame_list[1]))
