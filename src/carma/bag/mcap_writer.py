"""A small, fast MCAP writer that keeps the file readable at every moment.

Why not the ``mcap`` package's writer: a recording must survive a SIGKILL.  This writer
ends the file with a valid tail (``DataEnd`` + ``Footer`` without summary + magic) after
every chunk: the next chunk is written with one ``pwrite`` starting where that tail began,
followed by a new tail, so the file on disk is always a complete MCAP file that readers
open by scanning (the ``mcap`` package's non-seeking path, rosbags' ``meta_scan``).  A
kill loses only the open chunk, which is bounded in recorded time and in wall time by the
caller (:class:`carma.bag.recorder.Recorder`).  :meth:`McapWriter.close` writes the
summary section (schemas, channels, statistics, chunk and metadata indexes, summary
offsets), so closed files are indexed for seeking readers.

Records follow the MCAP specification (https://mcap.dev/spec): every chunk is followed by
one ``MessageIndex`` record per channel it holds (rosbags counts messages per chunk from
them), chunk CRCs are computed, compression is ``zstd`` (when ``zstandard`` is installed)
or none.

Not thread-safe: the recorder serialises calls.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["MAGIC", "ChunkInfo", "McapWriter", "available_compressions"]

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS = 0x06, 0x07, 0x08, 0x0B
OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0C, 0x0D, 0x0E, 0x0F

_MSG_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish
_RECORD_HEAD = struct.Struct("<BQ")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_FOOTER_EMPTY = _RECORD_HEAD.pack(OP_FOOTER, 20) + struct.pack("<QQI", 0, 0, 0)
_TAIL = _RECORD_HEAD.pack(OP_DATA_END, 4) + _U32.pack(0) + _FOOTER_EMPTY + MAGIC


def available_compressions() -> tuple[str, ...]:
    """Chunk compressions this writer can produce: ``""`` always, ``"zstd"`` with zstandard."""
    try:
        import zstandard  # noqa: F401
    except ImportError:
        return ("",)
    return ("", "zstd")


def _string(text: str) -> bytes:
    raw = text.encode("utf-8")
    return _U32.pack(len(raw)) + raw


def _string_map(values: dict[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in sorted(values.items()))
    return _U32.pack(len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return _RECORD_HEAD.pack(op, len(body)) + body


@dataclass
class ChunkInfo:
    """What the summary's ChunkIndex needs about one written chunk."""

    start_ns: int
    end_ns: int
    offset: int
    length: int
    index_offsets: dict[int, int]
    index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int


@dataclass
class _Channel:
    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str] = field(default_factory=dict)


class McapWriter:
    """Writes one MCAP file.  ``add_schema`` / ``add_channel`` before the channel's first
    ``add_message``; ``flush_chunk`` when the caller's bound says so; ``close`` at the end."""

    def __init__(self, path: str | Path, *, profile: str = "ros2", library: str = "carma",
                 compression: str = "zstd", zstd_level: int = 1) -> None:
        if compression not in available_compressions():
            raise ValueError(f"MCAP compression {compression!r} is not available "
                             f"(choose from {', '.join(repr(c) for c in available_compressions())})")
        self.path = Path(path)
        self.compression = compression
        self._compress = None
        if compression == "zstd":
            import zstandard
            self._compress = zstandard.ZstdCompressor(level=zstd_level, write_content_size=True).compress
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        head = MAGIC + _record(OP_HEADER, _string(profile) + _string(library))
        os.write(self._fd, head + _TAIL)
        self._pos = len(head)  # where the tail starts: the next write goes here
        self._pending_top: list[bytes] = []  # schema / channel / metadata records before the next chunk
        self._pending_metadata = False
        self._schemas: dict[int, tuple[str, str, bytes]] = {}
        self._channels: dict[int, _Channel] = {}
        self._metadata_index: list[tuple[int, int, str]] = []
        self._chunks: list[ChunkInfo] = []
        self.message_count = 0
        self.written_counts: dict[int, int] = {}  # messages per channel in written chunks
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self._seq = 0
        self._reset_chunk()
        self.closed = False

    # ------------------------------------------------------------------ definitions
    def add_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        self._schemas[schema_id] = (name, encoding, data)
        self._pending_top.append(self._schema_record(schema_id))

    def _schema_record(self, schema_id: int) -> bytes:
        name, encoding, data = self._schemas[schema_id]
        return _record(OP_SCHEMA, _U16.pack(schema_id) + _string(name) + _string(encoding)
                       + _U32.pack(len(data)) + data)

    def add_channel(self, channel_id: int, schema_id: int, topic: str, encoding: str = "cdr",
                    metadata: dict[str, str] | None = None) -> None:
        self._channels[channel_id] = _Channel(channel_id, schema_id, topic, encoding, dict(metadata or {}))
        self._pending_top.append(self._channel_record(channel_id))

    def _channel_record(self, channel_id: int) -> bytes:
        c = self._channels[channel_id]
        return _record(OP_CHANNEL, _U16.pack(c.id) + _U16.pack(c.schema_id) + _string(c.topic)
                       + _string(c.encoding) + _string_map(c.metadata))

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """A Metadata record (written with the next chunk, indexed in the summary)."""
        record = _record(OP_METADATA, _string(name) + _string_map(values))
        self._pending_top.append(record)
        self._pending_metadata = True

    # ------------------------------------------------------------------ messages
    def _reset_chunk(self) -> None:
        self._buf: list[bytes] = []
        self._size = 0
        self._index: dict[int, list[int]] = {}
        self._chunk_start: int | None = None
        self._chunk_end = 0

    @property
    def chunk_bytes(self) -> int:
        """Uncompressed bytes in the open chunk."""
        return self._size

    @property
    def chunk_start_ns(self) -> int | None:
        """Log time of the open chunk's first message (None when it is empty)."""
        return self._chunk_start

    def add_message(self, channel_id: int, log_time_ns: int, data: bytes,
                    publish_time_ns: int | None = None, _pack=_MSG_HEAD.pack) -> None:
        """Append one message to the open chunk (log times must not decrease)."""
        n = len(data)
        seq = self._seq = (self._seq + 1) & 0xFFFFFFFF
        buf = self._buf
        buf.append(_pack(OP_MESSAGE, 22 + n, channel_id, seq, log_time_ns,
                         log_time_ns if publish_time_ns is None else publish_time_ns))
        buf.append(data)
        try:
            index = self._index[channel_id]
        except KeyError:
            index = self._index[channel_id] = []
        size = self._size
        index.extend((log_time_ns, size))
        self._size = size + 31 + n
        if self._chunk_start is None:
            self._chunk_start = log_time_ns
        self._chunk_end = log_time_ns

    def flush_chunk(self) -> None:
        """Write the open chunk (and definitions added since the last one), then a new tail."""
        out = b"".join(self._pending_top)
        offset = self._pos + len(out)
        self._pending_top.clear()
        if self._pending_metadata:
            # Metadata records sit in ``out``; find their offsets for the summary index.
            cursor = self._pos
            for piece in out_pieces(out):
                if piece[0] == OP_METADATA:
                    name = _read_name(piece)
                    self._metadata_index.append((cursor, len(piece), name))
                cursor += len(piece)
            self._pending_metadata = False
        if self._size:
            chunk, info = self._build_chunk(offset)
            out += chunk
            self._chunks.append(info)
            for channel_id, flat in self._index.items():
                n = len(flat) // 2
                self.message_count += n
                self.written_counts[channel_id] = self.written_counts.get(channel_id, 0) + n
            if self.start_ns is None or info.start_ns < self.start_ns:
                self.start_ns = info.start_ns
            if self.end_ns is None or info.end_ns > self.end_ns:
                self.end_ns = info.end_ns
            self._reset_chunk()
        if not out:
            return
        os.pwrite(self._fd, out + _TAIL, self._pos)
        self._pos += len(out)

    def _build_chunk(self, offset: int) -> tuple[bytes, ChunkInfo]:
        records = b"".join(self._buf)
        crc = zlib.crc32(records)
        compressed = self._compress(records) if self._compress is not None else records
        body = (struct.pack("<QQQI", self._chunk_start, self._chunk_end, len(records), crc)
                + _string(self.compression) + _U64.pack(len(compressed)) + compressed)
        chunk = _record(OP_CHUNK, body)
        indexes = []
        index_offsets = {}
        cursor = offset + len(chunk)
        for channel_id in sorted(self._index):
            flat = self._index[channel_id]
            entries = struct.pack(f"<{len(flat)}Q", *flat)
            rec = _record(OP_MESSAGE_INDEX, _U16.pack(channel_id) + _U32.pack(len(entries)) + entries)
            index_offsets[channel_id] = cursor
            cursor += len(rec)
            indexes.append(rec)
        index_bytes = b"".join(indexes)
        info = ChunkInfo(self._chunk_start, self._chunk_end, offset, len(chunk), index_offsets,
                         len(index_bytes), self.compression, len(compressed), len(records))
        return chunk + index_bytes, info

    # ------------------------------------------------------------------ closing
    def close(self) -> None:
        """Flush, then write DataEnd, the summary section and the footer."""
        if self.closed:
            return
        self.flush_chunk()
        data_end = _record(OP_DATA_END, _U32.pack(0))
        summary_start = self._pos + len(data_end)
        groups: list[tuple[int, bytes]] = []
        groups.append((OP_SCHEMA, b"".join(self._schema_record(i) for i in sorted(self._schemas))))
        groups.append((OP_CHANNEL, b"".join(self._channel_record(i) for i in sorted(self._channels))))
        counts = b"".join(_U16.pack(cid) + _U64.pack(self.written_counts.get(cid, 0))
                          for cid in sorted(self._channels))
        stats = struct.pack("<QHIIIIQQ", self.message_count, len(self._schemas), len(self._channels), 0,
                            len(self._metadata_index), len(self._chunks), self.start_ns or 0,
                            self.end_ns or 0) + _U32.pack(len(counts)) + counts
        groups.append((OP_STATISTICS, _record(OP_STATISTICS, stats)))
        if self._metadata_index:
            groups.append((OP_METADATA_INDEX, b"".join(
                _record(OP_METADATA_INDEX, _U64.pack(off) + _U64.pack(length) + _string(name))
                for off, length, name in self._metadata_index)))
        groups.append((OP_CHUNK_INDEX, b"".join(self._chunk_index_record(c) for c in self._chunks)))
        summary = b""
        offsets = b""
        cursor = summary_start
        for op, body in groups:
            if not body:
                continue
            offsets += _record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, cursor, len(body)))
            summary += body
            cursor += len(body)
        summary_offset_start = cursor
        footer_head = _RECORD_HEAD.pack(OP_FOOTER, 20) + struct.pack("<QQ", summary_start, summary_offset_start)
        crc = zlib.crc32(summary + offsets + footer_head)
        tail = data_end + summary + offsets + footer_head + _U32.pack(crc) + MAGIC
        os.pwrite(self._fd, tail, self._pos)
        os.ftruncate(self._fd, self._pos + len(tail))
        os.close(self._fd)
        self.closed = True

    @staticmethod
    def _chunk_index_record(c: ChunkInfo) -> bytes:
        offsets = b"".join(_U16.pack(k) + _U64.pack(v) for k, v in sorted(c.index_offsets.items()))
        body = (struct.pack("<QQQQ", c.start_ns, c.end_ns, c.offset, c.length) + _U32.pack(len(offsets))
                + offsets + _U64.pack(c.index_length) + _string(c.compression)
                + struct.pack("<QQ", c.compressed_size, c.uncompressed_size))
        return _record(OP_CHUNK_INDEX, body)

    def abandon(self) -> None:
        """Close the file descriptor without a summary (the file stays readable by scanning)."""
        if not self.closed:
            os.close(self._fd)
            self.closed = True


def out_pieces(data: bytes) -> Iterable[bytes]:
    """Split a run of whole records into records."""
    pos = 0
    while pos < len(data):
        _op, length = _RECORD_HEAD.unpack_from(data, pos)
        end = pos + 9 + length
        yield data[pos:end]
        pos = end


def _read_name(record: bytes) -> str:
    (n,) = _U32.unpack_from(record, 9)
    return record[13:13 + n].decode("utf-8")
