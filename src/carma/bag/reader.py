"""Reading recordings: messages, metadata and ``carma bag info``.

:class:`BagReader` opens an MCAP file or a rosbag2 bag directory (its ``metadata.yaml``
names the MCAP file) and reads it by one linear scan of its records, so it reads a closed
file, a file still being written and the file a crash left (it stops at the first
incomplete record and says so in :attr:`BagReader.truncated`).  Chunks compressed with
zstd (or lz4, when the ``lz4`` package is installed) or not at all are read; messages are
CDR and decode to this platform's classes (:func:`carma.msgs.deserialize`).  A scan reads
the whole file into memory first (one read; a 200 s, 8-vehicle run is 80 MB).
"""

from __future__ import annotations

import json
import math
import struct
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from carma import msgs
from carma.bag.errors import BagError
from carma.bag.mcap_writer import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_FOOTER,
    OP_MESSAGE,
    OP_METADATA,
    OP_SCHEMA,
)

__all__ = ["BagInfo", "BagReader", "RawMessage", "TopicInfo", "format_info", "resolve_bag_file"]

_RECORD_HEAD = struct.Struct("<BQ")
_MSG_FIXED = struct.Struct("<HIQQ")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


@dataclass(frozen=True)
class RawMessage:
    topic: str
    typename: str
    log_time_ns: int
    data: bytes

    @property
    def log_time_s(self) -> float:
        return self.log_time_ns / 1e9


@dataclass
class TopicInfo:
    topic: str
    typename: str
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None

    @property
    def rate_hz(self) -> float:
        """Mean rate between the first and the last message (0 for fewer than 2)."""
        if self.count < 2 or self.first_ns is None or self.last_ns is None or self.last_ns <= self.first_ns:
            return 0.0
        return (self.count - 1) / ((self.last_ns - self.first_ns) / 1e9)


@dataclass
class BagInfo:
    path: str
    size_bytes: int
    messages: int
    start_ns: int | None
    end_ns: int | None
    topics: list[TopicInfo] = field(default_factory=list)
    chunks: int = 0
    compression: list[str] = field(default_factory=list)
    truncated: bool = False
    has_summary: bool = False
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "size_bytes": self.size_bytes, "messages": self.messages,
                "start_s": None if self.start_ns is None else self.start_ns / 1e9,
                "end_s": None if self.end_ns is None else self.end_ns / 1e9,
                "duration_s": self.duration_s, "chunks": self.chunks, "compression": self.compression,
                "truncated": self.truncated, "has_summary": self.has_summary,
                "topics": [{"topic": t.topic, "type": t.typename, "count": t.count,
                            "rate_hz": round(t.rate_hz, 3)} for t in self.topics],
                "metadata": {k: v for k, v in self.metadata.items() if not k.startswith("node:")},
                "nodes": sorted(k[5:] for k in self.metadata if k.startswith("node:"))}


def resolve_bag_file(path: str | Path) -> Path:
    """The MCAP file of a recording path: the file itself, or the one a bag directory's
    ``metadata.yaml`` names (or its only ``.mcap`` file)."""
    p = Path(path)
    if p.is_file():
        return p
    if p.is_dir():
        meta = p / "metadata.yaml"
        if meta.is_file():
            try:
                info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
                files = [p / Path(f).name for f in info["relative_file_paths"]]
            except (yaml.YAMLError, KeyError, TypeError) as exc:
                raise BagError(f"{meta}: not a rosbag2 metadata file ({exc})") from None
            if len(files) != 1:
                raise BagError(f"{meta}: {len(files)} storage files; only single-file bags are read")
            if not files[0].is_file():
                raise BagError(f"{meta}: names {files[0].name}, which does not exist")
            return files[0]
        found = sorted(p.glob("*.mcap"))
        if len(found) == 1:
            return found[0]
        raise BagError(f"{p}: a directory without metadata.yaml and with {len(found)} .mcap files")
    raise BagError(f"{p}: no such recording")


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        try:
            import lz4.frame
        except ImportError:
            raise BagError("chunk compressed with lz4: install the 'lz4' package to read it") from None
        return lz4.frame.decompress(data)
    raise BagError(f"unsupported chunk compression {compression!r}")


def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    return bytes(buf[pos + 4:pos + 4 + n]).decode("utf-8"), pos + 4 + n


def _string_map(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    pos += 4
    out = {}
    while pos < end:
        k, pos = _string(buf, pos)
        v, pos = _string(buf, pos)
        out[k] = v
    return out, end


class BagReader:
    """One recording, read by scanning.  Iterating twice scans twice."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.file = resolve_bag_file(self.path)
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, tuple[str, int, str]] = {}  # id -> (topic, schema id, encoding)
        self.metadata: dict[str, dict[str, str]] = {}
        self.truncated = False
        self.has_summary = False
        self.chunks = 0
        self.compressions: set[str] = set()
        self._metadata_read: dict[str, dict[str, str]] | None = None
        with self.file.open("rb") as f:
            if f.read(8) != MAGIC:
                raise BagError(f"{self.file}: not an MCAP file (bad magic)")

    # ------------------------------------------------------------------ scanning
    def _records(self, data: bytes | memoryview, pos: int, end: int, top: bool) -> Iterator[tuple[int, memoryview]]:
        while pos < end:
            if pos + 9 > end:
                if top:
                    self.truncated = True
                return
            op, length = _RECORD_HEAD.unpack_from(data, pos)
            body_end = pos + 9 + length
            if body_end > end:
                if top:
                    self.truncated = True
                return
            body = data[pos + 9:body_end]
            pos = body_end
            if op == OP_FOOTER and top:
                return
            yield op, body

    def _scan(self) -> Iterator[tuple[int, memoryview]]:
        """Every record, chunks opened; schemas, channels and metadata are kept as they come."""
        raw = self.file.read_bytes()
        data = memoryview(raw)
        self.truncated = False
        if len(raw) < 8 or bytes(data[:8]) != MAGIC:
            raise BagError(f"{self.file}: not an MCAP file (bad magic)")
        self.has_summary = False
        self.chunks = 0
        if len(raw) >= 8 + 37 and bytes(data[-8:]) == MAGIC:
            (summary_start,) = _U64.unpack_from(data, len(raw) - 8 - 20)
            self.has_summary = summary_start > 0
        for op, body in self._records(data, 8, len(raw), True):
            if op == OP_CHUNK:
                start_ns, end_ns, size, crc = struct.unpack_from("<QQQI", body, 0)
                compression, pos = _string(body, 28)
                (csize,) = _U64.unpack_from(body, pos)
                pos += 8
                if pos + csize > len(body):
                    self.truncated = True
                    return
                self.chunks += 1
                self.compressions.add(compression or "none")
                records = _decompress(bytes(body[pos:pos + csize]), compression, size)
                if crc and zlib.crc32(records) != crc:
                    raise BagError(f"{self.file}: chunk {self.chunks} fails its CRC check")
                inner = memoryview(records)
                for inner_op, inner_body in self._records(inner, 0, len(records), False):
                    self._note(inner_op, inner_body)
                    yield inner_op, inner_body
            else:
                self._note(op, body)
                yield op, body

    def _note(self, op: int, body: memoryview) -> None:
        if op == OP_SCHEMA:
            (sid,) = _U16.unpack_from(body, 0)
            name, pos = _string(body, 2)
            encoding, pos = _string(body, pos)
            (n,) = _U32.unpack_from(body, pos)
            self.schemas[sid] = (name, encoding, bytes(body[pos + 4:pos + 4 + n]))
        elif op == OP_CHANNEL:
            cid, sid = struct.unpack_from("<HH", body, 0)
            topic, pos = _string(body, 4)
            encoding, pos = _string(body, pos)
            self.channels[cid] = (topic, sid, encoding)
        elif op == OP_METADATA:
            name, pos = _string(body, 0)
            values, _ = _string_map(body, pos)
            self.metadata[name] = values

    def _typename(self, channel_id: int) -> str:
        topic, sid, _enc = self.channels[channel_id]
        schema = self.schemas.get(sid)
        return schema[0] if schema else ""

    # ------------------------------------------------------------------ messages
    def messages(self, topics: Iterable[str] | None = None,
                 where: Callable[[str], bool] | None = None) -> Iterator[RawMessage]:
        """Every message (optionally only on ``topics``, or on topics ``where(topic)`` is
        true for), in file order (log-time order for this platform's recordings)."""
        wanted = set(topics) if topics is not None else None
        keep: dict[int, tuple[str, str] | None] = {}
        for op, body in self._scan():
            if op != OP_MESSAGE:
                continue
            cid, _seq, log_ns, _pub_ns = _MSG_FIXED.unpack_from(body, 0)
            target = keep.get(cid, False)
            if target is False:
                if cid not in self.channels:
                    raise BagError(f"{self.file}: a message on channel {cid} before its Channel record")
                topic = self.channels[cid][0]
                ok = (wanted is None or topic in wanted) and (where is None or where(topic))
                target = (topic, self._typename(cid)) if ok else None
                keep[cid] = target
            if target is not None:
                yield RawMessage(target[0], target[1], log_ns, bytes(body[22:]))

    def decoded(self, topics: Iterable[str] | None = None,
                where: Callable[[str], bool] | None = None) -> Iterator[tuple[str, float, Any]]:
        """(topic, log time [s], message) with this platform's message classes."""
        for m in self.messages(topics, where):
            yield m.topic, m.log_time_s, msgs.deserialize(m.data, m.typename)

    def read_metadata(self) -> dict[str, dict[str, str]]:
        """Every Metadata record (one scan without decoding messages; cached)."""
        if self._metadata_read is None:
            for _ in self._scan():
                pass
            self._metadata_read = dict(self.metadata)
        return self._metadata_read

    def clock_start_s(self) -> float:
        """The recorded context's clock at the start of the run (the report's time origin);
        the first message's log time when the recording does not say."""
        clock = self.read_metadata().get("clock", {})
        if "start_s" in clock:
            return float(clock["start_s"])
        for m in self.messages():
            return m.log_time_s
        return 0.0

    def node_records(self) -> dict[str, dict[str, Any]]:
        """The ``node:<fqn>`` metadata the recorder wrote: class, params (decoded), topics."""
        out = {}
        for name, values in self.read_metadata().items():
            if name.startswith("node:"):
                out[name[5:]] = {"class": values.get("class", ""), "name": values.get("name", ""),
                                 "namespace": values.get("namespace", "/"),
                                 "params": yaml.safe_load(values.get("params", "{}")) or {},
                                 "subscriptions": json.loads(values.get("subscriptions", "[]")),
                                 "publishers": json.loads(values.get("publishers", "[]"))}
        return out

    # ------------------------------------------------------------------ info
    def info(self) -> BagInfo:
        """Duration, start and end, per topic type, count and rate (one scan)."""
        per_channel: dict[int, TopicInfo] = {}
        total = 0
        start = end = None
        for op, body in self._scan():
            if op != OP_MESSAGE:
                continue
            cid, _seq, log_ns = struct.unpack_from("<HIQ", body, 0)
            t = per_channel.get(cid)
            if t is None:
                topic = self.channels.get(cid, (f"<channel {cid}>", 0, ""))[0]
                t = per_channel[cid] = TopicInfo(topic, self._typename(cid) if cid in self.channels else "")
            t.count += 1
            if t.first_ns is None:
                t.first_ns = log_ns
            t.last_ns = log_ns
            total += 1
            start = log_ns if start is None or log_ns < start else start
            end = log_ns if end is None or log_ns > end else end
        for cid, (topic, sid, _enc) in self.channels.items():
            if cid not in per_channel:
                per_channel[cid] = TopicInfo(topic, self._typename(cid))
        topics = sorted(per_channel.values(), key=lambda t: (t.topic, t.typename))
        return BagInfo(str(self.path), self.file.stat().st_size, total, start, end, topics, self.chunks,
                       sorted(self.compressions), self.truncated, self.has_summary, dict(self.metadata))


def _fmt_time(ns: int | None) -> str:
    if ns is None:
        return "-"
    s = ns / 1e9
    if s > 1e8:  # wall clock
        import datetime
        return datetime.datetime.fromtimestamp(s, datetime.UTC).isoformat(timespec="milliseconds")
    return f"{s:.3f} s"


def format_info(info: BagInfo) -> str:
    """The ``carma bag info`` text."""
    carma = info.metadata.get("carma", {})
    lines = [f"path:        {info.path}",
             f"size:        {info.size_bytes / 1e6:.2f} MB ({info.chunks} chunks, "
             f"compression {', '.join(info.compression) or 'none'})"
             f"{'' if info.has_summary else ', no summary'}{' , TRUNCATED' if info.truncated else ''}",
             f"duration:    {info.duration_s:.3f} s",
             f"start:       {_fmt_time(info.start_ns)}",
             f"end:         {_fmt_time(info.end_ns)}",
             f"messages:    {info.messages}"]
    if carma:
        shown = ", ".join(f"{k} {v}" for k, v in carma.items() if k in ("scenario", "seed", "time_source"))
        if shown:
            lines.append(f"recorded:    {shown}")
    lines.append(f"topics:      {len(info.topics)}")
    width = max((len(t.topic) for t in info.topics), default=10)
    twidth = max((len(t.typename) for t in info.topics), default=10)
    for t in info.topics:
        rate = f"{t.rate_hz:8.2f} Hz" if t.rate_hz > 0 and math.isfinite(t.rate_hz) else "       - Hz"
        lines.append(f"  {t.topic:<{width}}  {t.typename:<{twidth}}  {t.count:8d} msgs {rate}")
    return "\n".join(lines)
