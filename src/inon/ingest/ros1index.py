"""A lean reader for ROS 1 bags (format 2.0) that touches only the records it needs.

rosbags' rosbag1 Reader, on open, visits every chunk of the bag to read the index records
stored after it: one seek and a few small reads per chunk, which grows with the bag (about
650 chunks in a 1 GB bag of 640x480 frames) and costs a disk seek each on a cold disk. This
reader reads the bag header, then the connection and chunk-info records, which ROS writes
together at the end of the file; each chunk-info gives its chunk's time range and message
count per connection. To find the first (last, nearest) message of a topic it reads the index
records of the one or two chunks whose time range can hold it, then decompresses that chunk
only. Layout: http://wiki.ros.org/Bags/Format/2.0

Why it is kept, measured (`python benchmarks/bench_ros1_reader.py`, on f6d2a50, three runs on
this 2-core machine at load average 2 to 5, the bags in the page cache): opening a bag and
fetching the raw first and last colour and depth messages takes 1.1-2.5 / 2.1-3.3 / 11-22 ms
on bags of 10 MB / 100 MB / 1 GB (7 / 65 / 651 chunks) here, against 4.1-13 / 45-57 / 66-98 ms
with rosbags' rosbag1 Reader (its open reads every chunk's index records): 4-25x. Not measured:
a cold disk, where each chunk's index costs rosbags' open a seek.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from inon.ingest.errors import IngestError

_MAGIC = b"#ROSBAG V2.0\n"
_OP_MESSAGE, _OP_BAG_HEADER, _OP_INDEX, _OP_CHUNK, _OP_CHUNK_INFO, _OP_CONNECTION = (
    0x02,
    0x03,
    0x04,
    0x05,
    0x06,
    0x07,
)
_MAX_RECORD = 1 << 31  # no single record of a sane bag is larger; a bigger size is damage


def _lz4_decompress(data: bytes) -> bytes:
    from lz4.frame import decompress  # rosbags depends on lz4

    return decompress(data)


_DECOMPRESSORS: dict[str, Callable[[bytes], bytes]] = {
    "none": lambda data: data,
    "bz2": bz2.decompress,
    "lz4": _lz4_decompress,
}


@dataclass(frozen=True)
class Ros1Connection:
    id: int
    topic: str
    msgtype: str  # normalised to ROS 2 style, "sensor_msgs/msg/Image", as rosbags names types
    md5sum: str
    msgdef: str
    msgcount: int


@dataclass(frozen=True)
class ChunkInfo:
    position: int
    start_time: int  # ns, first message in the chunk
    end_time: int  # ns, last message in the chunk (inclusive)
    counts: dict[int, int]  # connection id -> messages in the chunk


@dataclass(frozen=True)
class IndexEntry:
    timestamp: int
    chunk_position: int
    offset: int


def _parse_header(data: bytes) -> dict[str, bytes]:
    fields: dict[str, bytes] = {}
    position = 0
    while position < len(data):
        if position + 4 > len(data):
            raise IngestError("record header is cut short")
        (size,) = struct.unpack_from("<I", data, position)
        position += 4
        entry = data[position : position + size]
        if len(entry) != size or b"=" not in entry:
            raise IngestError("record header field is malformed")
        name, value = entry.split(b"=", 1)
        fields[name.decode("ascii", errors="replace")] = value
        position += size
    return fields


def _uint(fields: dict[str, bytes], name: str, size: int) -> int:
    value = fields.get(name)
    if value is None or len(value) != size:
        raise IngestError(f"record lacks a {size}-byte field {name!r}")
    return int.from_bytes(value, "little")


def _uint32_rows(fields: dict[str, bytes], data: bytes, width: int, what: str) -> tuple[int, ...]:
    """The `count` rows of `width` little-endian uint32 a record's data holds (the chunk-info
    and index records), flat; data of another size is damage."""
    count = _uint(fields, "count", 4)
    if len(data) != 4 * width * count:
        raise IngestError(f"{what} record has the wrong size")
    return struct.unpack(f"<{width * count}I", data)


def _time(fields: dict[str, bytes], name: str) -> int:
    value = fields.get(name)
    if value is None or len(value) != 8:
        raise IngestError(f"record lacks a time field {name!r}")
    seconds, nanoseconds = struct.unpack("<II", value)
    return seconds * 1_000_000_000 + nanoseconds


def _normalise_msgtype(name: str) -> str:
    package, _, message = name.partition("/")
    return name if "/msg/" in name or not message else f"{package}/msg/{message}"


class _Buffer:
    """Records read from bytes already in memory."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.position = 0

    def _take(self, size: int, what: str) -> bytes:
        chunk = self.data[self.position : self.position + size]
        if len(chunk) != size:
            raise IngestError(f"bag ends inside {what} (truncated?)")
        self.position += size
        return chunk

    def record(self, what: str) -> tuple[dict[str, bytes], bytes]:
        (header_size,) = struct.unpack("<I", self._take(4, what))
        fields = _parse_header(self._take(header_size, what))
        (data_size,) = struct.unpack("<I", self._take(4, what))
        return fields, self._take(data_size, what)


@dataclass
class Ros1Bag:
    """An open ROS 1 bag: its connections and chunk infos; messages are read on demand."""

    path: Path
    handle: BinaryIO
    size: int
    connections: list[Ros1Connection] = field(default_factory=list)
    chunks: list[ChunkInfo] = field(default_factory=list)
    _chunk_index: dict[int, dict[int, list[IndexEntry]]] = field(default_factory=dict)
    _chunk_data: tuple[int, bytes] | None = None
    _chunks_of: dict[int, list[ChunkInfo]] = field(default_factory=dict)  # connection -> chunks

    @classmethod
    def open(cls, path: Path) -> Ros1Bag:
        handle = path.open("rb")
        try:
            bag = cls(path, handle, path.stat().st_size)
            bag._read_index()
        except BaseException:
            handle.close()
            raise
        return bag

    def close(self) -> None:
        self.handle.close()

    def __enter__(self) -> Ros1Bag:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    # ----- records ---------------------------------------------------------------------

    def _read_exact(self, size: int, what: str) -> bytes:
        data = self.handle.read(size)
        if len(data) != size:
            raise IngestError(f"bag ends inside {what} (truncated?)")
        return data

    def _read_record(self, what: str, with_data: bool = True) -> tuple[dict[str, bytes], bytes]:
        (header_size,) = struct.unpack("<I", self._read_exact(4, what))
        if header_size > _MAX_RECORD:
            raise IngestError(f"{what} has an impossible header size {header_size}")
        fields = _parse_header(self._read_exact(header_size, what))
        (data_size,) = struct.unpack("<I", self._read_exact(4, what))
        if not with_data:
            self.handle.seek(data_size, 1)
            return fields, b""
        return fields, self._read_exact(data_size, what)

    def _expect(self, fields: dict[str, bytes], op: int, what: str) -> None:
        if fields.get("op") != bytes([op]):
            raise IngestError(f"expected {what} record, found op {fields.get('op')!r}: damaged")

    def _read_index(self) -> None:
        if self._read_exact(len(_MAGIC), "the magic line") != _MAGIC:
            raise IngestError("not a ROS 1 bag of format 2.0 (bad magic line)")
        fields, _ = self._read_record("the bag header")
        self._expect(fields, _OP_BAG_HEADER, "bag header")
        index_position = _uint(fields, "index_pos", 8)
        connection_count = _uint(fields, "conn_count", 4)
        chunk_count = _uint(fields, "chunk_count", 4)
        if index_position == 0:
            raise IngestError(
                "bag is not indexed (recording was cut off?); run `rosbag reindex` on it"
            )
        if index_position >= self.size:
            raise IngestError(
                f"index position {index_position} is past the end of the "
                f"{self.size}-byte file (truncated)"
            )
        self.handle.seek(index_position)
        # Connection and chunk-info records lie together at the end: one read, parsed in memory.
        tail = _Buffer(self.handle.read(self.size - index_position))
        raw_connections = []
        for _ in range(connection_count):
            fields, data = tail.record("a connection record")
            self._expect(fields, _OP_CONNECTION, "connection")
            details = _parse_header(data)
            raw_connections.append(
                (
                    _uint(fields, "conn", 4),
                    fields.get("topic", b"").decode("utf-8", errors="replace"),
                    details.get("type", b"").decode("utf-8", errors="replace"),
                    details.get("md5sum", b"").decode("ascii", errors="replace"),
                    details.get("message_definition", b"").decode("utf-8", errors="replace"),
                )
            )
        for _ in range(chunk_count):
            fields, data = tail.record("a chunk info record")
            self._expect(fields, _OP_CHUNK_INFO, "chunk info")
            pairs = _uint32_rows(fields, data, 2, "chunk info")
            self.chunks.append(
                ChunkInfo(
                    _uint(fields, "chunk_pos", 8),
                    _time(fields, "start_time"),
                    _time(fields, "end_time"),
                    dict(zip(pairs[::2], pairs[1::2], strict=True)),
                )
            )
        totals: dict[int, int] = {}
        for chunk in self.chunks:
            for connection_id, count in chunk.counts.items():
                totals[connection_id] = totals.get(connection_id, 0) + count
        self.connections = [
            Ros1Connection(
                cid, topic, _normalise_msgtype(msgtype), md5sum, msgdef, totals.get(cid, 0)
            )
            for cid, topic, msgtype, md5sum, msgdef in raw_connections
        ]
        for chunk in self.chunks:
            for connection_id, count in chunk.counts.items():
                if count:
                    self._chunks_of.setdefault(connection_id, []).append(chunk)

    @property
    def start_time(self) -> int:
        return min((chunk.start_time for chunk in self.chunks), default=0)

    @property
    def end_time(self) -> int:
        return max((chunk.end_time for chunk in self.chunks), default=0)

    def _entries(self, chunk: ChunkInfo) -> dict[int, list[IndexEntry]]:
        """The index records stored right after a chunk: connection id -> entries."""
        if chunk.position in self._chunk_index:
            return self._chunk_index[chunk.position]
        self.handle.seek(chunk.position)
        fields, _ = self._read_record("a chunk", with_data=False)
        self._expect(fields, _OP_CHUNK, "chunk")
        entries: dict[int, list[IndexEntry]] = {}
        for _ in range(len(chunk.counts)):
            fields, data = self._read_record("an index record")
            self._expect(fields, _OP_INDEX, "index data")
            values = _uint32_rows(fields, data, 3, "index")
            entries[_uint(fields, "conn", 4)] = [
                IndexEntry(values[i] * 1_000_000_000 + values[i + 1], chunk.position, values[i + 2])
                for i in range(0, len(values), 3)
            ]
        self._chunk_index[chunk.position] = entries
        return entries

    def _candidates(self, connection_ids: set[int]) -> list[ChunkInfo]:
        by_position = {c.position: c for i in connection_ids for c in self._chunks_of.get(i, [])}
        return list(by_position.values())

    def _entries_of(self, chunk: ChunkInfo, connection_ids: set[int]) -> list[IndexEntry]:
        entries = self._entries(chunk)
        return [entry for cid in connection_ids for entry in entries.get(cid, [])]

    def _best(
        self,
        connection_ids: Iterable[int],
        distance: Callable[[int], float],
        chunk_bound: Callable[[ChunkInfo], float],
    ) -> IndexEntry | None:
        """The entry minimising distance(timestamp); chunks are visited by their lower bound
        on that distance, so only chunks that might beat the best so far are read."""
        ids = set(connection_ids)
        best: IndexEntry | None = None
        for chunk in sorted(self._candidates(ids), key=chunk_bound):
            if best is not None and chunk_bound(chunk) > distance(best.timestamp):
                break
            for entry in self._entries_of(chunk, ids):
                if best is None or distance(entry.timestamp) < distance(best.timestamp):
                    best = entry
        return best

    def first(self, connection_ids: Iterable[int]) -> IndexEntry | None:
        return self._best(connection_ids, lambda t: t, lambda c: c.start_time)

    def last(self, connection_ids: Iterable[int]) -> IndexEntry | None:
        return self._best(connection_ids, lambda t: -t, lambda c: -c.end_time)

    def nearest(self, connection_ids: Iterable[int], timestamp: int) -> IndexEntry | None:
        def bound(chunk: ChunkInfo) -> float:
            if chunk.start_time <= timestamp <= chunk.end_time:
                return 0
            return min(abs(chunk.start_time - timestamp), abs(chunk.end_time - timestamp))

        return self._best(connection_ids, lambda t: abs(t - timestamp), bound)

    def read(self, entry: IndexEntry) -> tuple[int, bytes]:
        """(connection id, serialised message) of an index entry."""
        if self._chunk_data is None or self._chunk_data[0] != entry.chunk_position:
            self.handle.seek(entry.chunk_position)
            fields, data = self._read_record("a chunk")
            self._expect(fields, _OP_CHUNK, "chunk")
            compression = fields.get("compression", b"none").decode("ascii", errors="replace")
            if compression not in _DECOMPRESSORS:
                raise IngestError(f"chunk compression {compression!r} is not supported")
            self._chunk_data = (entry.chunk_position, _DECOMPRESSORS[compression](data))
        chunk = self._chunk_data[1]
        position = entry.offset
        while True:  # connection records may precede the message at this offset
            if position + 4 > len(chunk):
                raise IngestError("index points past the end of its chunk: damaged")
            (header_size,) = struct.unpack_from("<I", chunk, position)
            fields = _parse_header(chunk[position + 4 : position + 4 + header_size])
            position += 4 + header_size
            (data_size,) = struct.unpack_from("<I", chunk, position)
            position += 4
            if fields.get("op") == bytes([_OP_MESSAGE]):
                data = chunk[position : position + data_size]
                if len(data) != data_size:
                    raise IngestError("message runs past the end of its chunk: damaged")
                return _uint(fields, "conn", 4), data
            if fields.get("op") != bytes([_OP_CONNECTION]):
                raise IngestError("index does not point at a message: damaged")
            position += data_size
