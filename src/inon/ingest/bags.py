"""Read the pre- and post-manipulation RGB-D scans of a drop trial from a ROS bag.

ROS 1 `.bag` files and ROS 2 bags (a directory with metadata.yaml, or a bare `.db3` / `.mcap`
file) are supported. Only the few messages needed are read, never the whole bag:
- ROS 1: `inon.ingest.ros1index` reads the index at the end of the bag in one read, then only
  the chunks that hold the first / last / nearest message of each topic;
- ROS 2 (rosbags' rosbag2 Reader): the first frame is the first message the reader yields
  (sqlite3: the timestamp index; mcap: the chunk index), and the last frame (or the frame
  nearest a given time) is found by asking for the messages in a short window before the end
  of the bag (or around the time), widened fourfold until one is found; the window starts at
  twice the topic's mean message spacing, so it holds one or two frames.
So the time per bag stays nearly flat as bags grow (benchmarks/bench_ingest.py measures it).
"""

from __future__ import annotations

import contextlib
import functools
import re
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from inon.errors import short_reason
from inon.ingest.errors import IngestError
from inon.ingest.images import decode_color, decode_depth, decode_intrinsics
from inon.ingest.ros1index import IndexEntry, Ros1Bag
from inon.ingest.topics import DEFAULT_COLOR_TOPIC, DEFAULT_DEPTH_TOPIC

ROS2_SUFFIXES = (".db3", ".mcap")
_IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
_CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
_NS_PER_S = 1_000_000_000

ScanPair = tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[float, float, float, float] | None
]


@dataclass(frozen=True)
class Frame:
    """One message picked from a bag: its log time (ns) and its deserialised content."""

    timestamp: int
    message: Any
    msgtype: str


def is_bag_path(path: Path) -> bool:
    """A ROS 1 bag file, a ROS 2 storage file or a ROS 2 bag directory."""
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix in (".bag", *ROS2_SUFFIXES)


def find_bags(paths: list[Path]) -> list[Path]:
    """Expand folders into the bags below them (a ROS 2 bag folder counts as one bag)."""
    found: list[Path] = []
    for path in paths:
        if path.is_dir() and not (path / "metadata.yaml").is_file():
            found.extend(_bags_below(path))
        else:
            found.append(path)
    return found


def _bags_below(folder: Path) -> Iterator[Path]:
    for child in sorted(folder.iterdir()):
        if child.is_dir():
            if (child / "metadata.yaml").is_file():
                yield child
            else:
                yield from _bags_below(child)
        elif child.suffix in (".bag", *ROS2_SUFFIXES):
            yield child


def info_topic_candidates(color_topic: str, depth_topic: str) -> list[str]:
    """Where camera_info is usually published: beside the depth image, then beside colour.

    Depth's own intrinsics come first: they are the ones that turn depth pixels into points.
    """
    candidates = []
    for topic in (depth_topic, color_topic):
        base = topic.rstrip("/")
        for suffix in ("/compressedDepth", "/compressed"):
            base = base.removesuffix(suffix)
        parent = base.rsplit("/", 1)[0]
        candidates.append(f"{parent}/camera_info")
    return list(dict.fromkeys(candidates))


# rosbags opens sqlite3 files through a "file:PATH?immutable=1" URI, in which these characters
# end or escape the path; robot bags are named OBJA#OBJB#TRIAL, so such paths are the rule.
_URI_SPECIAL = ("#", "?", "%")
_COMPRESSION = re.compile(r"^\s*compression_format:\s*['\"]?([A-Za-z0-9]+)", re.MULTILINE)


@contextlib.contextmanager
def readable_path(path: Path) -> Iterator[Path]:
    """`path`, or for a sqlite3 bag whose path has '#', '?' or '%', a link to its .db3 file
    under a plain name (the storage file is read directly; its tables carry the types)."""
    if not any(char in str(path.resolve()) for char in _URI_SPECIAL):
        yield path
        return
    if path.is_dir():
        storage_files = sorted(path.glob("*.db3"))
        metadata = (path / "metadata.yaml").read_text(encoding="utf-8", errors="replace")
        if storage_files and _COMPRESSION.search(metadata):
            raise IngestError(
                "a compressed sqlite3 bag under a path holding '#', '?' or '%' "
                "cannot be read by rosbags; rename it"
            )
    else:
        storage_files = [path] if path.suffix == ".db3" else []
    if not storage_files:
        yield path
        return
    if len(storage_files) > 1:
        raise IngestError(
            "a sqlite3 bag split in several files under a path holding '#', "
            "'?' or '%' cannot be read by rosbags; rename it"
        )
    with tempfile.TemporaryDirectory(prefix="inon-bag-") as folder:
        link = Path(folder) / "bag.db3"
        link.symlink_to(storage_files[0].resolve())
        yield link


@functools.lru_cache(maxsize=2)
def _standard_typestore(ros1: bool) -> Any:
    """The stock message types, built once per process: their compiled deserialisers are
    cached inside, which makes the per-bag cost a fraction of a fresh AnyReader's."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


@functools.lru_cache(maxsize=64)
def _standard_digest(ros1: bool, msgtype: str) -> str | None:
    store = _standard_typestore(ros1)
    if msgtype not in store.types:
        return None
    return store.generate_msgdef(msgtype)[1] if ros1 else store.hash_rihs01(msgtype)


def _typestore_of(topic: str, msgtype: str, definition: Any) -> Any:
    """A typestore holding the message definitions a bag's connection carries.

    `definition` is rosbags' MessageDefinition (ROS 2) or the ROS 1 message_definition text.
    """
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    if isinstance(definition, str):
        kind, data = (MessageDefinitionFormat.MSG if definition else None), definition
    else:
        kind, data = definition.format, definition.data
    if kind == MessageDefinitionFormat.MSG:
        types = get_types_from_msg(data, msgtype)
    elif kind == MessageDefinitionFormat.IDL:
        separator = "=" * 80 + "\n"
        types = {}
        if data.startswith(f"{separator}IDL: "):
            for part in data.split(separator)[1:]:
                types.update(get_types_from_idl(part.split("\n", 1)[1]))
        else:
            types.update(get_types_from_idl(data))
    else:
        raise IngestError(
            f"topic {topic!r}: its {msgtype} is not the standard one and the bag carries no "
            "definition of it"
        )
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    return store


class _Bag:
    """An open bag and the message-picking queries it answers (see the module docstring).

    Messages are deserialised with the stock ROS 1 / ROS 2 types when the bag's definition of
    the type has the same digest (or gives none); a bag that defines a type its own way is
    deserialised with the definition its connection carries (one typestore per connection:
    two topics may define one type name differently).
    """

    ros1: bool

    def __init__(self, path: Path) -> None:
        if not path.exists():
            raise IngestError("no such bag", path)
        self.path = path
        self._own_types: dict[int, Any] = {}  # connection id -> typestore of its own types
        self.reader: Any = None  # the storage's open reader, from `__enter__` on

    # Provided by each storage: opening its reader (`__enter__`), the connections' digests,
    # and the first / last / nearest message of a set of connections.
    def __enter__(self) -> _Bag:
        raise NotImplementedError

    def digest(self, connection: Any) -> str:
        raise NotImplementedError

    def first(self, connections: list[Any]) -> Frame:
        raise NotImplementedError

    def last(self, connections: list[Any]) -> Frame:
        raise NotImplementedError

    def nearest_to(self, connections: list[Any], timestamp: int) -> Frame:
        raise NotImplementedError

    # Shared: both storages' readers (`Ros1Bag`, rosbag2's `Reader`) have these.
    def __exit__(self, *_: object) -> None:
        self.reader.close()

    def all_connections(self) -> list[Any]:
        return list(self.reader.connections)

    def definition(self, connection: Any) -> Any:
        return connection.msgdef

    @property
    def start_time(self) -> int:
        return self.reader.start_time

    @property
    def end_time(self) -> int:
        return self.reader.end_time

    def nearest(self, connections: list[Any], seconds_from_start: float) -> Frame:
        """The message nearest `seconds_from_start` after the bag's first message."""
        start_time, end_time = self.start_time, self.end_time
        target = start_time + round(seconds_from_start * _NS_PER_S)
        if not start_time <= target <= end_time:
            length = (end_time - start_time) / _NS_PER_S
            raise IngestError(
                f"time {seconds_from_start:g} s is outside the bag (0 to {length:.3f} s)"
            )
        return self.nearest_to(connections, target)

    def deserialize(self, raw: bytes, connection: Any) -> Any:
        standard = _standard_digest(self.ros1, connection.msgtype)
        digest = self.digest(connection)
        if standard is not None and (not digest or digest == standard):
            store = _standard_typestore(self.ros1)
        else:
            if connection.id not in self._own_types:
                self._own_types[connection.id] = _typestore_of(
                    connection.topic, connection.msgtype, self.definition(connection)
                )
            store = self._own_types[connection.id]
        if self.ros1:
            return store.deserialize_ros1(raw, connection.msgtype)
        return store.deserialize_cdr(raw, connection.msgtype)

    def frame(self, connection: Any, timestamp: int, raw: bytes) -> Frame:
        return Frame(timestamp, self.deserialize(raw, connection), connection.msgtype)

    def topics(self) -> dict[str, str]:
        return {c.topic: c.msgtype for c in self.all_connections()}

    def connections(self, topic: str, wanted_types: tuple[str, ...]) -> list[Any]:
        connections = [c for c in self.all_connections() if c.topic == topic]
        if not connections:
            available = ", ".join(f"{t} ({m})" for t, m in sorted(self.topics().items()))
            raise IngestError(f"bag has no topic {topic!r}; it has: {available or 'no topics'}")
        wrong = [c.msgtype for c in connections if c.msgtype not in wanted_types]
        if wrong:
            raise IngestError(
                f"topic {topic!r} holds {wrong[0]}, expected one of {', '.join(wanted_types)}"
            )
        if sum(c.msgcount for c in connections) == 0:
            raise IngestError(f"topic {topic!r} has no messages")
        return connections


class _Ros1Bag(_Bag):
    """A ROS 1 bag through `Ros1Bag`, which reads only the index records it needs."""

    ros1 = True

    def __enter__(self) -> _Ros1Bag:
        self.reader = Ros1Bag.open(self.path)
        return self

    def digest(self, connection: Any) -> str:
        return connection.md5sum

    def _frame_at(self, connections: list[Any], entry: IndexEntry | None) -> Frame:
        if entry is None:
            raise IngestError(f"topic {connections[0].topic!r} yields no messages")
        connection_id, raw = self.reader.read(entry)
        by_id = {c.id: c for c in connections}
        if connection_id not in by_id:
            raise IngestError("bag index points at a message of another topic: damaged")
        return self.frame(by_id[connection_id], entry.timestamp, raw)

    def first(self, connections: list[Any]) -> Frame:
        return self._frame_at(connections, self.reader.first(c.id for c in connections))

    def last(self, connections: list[Any]) -> Frame:
        return self._frame_at(connections, self.reader.last(c.id for c in connections))

    def nearest_to(self, connections: list[Any], timestamp: int) -> Frame:
        return self._frame_at(
            connections, self.reader.nearest((c.id for c in connections), timestamp)
        )


class _Ros2Bag(_Bag):
    """A ROS 2 bag (sqlite3 or mcap) through rosbags' rosbag2 Reader and time windows."""

    ros1 = False

    def __enter__(self) -> _Ros2Bag:
        from rosbags.rosbag2 import Reader

        self.reader = Reader(self.path)
        self.reader.open()
        return self

    def digest(self, connection: Any) -> str:
        return connection.digest

    def first(self, connections: list[Any]) -> Frame:
        for connection, timestamp, raw in self.reader.messages(connections):
            return self.frame(connection, timestamp, raw)
        raise IngestError(f"topic {connections[0].topic!r} yields no messages")

    def _initial_window(self, connections: list[Any]) -> int:
        count = max(sum(c.msgcount for c in connections), 1)
        # Twice the mean spacing of this topic's messages, at least a millisecond.
        return max(2 * self.reader.duration // count, 1_000_000)

    def last(self, connections: list[Any]) -> Frame:
        start_time, end_time = self.reader.start_time, self.reader.end_time
        window = self._initial_window(connections)
        while True:
            window_start = max(end_time - window, start_time)
            latest: tuple[Any, int, bytes] | None = None
            for message in self.reader.messages(connections, start=window_start):
                latest = message
            if latest is not None:
                return self.frame(*latest)
            if window_start <= start_time:
                raise IngestError(f"topic {connections[0].topic!r} yields no messages")
            window *= 4

    def nearest_to(self, connections: list[Any], target: int) -> Frame:
        start_time, end_time = self.reader.start_time, self.reader.end_time
        window = self._initial_window(connections)
        while True:
            best: tuple[Any, int, bytes] | None = None
            for message in self.reader.messages(
                connections, start=target - window, stop=target + window + 1
            ):
                if best is None or abs(message[1] - target) < abs(best[1] - target):
                    best = message
            if best is not None:
                return self.frame(*best)
            if target - window <= start_time and target + window >= end_time:
                raise IngestError(f"topic {connections[0].topic!r} yields no messages")
            window *= 4


def _open_bag(path: Path) -> _Bag:
    return _Ros1Bag(path) if path.suffix == ".bag" else _Ros2Bag(path)


def _pick(bag: _Bag, connections: list[Any], seconds: float | None, last: bool) -> Frame:
    if seconds is not None:
        return bag.nearest(connections, seconds)
    return bag.last(connections) if last else bag.first(connections)


def _check_depth(depth: np.ndarray, which: str, topic: str) -> None:
    if not np.isfinite(depth).any():
        raise IngestError(f"{which} depth frame on {topic!r} has no valid pixel (all zero/NaN)")


def read_scan_pair(
    path: str | Path,
    color_topic: str = DEFAULT_COLOR_TOPIC,
    depth_topic: str = DEFAULT_DEPTH_TOPIC,
    info_topic: str | None = None,
    pre_time: float | None = None,
    post_time: float | None = None,
) -> ScanPair:
    """(pre_rgb, post_rgb, pre_depth, post_depth, intrinsics) of one bag.

    Pre is the first frame of each topic and post the last, or the frames nearest pre_time /
    post_time (seconds from the bag's first message). Intrinsics come from `info_topic`, else
    the first of `info_topic_candidates` the bag has; None when it has none.
    Raises IngestError naming the bag and the reason for any unreadable or unusable bag.
    """
    path = Path(path)
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise IngestError(
            "a folder but not a ROS 2 bag (a bag folder holds metadata.yaml); give a .bag, "
            ".db3 or .mcap file or a ROS 2 bag folder",
            path,
        )
    try:
        return _read_scan_pair(path, color_topic, depth_topic, info_topic, pre_time, post_time)
    except IngestError as error:
        raise IngestError(error.reason, path) from error
    except Exception as error:  # noqa: BLE001 - a damaged bag can fail anywhere in the reader
        reason = f"unreadable bag ({type(error).__name__}: {short_reason(error)})"
        raise IngestError(reason, path) from error


def _read_scan_pair(
    path: Path,
    color_topic: str,
    depth_topic: str,
    info_topic: str | None,
    pre_time: float | None,
    post_time: float | None,
) -> ScanPair:
    with readable_path(path) as readable, _open_bag(readable) as bag:
        color_connections = bag.connections(color_topic, _IMAGE_TYPES)
        depth_connections = bag.connections(depth_topic, _IMAGE_TYPES)
        frames: dict[str, Frame] = {}
        for name, connections, topic in (
            ("color", color_connections, color_topic),
            ("depth", depth_connections, depth_topic),
        ):
            count = sum(c.msgcount for c in connections)
            if count < 2:
                raise IngestError(
                    f"topic {topic!r} holds a single frame; the pre and post scans need two"
                )
            pre = _pick(bag, connections, pre_time, last=False)
            post = _pick(bag, connections, post_time, last=True)
            if pre.timestamp == post.timestamp:
                raise IngestError(
                    f"topic {topic!r}: the pre and post scans are the same frame "
                    f"(at {(pre.timestamp - bag.start_time) / _NS_PER_S:g} s)"
                )
            frames[f"pre_{name}"], frames[f"post_{name}"] = pre, post
        pre_rgb = decode_color(frames["pre_color"].message, frames["pre_color"].msgtype)
        post_rgb = decode_color(frames["post_color"].message, frames["post_color"].msgtype)
        pre_depth = decode_depth(frames["pre_depth"].message, frames["pre_depth"].msgtype)
        post_depth = decode_depth(frames["post_depth"].message, frames["post_depth"].msgtype)
        sizes = {
            name: array.shape[:2]
            for name, array in (
                ("pre colour", pre_rgb),
                ("post colour", post_rgb),
                ("pre depth", pre_depth),
                ("post depth", post_depth),
            )
        }
        if len(set(sizes.values())) > 1:
            listed = ", ".join(f"{name} {w}x{h}" for name, (h, w) in sizes.items())
            raise IngestError(f"frames differ in size ({listed}); all four must match")
        _check_depth(pre_depth, "pre", depth_topic)
        _check_depth(post_depth, "post", depth_topic)
        height, width = pre_depth.shape
        intrinsics = _read_intrinsics(bag, info_topic, color_topic, depth_topic, width, height)
    return pre_rgb, post_rgb, pre_depth, post_depth, intrinsics


def _read_intrinsics(
    bag: _Bag, info_topic: str | None, color_topic: str, depth_topic: str, width: int, height: int
) -> tuple[float, float, float, float] | None:
    topics = bag.topics()
    if info_topic is not None:
        candidates = [info_topic]
        if info_topic not in topics:
            raise IngestError(f"bag has no camera info topic {info_topic!r}")
    else:
        candidates = [t for t in info_topic_candidates(color_topic, depth_topic) if t in topics]
    for topic in candidates:
        connections = bag.connections(topic, (_CAMERA_INFO_TYPE,))
        frame = bag.first(connections)
        return decode_intrinsics(frame.message, width, height)
    return None
