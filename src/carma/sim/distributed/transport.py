"""The lockstep transport: in-process delivery inside a partition, barrier delivery across.

A scenario is cut into *partitions*: ``world`` (the world node, the infrastructure nodes,
the scenario-wide metric collectors) and one per CARMA vehicle (every node whose first
namespace token is the vehicle id: its stack, its simulated operator, its metrics).  A
partition is the unit of placement: it lives whole in one process.

- A message whose subscriber is in the publisher's partition is delivered as by
  :class:`~carma.core.transport.inproc.InprocTransport` (the same object, through the
  executor's ready queue, at once).
- A message whose subscriber is in another partition is serialised (CDR) when published
  and put in the *outbox*.  At the next barrier (the end of a world step) the outboxes of
  every process are merged in one order -- publishing partition (``world`` first, then the
  CARMA vehicles in scenario order), then publish order inside it -- and each message is
  decoded once per process and queued for every subscriber of another partition, in
  subscription order, before anything else runs.

This holds whether every partition is in this process (``carma sim run``) or they are
spread over workers (``carma sim run --workers N``): the order in which a partition's
callbacks run depends only on that partition's own events and the merged barrier batches,
so the in-process run and a distributed run give the same report.

Subscriptions of another partition take effect for cross-partition traffic at the next
barrier (they are announced with the barrier acknowledgement).  A publisher that belongs
to no node (``/rosout``, written by the context) delivers inside its process only.
Services are answered inside the process (the simulated operator calls its own
vehicle's guidance); a call to a service of another process fails as "no server".
"""

from __future__ import annotations

import struct
from typing import Any, Callable, Iterable, Sequence

from carma import msgs
from carma.core.transport.inproc import InprocTransport

__all__ = ["LockstepTransport", "WORLD", "encode_batch", "decode_batch", "batch_order", "Batch"]

WORLD = "world"
"""The partition of every node outside a CARMA vehicle's namespace."""

Batch = list[tuple[int, int, str, bytes]]
"""Cross-partition messages: (publishing partition index, publish sequence, topic, CDR)."""

_ITEM = struct.Struct("<HIHI")  # partition index, sequence, topic length, payload length


def encode_batch(batch: Batch) -> bytes:
    """Frame a batch as bytes: per message the fixed header, the topic (UTF-8), the CDR."""
    parts: list[bytes] = [struct.pack("<I", len(batch))]
    pack = _ITEM.pack
    for pidx, seq, topic, payload in batch:
        raw = topic.encode("utf-8")
        parts.append(pack(pidx, seq, len(raw), len(payload)))
        parts.append(raw)
        parts.append(payload)
    return b"".join(parts)


def decode_batch(data: bytes | memoryview, offset: int = 0) -> Batch:
    """The batch framed by :func:`encode_batch` at ``offset`` of ``data``."""
    view = memoryview(data)
    (count,) = struct.unpack_from("<I", view, offset)
    pos = offset + 4
    unpack = _ITEM.unpack_from
    size = _ITEM.size
    out: Batch = []
    for _ in range(count):
        pidx, seq, tlen, plen = unpack(view, pos)
        pos += size
        topic = bytes(view[pos:pos + tlen]).decode("utf-8")
        pos += tlen
        out.append((pidx, seq, topic, bytes(view[pos:pos + plen])))
        pos += plen
    if pos != len(view):
        raise ValueError(f"lockstep batch: {len(view) - pos} trailing bytes after {count} messages")
    return out


class _Sub:
    __slots__ = ("topic", "deliver", "msg_type", "part")

    def __init__(self, topic: str, deliver: Callable[[Any], None], msg_type: type, part: int) -> None:
        self.topic = topic
        self.deliver = deliver
        self.msg_type = msg_type
        self.part = part


class _Pub:
    __slots__ = ("topic", "part", "local", "cross")

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.part = -1  # unknown until the graph names the node
        self.local: list[Callable[[Any], None]] = []
        self.cross = False


class LockstepTransport:
    """Partition-aware in-process transport with a barrier outbox (see the module docstring).

    ``vehicle_ids`` are every CARMA vehicle of the scenario in scenario order (all of
    them, also in a process that hosts only some): they define the partition indices,
    which order the merged batches."""

    name = "lockstep"

    def __init__(self, vehicle_ids: Sequence[str]) -> None:
        self.partitions: list[str] = [WORLD, *vehicle_ids]
        self._index = {p: i for i, p in enumerate(self.partitions)}
        self._services = InprocTransport()
        self._executor: Any = None
        self.clock: Any = None
        self.taps: list[Callable[[str, Any], None]] = []
        self._subs: dict[str, list[_Sub]] = {}
        self._local: dict[tuple[str, int], list[Callable[[Any], None]]] = {}
        self._pubs: dict[str, list[_Pub]] = {}
        # topic -> partitions subscribing to it anywhere (this process and the others), as
        # of the last barrier: what decides whether a publish goes to the outbox.
        self._subscribed: dict[str, set[int]] = {}
        self._announced: set[tuple[str, int]] = set()  # local (topic, partition) pairs told
        self._fresh: list[_Sub] = []  # subscriptions since the last announcement
        self._last_sub: _Sub | None = None
        self._last_pub: _Pub | None = None
        self._seq = [0] * len(self.partitions)
        self.outbox: Batch = []
        #: Cross-partition messages sent and delivered (counted per process).
        self.sent = 0
        self.delivered = 0
        self.rejected = 0  # payloads that did not decode as the subscriber's type

    # ------------------------------------------------------------------ wiring
    def attach(self, context: Any) -> None:
        self._executor = context.executor
        self.clock = context.clock
        self._services.attach(context)
        context.graph.add_listener(self._graph_changed)

    def partition_of(self, fqn: str) -> int:
        """The partition index of a node: its vehicle's, or ``world``'s."""
        head = fqn.strip("/").split("/", 1)[0]
        return self._index.get(head, 0)

    def _graph_changed(self, event: str, kind: str, node: str, name_and_type: str) -> None:
        if event != "add":
            return
        topic = name_and_type.partition("\t")[0]
        if kind == "publisher" and self._last_pub is not None and self._last_pub.topic == topic:
            pub, self._last_pub = self._last_pub, None
            self._home_pub(pub, self.partition_of(node))
        elif kind == "subscription" and self._last_sub is not None and self._last_sub.topic == topic:
            sub, self._last_sub = self._last_sub, None
            part = self.partition_of(node)
            if part != sub.part:
                self._local_list(topic, sub.part).remove(sub.deliver)
                sub.part = part
                self._local_list(topic, part).append(sub.deliver)

    def _local_list(self, topic: str, part: int) -> list[Callable[[Any], None]]:
        key = (topic, part)
        found = self._local.get(key)
        if found is None:
            found = self._local[key] = []
        return found

    def _home_pub(self, pub: _Pub, part: int) -> None:
        pub.part = part
        pub.local = self._local_list(pub.topic, part)
        pub.cross = bool(self._subscribed.get(pub.topic, set()) - {part})

    def add_tap(self, tap: Callable[[str, Any], None]) -> None:
        self.taps.append(tap)

    def remove_tap(self, tap: Callable[[str, Any], None]) -> None:
        if tap in self.taps:
            self.taps.remove(tap)

    # ------------------------------------------------------------------ topics
    def advertise(self, topic: str, msg_type: type) -> Callable[[Any], None]:
        pub = _Pub(topic)
        self._pubs.setdefault(topic, []).append(pub)
        self._last_pub = pub
        # Until the graph names the node (right after this call) the publisher has no
        # partition; a publisher no node owns (/rosout) keeps its world list, local only.
        pub.local = self._local_list(topic, 0)
        ready_append = self._executor._ready.append
        outbox_append = self.outbox.append
        seqs = self._seq
        serialize = msgs.serialize
        taps = self.taps

        def publish(msg: Any) -> None:
            args = (msg,)
            for deliver in pub.local:
                ready_append((deliver, args))
            if pub.cross:
                part = pub.part
                seq = seqs[part]
                seqs[part] = seq + 1
                outbox_append((part, seq, topic, serialize(msg)))
            if taps:
                for tap in taps:
                    tap(topic, msg)

        return publish

    def unadvertise(self, topic: str, publish: Callable[[Any], None]) -> None:
        pass

    def subscribe(self, topic: str, msg_type: type, deliver: Callable[[Any], None]) -> Any:
        msgs.codec(msg_type)  # compile the decoder now, not at the first barrier
        sub = _Sub(topic, deliver, msg_type, 0)
        self._subs.setdefault(topic, []).append(sub)
        self._local_list(topic, 0).append(deliver)
        self._last_sub = sub
        self._fresh.append(sub)
        return sub

    def unsubscribe(self, topic: str, token: Any) -> None:
        subs = self._subs.get(topic)
        if subs and token in subs:
            subs.remove(token)
            local = self._local_list(topic, token.part)
            if token.deliver in local:
                local.remove(token.deliver)

    # ------------------------------------------------------------------ barrier
    def local_subscriptions(self) -> list[tuple[str, int]]:
        """(topic, partition) pairs subscribed in this process since the last call and not
        announced before; marks them announced.  Sorted, so what a process announces does
        not depend on set order.  (A subscription's partition is final by then: the graph
        event that names its node follows the subscribe call at once.)"""
        fresh = self._fresh
        if not fresh:
            return []
        new = sorted({(s.topic, s.part) for s in fresh} - self._announced)
        fresh.clear()
        self._announced.update(new)
        return new

    def add_subscriptions(self, pairs: Iterable[tuple[str, int]]) -> None:
        """Make (topic, partition) subscriptions known for cross-partition traffic (from
        this process or the others); publishers re-evaluate where their messages go."""
        touched = set()
        for topic, part in pairs:
            parts = self._subscribed.setdefault(topic, set())
            if part not in parts:
                parts.add(part)
                touched.add(topic)
        for topic in touched:
            parts = self._subscribed[topic]
            for pub in self._pubs.get(topic, ()):
                if pub.part >= 0:
                    pub.cross = bool(parts - {pub.part})

    def take_outbox(self) -> Batch:
        """The cross-partition messages published since the last call, in publish order."""
        batch = list(self.outbox)
        self.outbox.clear()
        return batch

    def deliver_batch(self, batch: Batch) -> None:
        """Queue a merged, sorted batch for every local subscriber of another partition
        than the publisher's: one decode per message and type, subscription order."""
        ready_append = self._executor._ready.append
        deserialize = msgs.deserialize
        for pidx, _seq, topic, payload in batch:
            subs = self._subs.get(topic)
            if not subs:
                continue
            decoded: dict[type, tuple[Any]] = {}
            for sub in subs:
                if sub.part == pidx:
                    continue
                args = decoded.get(sub.msg_type)
                if args is None:
                    try:
                        args = decoded[sub.msg_type] = (deserialize(payload, sub.msg_type),)
                    except msgs.MessageError:
                        self.rejected += 1
                        continue
                ready_append((sub.deliver, args))
                self.delivered += 1

    def barrier(self) -> None:
        """One process holds every partition: merge, deliver, announce (``carma sim run``)."""
        batch = self.take_outbox()
        batch.sort(key=batch_order)
        self.sent += len(batch)
        self.deliver_batch(batch)
        self.add_subscriptions(self.local_subscriptions())

    # ------------------------------------------------------------------ services
    def serve(self, name: str, srv_type: Any, handle: Callable[[Any, Callable[[Any], None]], None]) -> Any:
        return self._services.serve(name, srv_type, handle)

    def unserve(self, name: str, token: Any) -> None:
        self._services.unserve(name, token)

    def has_server(self, name: str) -> bool:
        return self._services.has_server(name)

    def request(self, name: str, srv_type: Any, request: Any, on_reply: Callable[[Any], None],
                timeout_s: float) -> None:
        self._services.request(name, srv_type, request, on_reply, timeout_s)

    def close(self) -> None:
        self._services.close()
        self._subs.clear()
        self._local.clear()
        self._pubs.clear()
        self.outbox.clear()


def batch_order(item: tuple[int, int, str, bytes]) -> tuple[int, int]:
    """The merge order of cross-partition messages: publishing partition, then publish order."""
    return item[0], item[1]
