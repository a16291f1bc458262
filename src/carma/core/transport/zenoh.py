"""The Zenoh transport: the same node API across processes and machines.

- Topics are Zenoh key expressions: ``/veh1/guidance/state`` -> ``veh1/guidance/state``
  (optionally under a prefix), payloads are ROS 2 CDR with encoding
  ``application/cdr;<type name>``.
- Services are queryables on the same key space; a request is a ``get`` whose payload is
  the CDR request; the reply is the CDR response or an error reply with the reason.
- The graph is announced as liveliness tokens ``@carma/graph/<kind>/<node>/<name>/<type>``
  ('/' written as '%'), so ``carma node list`` sees every process.

Received samples are queued by the Zenoh callback thread (one deque append, nothing
else under the GIL) and handed to the executor in batches: one executor callback decodes
and delivers every sample queued so far, in the order the callbacks saw them (per topic
that is publish order; Zenoh does not order samples of different key expressions).  Decoding on the executor thread rather than the Zenoh thread keeps the two
threads from fighting over the GIL for every message (measured in
``docs/BENCHMARKS.md``).  Publishers block rather than drop when the link is
congested (``CongestionControl.BLOCK``).

Publishing coalesces: a message published on the executor's thread while it runs (every
node callback) is serialised and kept; the first one of a burst schedules one flush on the
executor, behind whatever is ready, and the flush puts the burst as one Zenoh sample (a
*batch frame*: ``BATCH_MAGIC``, a count, then each CDR payload with its length; a burst of
one goes out as the plain CDR sample).  A batch is put at once when it reaches
``MAX_BATCH_MESSAGES`` or ``MAX_BATCH_BYTES``.  Per topic the order is publish order;
receivers (``subscribe``, ``subscribe_raw``) split frames, so subscribers, the recorder and
the CLI tools see one message per sample as before.  Publishing from another thread, or
from the executor's thread while it does not spin, puts at once.  A CDR payload starts
with a zero byte, so the frame's first byte (0xCB) cannot be mistaken for one.

The default configuration is loopback only: peer mode, multicast and gossip scouting off,
explicit ``tcp/127.0.0.1`` endpoints.  The first process to start listens on the hub port
(7447 by default); later ones listen on an ephemeral port and connect to the hub.
"""

from __future__ import annotations

import json
import re
import struct
import threading
import time
from collections import deque
from typing import Any, Callable

import zenoh

from carma import msgs
from carma.core.errors import EndpointInUse, NoSystemAt, ServiceError, ServiceTimeout, TransportError

__all__ = ["ZenohTransport", "loopback_config", "graph_key", "parse_graph_key", "zenoh_reason", "GRAPH_PREFIX",
           "DEFAULT_HUB", "BATCH_MAGIC", "pack_batch", "split_batch"]

GRAPH_PREFIX = "@carma/graph"
DEFAULT_HUB = "tcp/127.0.0.1:7447"

BATCH_MAGIC = b"\xcbCB1"
"""The first 4 bytes of a batch frame (several CDR payloads of one topic in one sample)."""
MAX_BATCH_MESSAGES = 256
MAX_BATCH_BYTES = 64 * 1024
DRAIN_BUDGET_S = 0.005
"""How long one drain may deliver batch frames before it gives the executor back [s]."""
_U32 = struct.Struct("<I")


def pack_batch(payloads: list[bytes]) -> bytes:
    """A batch frame: ``BATCH_MAGIC``, the count, then each payload's length and bytes."""
    pack = _U32.pack
    parts = [BATCH_MAGIC, pack(len(payloads))]
    for data in payloads:
        parts.append(pack(len(data)))
        parts.append(data)
    return b"".join(parts)


def split_batch(raw: bytes) -> list[memoryview]:
    """The payloads of a batch frame (views into ``raw``); ``ValueError`` when it is cut."""
    view = memoryview(raw)
    (count,) = _U32.unpack_from(view, 4)
    pos = 8
    out = []
    unpack = _U32.unpack_from
    for _ in range(count):
        (n,) = unpack(view, pos)
        pos += 4
        if pos + n > len(view):
            raise ValueError(f"batch frame cut after {len(out)} of {count} payloads")
        out.append(view[pos:pos + n])
        pos += n
    return out


def loopback_config(listen: list[str] | None = None, connect: list[str] | None = None,
                    mode: str = "peer") -> zenoh.Config:
    """A Zenoh config that talks to 127.0.0.1 only: no multicast, no gossip, explicit endpoints."""
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps(listen or []))
    config.insert_json5("connect/endpoints", json.dumps(connect or []))
    if mode == "peer":
        config.insert_json5("listen/exit_on_failure", "true")
    return config


_RUST_SOURCE = re.compile(r"\s*\bat\s+/\S+?\.rs:\d+\.?")


def zenoh_reason(exc: BaseException) -> str:
    """A Zenoh error as one line, without the Rust source locations Zenoh appends."""
    text = _RUST_SOURCE.sub("", str(exc))
    text = " ".join(text.split()).replace("[", "").replace("]", "")
    return text.rstrip(" .!") or type(exc).__name__


def _encode(part: str) -> str:
    return part.replace("/", "%") or "%"


def graph_key(kind: str, node: str, name: str = "", type_: str = "") -> str:
    return "/".join([GRAPH_PREFIX, kind, _encode(node), _encode(name or "-"), _encode(type_ or "-")])


def parse_graph_key(key: str) -> tuple[str, str, str, str]:
    parts = key[len(GRAPH_PREFIX) + 1:].split("/")
    if len(parts) != 4:
        raise ValueError(key)
    kind, node, name, type_ = (p.replace("%", "/") for p in parts)
    return kind, node, "" if name == "-" else name, "" if type_ == "-" else type_


def _open_error(exc: BaseException, listen: list[str], connect: list[str]) -> TransportError:
    reason = zenoh_reason(exc)
    if "in use" in reason.lower():
        taken = next((e for e in listen if e.rsplit(":", 1)[-1] in reason), listen[0] if listen else "?")
        return EndpointInUse(f"{taken} is already in use (another CARMA system is running there?)")
    if connect and "connect" in reason.lower():
        return NoSystemAt(f"nothing answers at {', '.join(connect)}")
    return TransportError(f"zenoh: cannot open session (listen {listen or 'none'}, connect {connect or 'none'}): "
                          f"{reason}")


class ZenohTransport:
    name = "zenoh"

    def __init__(self, *, listen: list[str] | None = None, connect: list[str] | None = None,
                 hub: str | None = DEFAULT_HUB, prefix: str = "", mode: str = "peer",
                 config: zenoh.Config | None = None, batch: bool = True) -> None:
        self.prefix = prefix.strip("/")
        self.batch = batch  # coalesce bursts published on the executor (see the module docstring)
        self._flushers: dict[int, Callable[[], None]] = {}
        self._servers: dict[str, Any] = {}
        self._pubs: dict[str, Any] = {}
        self._subs: dict[int, Any] = {}
        self._tokens: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._executor = None
        self.clock: Any = None
        # tap(topic, msg) on every publish of this process, after the payload is put: what
        # an in-process recorder sees (other processes' topics: subscribe_raw).
        self.taps: list[Callable[[str, Any], None]] = []
        self._closed = False
        # Samples received on Zenoh threads, waiting for the executor: (handle, sample).
        self._pending: deque[tuple[Callable[[Any], None], Any]] = deque()
        self._drain_posted = False
        self.rejected_samples = 0  # payloads that did not decode as the subscribed type
        self.session = self._open(config, listen, connect, hub, mode)

    @staticmethod
    def _open(config, listen, connect, hub, mode) -> zenoh.Session:
        """Open the session.  Errors are one line: :class:`EndpointInUse` when a listen
        endpoint is taken, :class:`NoSystemAt` when a client finds nothing to connect to."""
        if config is not None:
            try:
                return zenoh.open(config)
            except zenoh.ZError as exc:
                raise TransportError(f"zenoh: cannot open session: {zenoh_reason(exc)}") from None
        if listen is not None or connect is not None or hub is None or mode != "peer":
            try:
                return zenoh.open(loopback_config(listen, connect, mode))
            except zenoh.ZError as exc:
                raise _open_error(exc, listen or [], connect or []) from None
        try:  # become the hub ...
            return zenoh.open(loopback_config([hub], [], mode))
        except zenoh.ZError:
            pass
        try:  # ... or join it
            return zenoh.open(loopback_config(["tcp/127.0.0.1:0"], [hub], mode))
        except zenoh.ZError as exc:
            raise TransportError(f"zenoh: cannot listen on or connect to {hub}: {zenoh_reason(exc)}") from None

    def attach(self, context: Any) -> None:
        self._executor = context.executor
        self.clock = context.clock
        context.graph.add_listener(self._graph_changed)

    def add_tap(self, tap: Callable[[str, Any], None]) -> None:
        """See every message this process publishes: ``tap(topic, msg)`` at publish time."""
        self.taps.append(tap)

    def remove_tap(self, tap: Callable[[str, Any], None]) -> None:
        if tap in self.taps:
            self.taps.remove(tap)

    def key(self, name: str) -> str:
        key = name.strip("/")
        return f"{self.prefix}/{key}" if self.prefix else key

    # ------------------------------------------------------------------ graph
    def _graph_changed(self, event: str, kind: str, node: str, name_and_type: str) -> None:
        name, _, type_ = name_and_type.partition("\t")
        key = graph_key(kind, node, "" if kind == "node" else name, type_)
        with self._lock:
            if event == "add" and key not in self._tokens and not self._closed:
                self._tokens[key] = self.session.liveliness().declare_token(key)
            elif event == "remove":
                token = self._tokens.pop(key, None)
                if token is not None:
                    token.undeclare()

    def graph_snapshot(self, timeout_s: float = 1.0) -> list[tuple[str, str, str, str]]:
        """Every (kind, node, name, type) announced by any process."""
        entries = []
        for reply in self.session.liveliness().get(f"{GRAPH_PREFIX}/**", timeout=timeout_s):
            if reply.ok is not None:
                try:
                    entries.append(parse_graph_key(str(reply.ok.key_expr)))
                except ValueError:
                    continue
        return sorted(set(entries))

    # ------------------------------------------------------------------ topics
    def advertise(self, topic: str, msg_type: type) -> Callable[[Any], None]:
        typename = msgs.typename_of(msg_type)
        publisher = self.session.declare_publisher(
            self.key(topic), encoding=zenoh.Encoding.APPLICATION_CDR.with_schema(typename),
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        put = publisher.put
        serialize = msgs.serialize
        taps = self.taps
        if not self.batch or self._executor is None:  # a tool's bare session: no executor to flush on
            def publish(msg: Any) -> None:
                put(serialize(msg))
                if taps:
                    for tap in taps:
                        tap(topic, msg)

            self._pubs[id(publish)] = publisher
            return publish
        executor = self._executor
        call_soon = executor.call_soon
        # A real-time executor says which thread spins it; a simulated one is only ever
        # driven from the thread that builds and spins it.
        has_owner = hasattr(executor, "_owner")
        current_thread = threading.current_thread
        pending: list[bytes] = []
        size = [0]

        def flush() -> None:
            if not pending:
                return
            if len(pending) == 1:
                put(pending[0])
            else:
                put(pack_batch(pending))
            pending.clear()
            size[0] = 0

        def publish(msg: Any) -> None:
            data = serialize(msg)
            if has_owner and executor._owner is not current_thread():
                put(data)  # not inside a callback of the spinning executor: at once
            else:
                pending.append(data)
                if len(pending) == 1:
                    size[0] = len(data)
                    call_soon(flush)
                else:
                    size[0] += len(data)
                    if len(pending) >= MAX_BATCH_MESSAGES or size[0] >= MAX_BATCH_BYTES:
                        flush()
            if taps:
                for tap in taps:
                    tap(topic, msg)

        self._pubs[id(publish)] = publisher
        self._flushers[id(publish)] = flush
        return publish

    def flush(self) -> None:
        """Put every burst still held (``close`` and ``unadvertise`` do it too)."""
        for flush in list(self._flushers.values()):
            flush()

    def unadvertise(self, topic: str, publish: Callable[[Any], None]) -> None:
        flush = self._flushers.pop(id(publish), None)
        if flush is not None:
            flush()
        publisher = self._pubs.pop(id(publish), None)
        if publisher is not None:
            publisher.undeclare()

    def subscribe(self, topic: str, msg_type: type, deliver: Callable[[Any], None]) -> Any:
        deserialize = msgs.deserialize
        msgs.codec(msg_type)  # compile the decoder now, not on the first sample

        report = self._executor.error_handler

        def handle(sample: zenoh.Sample) -> None:  # on the executor
            raw = sample.payload.to_bytes()
            if raw[:4] != BATCH_MAGIC:
                try:
                    msg = deserialize(raw, msg_type)
                except msgs.MessageError:
                    self.rejected_samples += 1  # a foreign or corrupt payload never reaches node code
                    return
                deliver(msg)
                return
            try:
                parts = split_batch(raw)
            except (ValueError, struct.error):
                self.rejected_samples += 1
                return 0
            for part in parts:
                try:
                    msg = deserialize(part, msg_type)
                except msgs.MessageError:
                    self.rejected_samples += 1
                    continue
                try:
                    deliver(msg)
                except Exception as exc:  # one callback's error never drops the rest of the batch
                    report(exc, deliver)
            return len(parts)

        handle.__wrapped__ = deliver  # type: ignore[attr-defined]  # what errors are reported against
        pending_append = self._pending.append
        post = self._executor.call_soon_threadsafe
        drain = self._drain

        def on_sample(sample: zenoh.Sample) -> None:  # on a Zenoh thread: keep it minimal
            pending_append((handle, sample))
            if not self._drain_posted:
                self._drain_posted = True
                post(drain)

        subscriber = self.session.declare_subscriber(self.key(topic), on_sample)
        token = id(subscriber)
        self._subs[token] = subscriber
        return token

    def _drain(self) -> None:
        """On the executor: handle the samples queued when this batch started, in arrival
        order.  Samples that arrive meanwhile go to the next batch, posted behind whatever
        else is ready, so a busy topic cannot starve timers."""
        pending = self._pending
        popleft = pending.popleft
        report = self._executor.error_handler
        clock = time.perf_counter
        t_end = clock() + DRAIN_BUDGET_S
        for _ in range(len(pending)):
            handle, sample = popleft()
            try:
                n = handle(sample)
            except Exception as exc:  # a node callback never stops the other deliveries
                report(exc, getattr(handle, "__wrapped__", handle))
                n = 1
            if n and n > 1:
                # After a batch frame, let the Zenoh thread in (it needs the GIL to queue the
                # next samples), and give the executor back when the budget is spent: the rest
                # waits for the next batch, behind the timers.
                time.sleep(0)
                if clock() > t_end:
                    break
        self._drain_posted = False
        if pending and not self._drain_posted:
            self._drain_posted = True
            self._executor.call_soon_threadsafe(self._drain)

    def subscribe_raw(self, key_expr: str, on_sample: Callable[[str, bytes, str], None]) -> Any:
        """For tools: ``on_sample(key, payload, encoding)`` on a Zenoh thread."""
        def handler(sample: zenoh.Sample) -> None:
            raw = sample.payload.to_bytes()
            key, encoding = str(sample.key_expr), str(sample.encoding)
            if raw[:4] != BATCH_MAGIC:
                on_sample(key, raw, encoding)
                return
            try:
                parts = split_batch(raw)
            except (ValueError, struct.error):
                return
            for part in parts:
                on_sample(key, bytes(part), encoding)
        subscriber = self.session.declare_subscriber(key_expr, handler)
        self._subs[id(subscriber)] = subscriber
        return id(subscriber)

    def unsubscribe(self, topic: str, token: Any) -> None:
        subscriber = self._subs.pop(token, None)
        if subscriber is not None:
            subscriber.undeclare()

    # ------------------------------------------------------------------ services
    def serve(self, name: str, srv_type: Any, handle: Callable[[Any, Callable[[Any], None]], None]) -> Any:
        post = self._executor.call_soon_threadsafe
        request_type = msgs.typename_of(srv_type.Request)

        def on_query(query: zenoh.Query) -> None:
            payload = query.payload
            try:
                request = msgs.deserialize(payload.to_bytes() if payload is not None else b"", request_type)
            except msgs.MessageError as exc:
                query.reply_err(f"bad request: {exc}")
                query.drop()
                return

            def reply(response: Any) -> None:
                try:
                    if isinstance(response, BaseException):
                        query.reply_err(str(response))
                    else:
                        query.reply(query.key_expr, msgs.serialize(response))
                finally:
                    query.drop()

            post(handle, request, reply)

        queryable = self.session.declare_queryable(self.key(name), on_query)
        self._servers[name] = queryable
        return queryable

    def unserve(self, name: str, token: Any) -> None:
        if self._servers.get(name) is token:
            del self._servers[name]
            token.undeclare()

    def has_server(self, name: str) -> bool:
        if name in self._servers:
            return True
        return any(kind == "service" and n == name for kind, _node, n, _t in self.graph_snapshot(0.3))

    def request(self, name: str, srv_type: Any, request: Any, on_reply: Callable[[Any], None],
                timeout_s: float) -> None:
        post = self._executor.call_soon_threadsafe
        response_type = msgs.typename_of(srv_type.Response)
        state = {"done": False}
        lock = threading.Lock()

        def finish(result: Any) -> None:
            with lock:
                if state["done"]:
                    return
                state["done"] = True
            post(on_reply, result)

        def on_answer(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                try:
                    finish(msgs.deserialize(reply.ok.payload.to_bytes(), response_type))
                except msgs.MessageError as exc:
                    finish(ServiceError(f"service {name}: bad response: {exc}"))
            else:
                finish(ServiceError(f"service {name}: {reply.err.payload.to_string()}"))

        def on_end() -> None:
            finish(ServiceTimeout(f"service {name}: no response within {timeout_s:g} s"))

        self.session.get(
            self.key(name), zenoh.handlers.Callback(on_answer, on_end),
            payload=msgs.serialize(request), timeout=timeout_s,
            target=zenoh.QueryTarget.BEST_MATCHING,
        )

    # ------------------------------------------------------------------ teardown
    def close(self) -> None:
        try:
            self.flush()  # what the last callbacks published still goes out
        except zenoh.ZError:
            pass
        with self._lock:
            if self._closed:
                return
            self._closed = True
            tokens = list(self._tokens.values())
            self._tokens.clear()
        for token in tokens:
            token.undeclare()
        for item in list(self._subs.values()) + list(self._pubs.values()) + list(self._servers.values()):
            try:
                item.undeclare()
            except zenoh.ZError:
                pass
        self._subs.clear()
        self._pubs.clear()
        self._servers.clear()
        self.session.close()
