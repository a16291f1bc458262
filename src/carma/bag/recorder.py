"""The recorder: topics to MCAP (``ros2msg`` schemas, CDR), bounded loss on a crash.

Two sources feed it:

- in process, a transport tap (:meth:`Recorder.attach`): every message published in a
  context, stamped with the context's clock (simulated time in a simulation, wall time in
  a real-time run), serialised to CDR at publish time;
- another process's system over Zenoh (:meth:`Recorder.attach_zenoh`, ``carma bag
  record``): the CDR payloads as they arrive, stamped with the wall clock at reception, the
  type taken from the sample's encoding (``application/cdr;<type>``).

Output (:func:`open_target`): a path ending in ``.mcap`` is one MCAP file; any other path
is a rosbag2 bag directory (``<dir>/<dir name>_0.mcap`` and ``metadata.yaml``, as ``ros2
bag record -s mcap -o <dir>`` makes), which rosbags' ``AnyReader`` and ``ros2 bag`` open.

Crash safety: a chunk is closed when its messages span ``chunk_duration_s`` of recorded
time (default 1 s), when it is ``chunk_wall_s`` of wall time old (default 0.5 s, checked by
a background thread as well, so a quiet topic cannot sit in memory), or when it holds
``chunk_max_bytes``.  The writer keeps a complete file on disk after every chunk
(:mod:`carma.bag.mcap_writer`), and the bag directory's ``metadata.yaml`` is rewritten
with it, so a SIGKILL loses at most the open chunk.
"""

from __future__ import annotations

import fnmatch
import json
import os
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from carma import msgs
from carma.bag.errors import BagError
from carma.bag.mcap_writer import McapWriter, available_compressions
from carma.bag.schema import ros2msg_schema

__all__ = ["Recorder", "RecordingSummary", "TopicFilter", "bag_files", "default_compression"]

LIBRARY = "carma recorder"
ENCODING_PREFIX = "application/cdr;"


def default_compression() -> str:
    return "zstd" if "zstd" in available_compressions() else ""


class TopicFilter:
    """Which topics to record: ``include`` patterns (default: every topic) minus ``exclude``.

    Patterns are absolute topic names or shell globs (``*`` also matches ``/``):
    ``/veh1/*`` is everything of veh1, ``*/guidance/*`` guidance of every vehicle.  A
    pattern without the leading ``/`` gets one."""

    def __init__(self, include: Iterable[str] | None = None, exclude: Iterable[str] = ()) -> None:
        self.include = [self._norm(p) for p in (include or [])]
        self.exclude = [self._norm(p) for p in exclude]
        self._cache: dict[str, bool] = {}

    @staticmethod
    def _norm(pattern: str) -> str:
        pattern = pattern.strip()
        if not pattern:
            raise BagError("topic pattern: empty pattern")
        return pattern if pattern.startswith(("/", "*")) else "/" + pattern

    def __call__(self, topic: str) -> bool:
        hit = self._cache.get(topic)
        if hit is None:
            hit = ((not self.include or any(fnmatch.fnmatchcase(topic, p) for p in self.include))
                   and not any(fnmatch.fnmatchcase(topic, p) for p in self.exclude))
            self._cache[topic] = hit
        return hit


@dataclass
class RecordingSummary:
    """What a closed recording holds."""

    path: str
    messages: int
    topics: dict[str, int] = field(default_factory=dict)
    start_s: float | None = None
    end_s: float | None = None
    dropped_untyped: int = 0

    @property
    def duration_s(self) -> float:
        return 0.0 if self.start_s is None or self.end_s is None else self.end_s - self.start_s


def bag_files(path: Path) -> tuple[Path, Path | None]:
    """(the MCAP file, the bag directory or None) for an output path (see the module doc)."""
    if path.suffix == ".mcap":
        return path, None
    return path / f"{path.name}_0.mcap", path


class Recorder:
    """Records messages to one MCAP file (or rosbag2 directory).  Thread-safe."""

    def __init__(self, path: str | Path, *, topics: Iterable[str] | None = None, exclude: Iterable[str] = (),
                 compression: str | None = None, chunk_duration_s: float = 1.0, chunk_wall_s: float = 0.5,
                 chunk_max_bytes: int = 4 << 20, time_source: str = "sim",
                 metadata: dict[str, str] | None = None, flush_thread: bool = True) -> None:
        if not 0.0 < chunk_duration_s <= 1.0:
            raise BagError(f"recorder: chunk_duration_s must be in (0, 1] s, got {chunk_duration_s}")
        if not 0.0 < chunk_wall_s <= 1.0:
            raise BagError(f"recorder: chunk_wall_s must be in (0, 1] s, got {chunk_wall_s}")
        if time_source not in ("sim", "wall"):
            raise BagError(f"recorder: time_source must be 'sim' or 'wall', got {time_source!r}")
        self.path = Path(path)
        self.file, self.bag_dir = bag_files(self.path)
        if self.bag_dir is not None:
            if self.bag_dir.exists() and (not self.bag_dir.is_dir() or any(self.bag_dir.iterdir())):
                raise BagError(f"recorder: {self.bag_dir} already exists and is not an empty directory")
            self.bag_dir.mkdir(parents=True, exist_ok=True)
        elif self.file.is_dir():
            raise BagError(f"recorder: {self.file} is a directory, not a file")
        else:
            self.file.parent.mkdir(parents=True, exist_ok=True)
        self.filter = TopicFilter(topics, exclude)
        self.time_source = time_source
        compression = default_compression() if compression is None else compression
        try:
            self._writer = McapWriter(self.file, library=LIBRARY, compression=compression)
        except (OSError, ValueError) as exc:
            raise BagError(f"recorder: cannot write {self.file}: {exc}") from None
        self._chunk_ns = int(round(chunk_duration_s * 1e9))
        self._chunk_wall_s = chunk_wall_s
        self._chunk_max_bytes = chunk_max_bytes
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._channel_types: dict[int, str] = {}
        self._counts: dict[int, int] = {}
        self._chunk_wall0: float | None = None
        self._last_ns = 0
        self.dropped_untyped = 0
        self.closed = False
        self._detach: list[Callable[[], None]] = []
        info = {"time_source": time_source, "recorder": LIBRARY, **(metadata or {})}
        self._writer.add_metadata("carma", {k: str(v) for k, v in info.items()})
        self._flush_locked()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        if flush_thread:
            self._thread = threading.Thread(target=self._flusher, name="carma-recorder-flush", daemon=True)
            self._thread.start()

    # ------------------------------------------------------------------ channels
    def _channel(self, topic: str, typename: str) -> int:
        key = (topic, typename)
        channel_id = self._channels.get(key)
        if channel_id is None:
            schema_id = self._schemas.get(typename)
            if schema_id is None:
                schema_id = self._schemas[typename] = len(self._schemas) + 1
                self._writer.add_schema(schema_id, typename, "ros2msg", ros2msg_schema(typename).encode("utf-8"))
            channel_id = self._channels[key] = len(self._channels) + 1
            self._channel_types[channel_id] = typename
            self._counts[channel_id] = 0
            self._writer.add_channel(channel_id, schema_id, topic, "cdr", {"offered_qos_profiles": ""})
        return channel_id

    # ------------------------------------------------------------------ writing
    def write(self, topic: str, msg: Any, t_s: float) -> None:
        """Record ``msg`` (a carma message) published on ``topic`` at ``t_s`` seconds."""
        if self.filter(topic):
            self.write_raw(topic, msg.__msgtype__, msgs.serialize(msg), int(round(t_s * 1e9)))

    def write_raw(self, topic: str, typename: str, data: bytes, log_time_ns: int) -> None:
        """Record CDR bytes of ``typename`` on ``topic``; log times never go back (a later
        message stamped earlier, e.g. after a wall-clock step, keeps the last time)."""
        with self._lock:
            if self.closed:
                return
            writer = self._writer
            try:
                channel_id = self._channels[(topic, typename)]
            except KeyError:
                channel_id = self._channel(topic, typename)
            log_time_ns = max(log_time_ns, self._last_ns)
            self._last_ns = log_time_ns
            start = writer._chunk_start
            if start is None:
                self._chunk_wall0 = time.monotonic()
            elif log_time_ns - start >= self._chunk_ns or writer._size >= self._chunk_max_bytes:
                self._flush_locked()
                self._chunk_wall0 = time.monotonic()
            writer.add_message(channel_id, log_time_ns, data)
            self._counts[channel_id] += 1

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """An MCAP Metadata record (e.g. the scenario, seed and node parameters)."""
        with self._lock:
            if not self.closed:
                self._writer.add_metadata(name, {k: str(v) for k, v in values.items()})

    def flush(self) -> None:
        with self._lock:
            if not self.closed:
                self._flush_locked()

    def _flush_locked(self) -> None:
        self._writer.flush_chunk()
        self._chunk_wall0 = None
        if self.bag_dir is not None:
            self._write_bag_metadata()

    def _flusher(self) -> None:
        period = self._chunk_wall_s / 4.0
        while not self._stop.wait(period):
            with self._lock:
                if self.closed:
                    return
                wall0 = self._chunk_wall0
                if wall0 is not None and time.monotonic() - wall0 >= self._chunk_wall_s:
                    self._flush_locked()

    # ------------------------------------------------------------------ sources
    def tap(self, clock: Any) -> Callable[[str, Any], None]:
        """A transport tap recording every wanted message at ``clock.now()``."""
        wants = self.filter
        write_raw = self.write_raw
        serialize = msgs.serialize
        now = clock.now

        def tap(topic: str, msg: Any) -> None:
            if wants(topic):
                write_raw(topic, msg.__msgtype__, serialize(msg), int(round(now() * 1e9)))

        return tap

    def attach(self, transport: Any, clock: Any = None) -> None:
        """Record what is published through ``transport`` (inproc or zenoh, this process).
        ``clock`` defaults to the transport's context clock, read at each publish."""
        add = getattr(transport, "add_tap", None)
        if add is None:
            raise BagError(f"recorder: transport {getattr(transport, 'name', transport)!r} has no tap")
        clock = clock if clock is not None else _LateClock(transport)
        tap = self.tap(clock)
        add(tap)
        self._detach.append(lambda: transport.remove_tap(tap))

    def attach_zenoh(self, transport: Any, key_expr: str = "**") -> None:
        """Record every CDR sample under ``key_expr`` that another process publishes, at
        the wall clock of its reception (samples without a type in their encoding are
        counted in ``dropped_untyped``)."""
        prefix = transport.prefix + "/" if transport.prefix else ""
        key_expr = prefix + key_expr

        def on_sample(key: str, payload: bytes, encoding: str) -> None:
            if not encoding.startswith(ENCODING_PREFIX):
                self.dropped_untyped += 1
                return
            topic = "/" + (key[len(prefix):] if prefix and key.startswith(prefix) else key)
            if self.filter(topic):
                self.write_raw(topic, encoding[len(ENCODING_PREFIX):], payload, time.time_ns())

        token = transport.subscribe_raw(key_expr, on_sample)
        self._detach.append(lambda: transport.unsubscribe(key_expr, token))

    def record_nodes(self, context: Any) -> None:
        """One Metadata record per node of ``context`` (``node:<fqn>``): its class, parameters
        and topics, so the recording documents its configuration and :mod:`carma.bag.replay`
        can rebuild a node from it."""
        for fqn, node in sorted(context.nodes.items()):
            cls = type(node)
            try:  # YAML keeps what JSON would not (integer keys, NaN)
                params = yaml.safe_dump(_plain(node.params), sort_keys=False)
            except yaml.YAMLError:
                params = "{}"
            subs = sorted({s.topic for s in getattr(node, "_subscriptions", [])})
            pubs = sorted({p.topic for p in getattr(node, "_publishers", [])})
            self.add_metadata(f"node:{fqn}", {
                "class": f"{cls.__module__}.{cls.__qualname__}", "name": node.name,
                "namespace": node.namespace, "params": params,
                "subscriptions": json.dumps(subs), "publishers": json.dumps(pubs)})

    # ------------------------------------------------------------------ closing
    def close(self) -> RecordingSummary:
        """Stop the sources, flush and write the summary; returns what was recorded."""
        for detach in self._detach:
            try:
                detach()
            except Exception:  # noqa: BLE001 - a closed transport has nothing left to detach
                pass
        self._detach.clear()
        self._stop.set()
        with self._lock:
            if not self.closed:
                self._writer.close()
                self.closed = True
                if self.bag_dir is not None:
                    self._write_bag_metadata()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        return self.summary()

    def summary(self) -> RecordingSummary:
        w = self._writer
        topics: dict[str, int] = {}
        for (topic, _type), cid in self._channels.items():
            topics[topic] = topics.get(topic, 0) + self._counts[cid]
        total = sum(self._counts.values())
        start = w.start_ns if w.start_ns is not None else w.chunk_start_ns
        end = self._last_ns if total else None
        return RecordingSummary(str(self.path), total, topics, None if start is None else start / 1e9,
                                None if end is None else end / 1e9, self.dropped_untyped)

    def _write_bag_metadata(self) -> None:
        """rosbag2's metadata.yaml for what is on disk now (written atomically)."""
        w = self._writer
        on_disk = w.message_count
        start = w.start_ns or 0
        end = w.end_ns or 0
        counts = w.written_counts
        topics = [{"topic_metadata": {"name": topic, "type": typename, "serialization_format": "cdr",
                                      "offered_qos_profiles": ""},
                   "message_count": counts.get(cid, 0)}
                  for (topic, typename), cid in sorted(self._channels.items(), key=lambda kv: kv[1])]
        info = {"rosbag2_bagfile_information": {
            "version": 5, "storage_identifier": "mcap",
            "duration": {"nanoseconds": max(0, end - start)},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": on_disk, "topics_with_message_count": topics,
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [self.file.name],
            "files": [{"path": self.file.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": max(0, end - start)}, "message_count": on_disk}]}}
        target = self.bag_dir / "metadata.yaml"
        tmp = target.with_suffix(".yaml.tmp")
        tmp.write_text(yaml.safe_dump(info, sort_keys=False))
        os.replace(tmp, target)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _plain(obj: Any) -> Any:
    """Parameters as plain YAML data, keeping mapping keys as they are (a table keyed by
    integers validates back only with integer keys)."""
    import dataclasses
    import enum

    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, enum.Enum):
        return obj.name
    if isinstance(obj, dict):
        return {(k if isinstance(k, (str, int, float, bool)) else str(k)): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    if hasattr(obj, "item"):  # numpy scalars
        return obj.item()
    return str(obj)


class _LateClock:
    """The clock of the context a transport is (or will be) attached to, read at each call:
    a recorder can be attached before the context exists, so that it sees the first message."""

    def __init__(self, transport: Any) -> None:
        self._transport = transport

    def now(self) -> float:
        clock = self._transport.clock
        if clock is None:
            raise BagError("recorder: the transport is not attached to a context yet")
        return clock.now()
