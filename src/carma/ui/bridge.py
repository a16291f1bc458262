"""The bridge: rosbridge operations carried out on a running context.

One :class:`Bridge` serves every client of a server.  It lives on the context's executor
thread, which owns the nodes: :meth:`Bridge.connect`, :meth:`Bridge.handle` and
:meth:`Bridge.disconnect` must run there (the websocket server hands them over with the
executor's ``call_soon_threadsafe``; tests call them directly on a simulated context).
It talks to the platform only through its own node (``/ui/rosbridge``): subscriptions,
publishers and service clients made on demand, shared by every client that needs them,
destroyed when the last one is done.

A client is anything with ``send(text)`` that never blocks (:class:`ClientLink`); the
server's connections queue frames for their websocket with a bounded queue.  A message is
converted to its JSON form (:func:`carma.msgs.to_dict`) and its frame encoded once, whatever
the number of clients, and only when some client is sent it (a throttled stream keeps the
message, not its frame, while it waits).

The bridge bounds its own cost: it spends at most ``max_busy_fraction`` (25 %) of each
second of wall time streaming on the executor thread; beyond that, new messages of periodic
topics (those the platform's topic table lists with a rate) are shed until the next second
and counted (``stats.shed``); events (alerts, instructions, plans) are always sent.

Roles (:mod:`carma.ui.auth`): an observer may subscribe and call read-only services; an
operator, after ``auth``, may also advertise, publish and call every service.  A refused,
malformed or failing operation is answered with a status message (level ``error``, the
op's ``id``, the reason naming the op, topic or service and the field) and changes
nothing; a refused or failed ``call_service`` is also answered with a ``service_response``
whose ``result`` is false and whose ``values`` is the reason, so that a client waiting on
the call (roslibpy's ``Service.call``) gets its errback at once instead of a time-out.

``subscribe`` options: ``throttle_rate`` is the least time [ms] between two messages of the
topic to that client; messages that arrive sooner wait in a buffer of ``queue_length``
(at least 1: the newest message is always delivered when the throttle window opens, older
ones beyond the buffer are dropped).  Several subscriptions of one client to one topic
(distinct ``id``) share one stream with the smallest throttle rate and the largest queue, as
in rosbridge; ``unsubscribe`` with an ``id`` ends that one, without one every one.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from carma import msgs
from carma.msgs import topics as topic_table
from carma.core.errors import ConfigError, ServiceError
from carma.core.node import Node
from carma.errors import CarmaError
from carma.ui import protocol as P
from carma.ui.auth import Authenticator, Role, is_read_only_service
from carma.ui.rosapi import GraphView, LocalGraphView, Rosapi, RosapiError

__all__ = ["Bridge", "BridgeNode", "ClientLink", "BridgeStats"]

_log = logging.getLogger("carma.ui.bridge")

_NO_ID = object()  # key of a subscription made without an id


class ClientLink(Protocol):
    """One connected client as the bridge sees it."""

    #: A short name for logs and status texts (``127.0.0.1:53412``).
    peer: str
    #: The status level the client asked for (the bridge sets it; the server reads it).
    status_level: str

    def send(self, text: str) -> None:
        """Queue one frame for the client; thread-safe, never blocks."""


class BridgeNode(Node):
    """The bridge's node: the subscriptions, publishers and service clients of its clients.
    ``shutdown_hooks`` run when the node shuts down (the context's end stops the server)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.shutdown_hooks: list[Callable[[], None]] = []

    def on_shutdown(self) -> None:
        for hook in self.shutdown_hooks:
            hook()

    def destroy_publisher(self, pub: Any) -> None:
        if pub in self._publishers:
            self._publishers.remove(pub)
            self.context.transport.unadvertise(pub.topic, pub._publish)
            self.context.graph.remove_endpoint("publisher", self.fqn, pub.topic)


@dataclass
class BridgeStats:
    """Counts since start-up (for the run report and ``carma ui``'s exit line)."""

    clients_connected: int = 0
    clients_total: int = 0
    ops: dict[str, int] = field(default_factory=dict)
    errors: int = 0
    refused: int = 0
    messages_sent: int = 0
    service_calls: int = 0
    authenticated: int = 0
    #: Messages of periodic topics not sent because the bridge was over its time budget.
    shed: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {"clients_connected": self.clients_connected, "clients_total": self.clients_total,
                "ops": dict(sorted(self.ops.items())), "errors": self.errors, "refused": self.refused,
                "messages_sent": self.messages_sent, "service_calls": self.service_calls,
                "authenticated": self.authenticated, "shed": self.shed}


class _Client:
    __slots__ = ("link", "role", "subs", "adverts", "calls_pending", "closed")

    def __init__(self, link: ClientLink) -> None:
        self.link = link
        self.role = Role.OBSERVER
        self.subs: dict[str, _ClientSub] = {}
        self.adverts: set[str] = set()
        self.calls_pending = 0
        self.closed = False


class _ClientSub:
    """One client's stream of one topic: its subscription ids, throttle and buffer.  The
    buffer holds messages, not frames: a message that waits is converted only if it is sent."""

    __slots__ = ("client", "ids", "throttle_s", "queue_length", "last_sent_s", "pending", "timer", "tap",
                 "bridge")

    def __init__(self, bridge: "Bridge", tap: "_Tap", client: _Client) -> None:
        self.bridge = bridge
        self.tap = tap
        self.client = client
        self.ids: dict[Any, tuple[int, int]] = {}
        self.throttle_s = 0.0
        self.queue_length = 1
        self.last_sent_s = -float("inf")
        self.pending: deque[Any] = deque(maxlen=1)
        self.timer: Any = None

    def update(self) -> None:
        throttle_ms = min(t for t, _ in self.ids.values())
        queue = max(q for _, q in self.ids.values())
        self.throttle_s = throttle_ms / 1000.0
        self.queue_length = max(1, queue)
        if self.pending.maxlen != self.queue_length:
            self.pending = deque(self.pending, maxlen=self.queue_length)

    def offer(self, msg: Any, now: float) -> None:
        if self.throttle_s <= 0.0:
            self.bridge._deliver(self.client, self.tap.frame(msg))
            return
        if not self.pending and now - self.last_sent_s >= self.throttle_s:
            self.last_sent_s = now
            self.bridge._deliver(self.client, self.tap.frame(msg))
            return
        self.pending.append(msg)
        if self.timer is None:
            delay = max(0.0, self.last_sent_s + self.throttle_s - now)
            self.timer = self.bridge.node.context.executor.call_later(delay, self.flush)

    def flush(self) -> None:
        self.timer = None
        if self.client.closed or not self.pending:
            return
        self.last_sent_s = self.bridge.node.now()
        t0 = time.perf_counter()
        self.bridge._deliver(self.client, self.tap.frame(self.pending.popleft()))
        self.bridge._busy_s += time.perf_counter() - t0
        if self.pending:
            self.timer = self.bridge.node.context.executor.call_later(self.throttle_s, self.flush)

    def cancel(self) -> None:
        if self.timer is not None:
            self.timer.cancel()
            self.timer = None
        self.pending.clear()


class _Tap:
    """The bridge's one subscription to a topic, shared by every client streaming it.  The
    frame of the latest message is kept, so each message is converted once."""

    __slots__ = ("topic", "type_name", "subscription", "clients", "periodic", "_msg", "_frame")

    def __init__(self, topic: str, type_name: str) -> None:
        self.topic = topic
        self.type_name = type_name
        self.periodic = _is_periodic(topic)
        self.subscription: Any = None
        self.clients: dict[int, _ClientSub] = {}
        self._msg: Any = None
        self._frame = ""

    def frame(self, msg: Any) -> str:
        if msg is not self._msg:
            self._frame = P.publish_frame(self.topic, msgs.to_dict(msg))
            self._msg = msg
        return self._frame


class _Advert:
    __slots__ = ("type_name", "msg_type", "publisher", "clients")

    def __init__(self, type_name: str, msg_type: type, publisher: Any) -> None:
        self.type_name = type_name
        self.msg_type = msg_type
        self.publisher = publisher
        self.clients: set[int] = set()


class Bridge:
    """rosbridge operations over one context (see the module docstring)."""

    def __init__(self, ctx: Any, authenticator: Authenticator, *, graph: GraphView | None = None,
                 name: str = "rosbridge", namespace: str = "/ui", service_timeout_s: float = 5.0,
                 max_calls_per_client: int = 64, max_topics_per_client: int = 1000,
                 max_busy_fraction: float = 0.25) -> None:
        if not service_timeout_s > 0:
            raise ConfigError(f"ui service_timeout_s: must be > 0 s, got {service_timeout_s!r}")
        if not 0.0 < max_busy_fraction <= 1.0:
            raise ConfigError(f"ui max_busy_fraction: must be in (0, 1], got {max_busy_fraction!r}")
        for option, value in (("max_calls_per_client", max_calls_per_client),
                              ("max_topics_per_client", max_topics_per_client)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"ui {option}: must be a positive integer, got {value!r}")
        self.ctx = ctx
        self.auth = authenticator
        self.node: BridgeNode = ctx.add_node(BridgeNode, name, namespace)
        #: What the bridge knows of the system: the context's own graph, or (``carma ui
        #: --connect``) the graph every process announces over Zenoh.
        self.graph = graph if graph is not None else LocalGraphView(ctx.graph)
        self.rosapi = Rosapi(self.graph, ctx.clock.now)
        self.service_timeout_s = float(service_timeout_s)
        self.max_calls_per_client = int(max_calls_per_client)
        self.max_topics_per_client = int(max_topics_per_client)
        self.stats = BridgeStats()
        self._clients: dict[int, _Client] = {}
        self._taps: dict[str, _Tap] = {}
        self._adverts: dict[str, _Advert] = {}
        self._service_clients: dict[str, Any] = {}
        #: The executor time [s] the bridge may spend streaming per second of wall time;
        #: beyond it, new messages of periodic topics are shed (events are always sent).
        self.busy_budget_s = float(max_busy_fraction)
        self._window_end = 0.0
        self._busy_s = 0.0
        self._shedding = False

    # ------------------------------------------------------------------ clients
    def connect(self, link: ClientLink) -> None:
        self._clients[id(link)] = _Client(link)
        self.stats.clients_connected += 1
        self.stats.clients_total += 1

    def disconnect(self, link: ClientLink) -> None:
        client = self._clients.pop(id(link), None)
        if client is None:
            return
        client.closed = True
        self.stats.clients_connected -= 1
        for topic in list(client.subs):
            self._drop_stream(client, topic)
        for topic in list(client.adverts):
            self._drop_advert(client, topic)

    def role_of(self, link: ClientLink) -> Role | None:
        client = self._clients.get(id(link))
        return client.role if client is not None else None

    def close(self) -> None:
        """Disconnect every client (the server is stopping)."""
        for client in list(self._clients.values()):
            self.disconnect(client.link)

    # ------------------------------------------------------------------ operations
    def handle(self, link: ClientLink, obj: dict) -> None:
        """Carry out one decoded frame of ``link``'s."""
        client = self._clients.get(id(link))
        if client is None:
            return
        try:
            op = P.parse_op(obj)
        except P.ProtocolError as exc:
            self._error(client, str(exc), exc.op_id)
            return
        kind = op.op if isinstance(op, P.Unsupported) else _OP_NAMES[type(op)]
        self.stats.ops[kind] = self.stats.ops.get(kind, 0) + 1
        try:
            self._HANDLERS[type(op)](self, client, op)
        except _Refused as exc:
            self.stats.refused += 1
            self._error(client, str(exc), op.id)
            if isinstance(op, P.CallService):
                self._deliver(client, P.service_response_frame(op.service, op.id, str(exc), False))
        except CarmaError as exc:  # bad names, message fields, types: one line naming what and where
            self._fail(client, op, _op_text(op, str(exc)))
        except Exception as exc:  # noqa: BLE001 - a bug here must not become a platform callback error
            _log.exception("ui bridge: %s from %s failed", kind, client.link.peer)
            self._fail(client, op, _op_text(op, f"internal error {type(exc).__name__}: {exc}"))

    def _fail(self, client: _Client, op: P.Op, text: str) -> None:
        self._error(client, text, op.id)
        if isinstance(op, P.CallService):
            self._deliver(client, P.service_response_frame(op.service, op.id, text, False))

    def protocol_error(self, link: ClientLink, exc: P.ProtocolError) -> None:
        """Count a frame the server could not decode (the server answers it itself)."""
        self.stats.errors += 1

    # -------------------------------------------------------------- topics
    def _topic_type(self, topic: str) -> str:
        return self.graph.topics().get(topic, "")

    def _subscribe(self, client: _Client, op: P.Subscribe) -> None:
        known = self._topic_type(op.topic)
        type_name = _full_type(op.type, "msg") if op.type else known
        if not type_name:
            raise CarmaError(f"topic {op.topic} is unknown and no 'type' was given (see /rosapi/topics)")
        if known and type_name != known:
            raise CarmaError(f"topic {op.topic} has type {known}, not {type_name}")
        msgs.get_type(type_name)  # an unknown type raises, naming it
        tap = self._taps.get(op.topic)
        if tap is not None and tap.type_name != type_name:
            raise CarmaError(f"topic {op.topic} is streamed with type {tap.type_name}, not {type_name}")
        if op.topic not in client.subs and len(client.subs) >= self.max_topics_per_client:
            raise _Refused(f"subscribe {op.topic}: this client already streams {len(client.subs)} topics "
                           f"(limit {self.max_topics_per_client})")
        if tap is None:
            tap = _Tap(op.topic, type_name)
            msg_type = msgs.get_type(type_name)
            tap.subscription = self.node.create_subscription(
                msg_type, op.topic, lambda msg, _tap=tap: self._on_message(_tap, msg))
            self._taps[op.topic] = tap
        stream = tap.clients.get(id(client))
        if stream is None:
            stream = tap.clients[id(client)] = _ClientSub(self, tap, client)
            client.subs[op.topic] = stream
        stream.ids[_NO_ID if op.id is None else op.id] = (op.throttle_rate_ms, op.queue_length)
        stream.update()

    def _unsubscribe(self, client: _Client, op: P.Unsubscribe) -> None:
        stream = client.subs.get(op.topic)
        if stream is None:
            raise CarmaError(f"not subscribed to {op.topic}")
        key = _NO_ID if op.id is None else op.id
        if op.id is not None and key in stream.ids and len(stream.ids) > 1:
            del stream.ids[key]
            stream.update()
            return
        self._drop_stream(client, op.topic)

    def _drop_stream(self, client: _Client, topic: str) -> None:
        stream = client.subs.pop(topic, None)
        if stream is not None:
            stream.cancel()
        tap = self._taps.get(topic)
        if tap is None:
            return
        tap.clients.pop(id(client), None)
        if not tap.clients:
            tap._msg = None
            self.node.destroy_subscription(tap.subscription)
            del self._taps[topic]

    def _on_message(self, tap: _Tap, msg: Any) -> None:
        if not tap.clients:
            return
        t0 = time.perf_counter()
        if t0 >= self._window_end:
            self._window_end, self._busy_s, self._shedding = t0 + 1.0, 0.0, False
        elif tap.periodic and self._busy_s > self.busy_budget_s:
            self.stats.shed += 1
            if not self._shedding:
                self._shedding = True
                _log.warning("ui bridge over its budget (%.0f ms of executor time per second): shedding "
                             "periodic messages for the rest of the second (%d so far)",
                             self.busy_budget_s * 1000, self.stats.shed)
            return
        now = self.node.now()
        for stream in list(tap.clients.values()):
            stream.offer(msg, now)
        self._busy_s += time.perf_counter() - t0

    def _deliver(self, client: _Client, frame: str) -> None:
        if not client.closed:
            self.stats.messages_sent += 1
            client.link.send(frame)

    # -------------------------------------------------------------- publishing
    def _advertise(self, client: _Client, op: P.Advertise) -> None:
        self._require_operator(client, f"advertise {op.topic}")
        type_name = _full_type(op.type, "msg")
        self._ensure_advert(client, op.topic, type_name)

    def _ensure_advert(self, client: _Client, topic: str, type_name: str) -> _Advert:
        msg_type = msgs.get_type(type_name)
        known = self._topic_type(topic)
        if known and known != type_name:
            raise CarmaError(f"topic {topic} has type {known}, not {type_name}")
        advert = self._adverts.get(topic)
        if advert is None:
            advert = _Advert(type_name, msg_type, self.node.create_publisher(msg_type, topic))
            self._adverts[topic] = advert
        advert.clients.add(id(client))
        client.adverts.add(topic)
        return advert

    def _unadvertise(self, client: _Client, op: P.Unadvertise) -> None:
        if op.topic not in client.adverts:
            raise CarmaError(f"{op.topic} is not advertised by this client")
        self._drop_advert(client, op.topic)

    def _drop_advert(self, client: _Client, topic: str) -> None:
        client.adverts.discard(topic)
        advert = self._adverts.get(topic)
        if advert is None:
            return
        advert.clients.discard(id(client))
        if not advert.clients:
            self.node.destroy_publisher(advert.publisher)
            del self._adverts[topic]

    def _publish(self, client: _Client, op: P.Publish) -> None:
        self._require_operator(client, f"publish on {op.topic}")
        advert = self._adverts.get(op.topic) if op.topic in client.adverts else None
        if advert is None:
            known = self._topic_type(op.topic)
            if not known:
                raise CarmaError(f"topic {op.topic} is neither advertised by this client nor known "
                                 f"(advertise it with its type first)")
            msg = _from_json(known, op.msg, "msg")  # checked before anything is advertised
            advert = self._ensure_advert(client, op.topic, known)
        else:
            msg = _from_json(advert.msg_type, op.msg, "msg")
        advert.publisher.publish(msg)

    # -------------------------------------------------------------- services
    def _call_service(self, client: _Client, op: P.CallService) -> None:
        self.stats.service_calls += 1
        if self.rosapi.provides(op.service):
            self._check_type(op, self.rosapi.service_type(op.service))
            try:
                values = self.rosapi.call(op.service, op.args)
            except RosapiError as exc:
                raise CarmaError(str(exc)) from None
            self._deliver(client, P.service_response_frame(op.service, op.id, values, True))
            return
        type_name = self.graph.services().get(op.service)
        if not type_name:
            raise CarmaError(f"no service {op.service} (see /rosapi/services)")
        self._check_type(op, type_name)
        if not is_read_only_service(type_name):
            self._require_operator(client, f"call {op.service} ({type_name})")
        if client.calls_pending >= self.max_calls_per_client:
            raise _Refused(f"call_service {op.service}: {client.calls_pending} calls of this client are "
                           f"still pending (limit {self.max_calls_per_client})")
        srv = msgs.get_service(type_name)
        args = op.args
        if isinstance(args, list):
            fields = [f.name for f in _dataclass_fields(srv.Request)]
            if len(args) > len(fields):
                raise CarmaError(f"{type_name} takes {len(fields)} argument(s), got {len(args)}")
            args = dict(zip(fields, args))
        request = _from_json(srv.Request, args, "args")
        caller = self._service_clients.get(op.service)
        if caller is None or caller.srv_type is not srv:
            caller = self._service_clients[op.service] = self.node.create_client(srv, op.service)
        client.calls_pending += 1
        future = caller.call_async(request, op.timeout_s or self.service_timeout_s)
        future.add_done_callback(lambda f: self._service_done(client, op, f))

    def _service_done(self, client: _Client, op: P.CallService, future: Any) -> None:
        client.calls_pending -= 1
        if client.closed:
            return
        error = future.exception()
        if error is None:
            try:
                values = msgs.to_dict(future.result())
            except CarmaError as exc:
                error = exc
        if error is not None:
            text = str(error) if isinstance(error, (ServiceError, CarmaError)) else f"{type(error).__name__}: {error}"
            self._deliver(client, P.service_response_frame(op.service, op.id, text, False))
            return
        self._deliver(client, P.service_response_frame(op.service, op.id, values, True))

    def _check_type(self, op: P.CallService, type_name: str) -> None:
        if op.type and _full_type(op.type, "srv") != type_name:
            raise CarmaError(f"service {op.service} has type {type_name}, not {op.type}")

    def _service_response(self, client: _Client, op: P.ServiceResponse) -> None:
        raise CarmaError("no call is pending for a client-provided service: clients cannot provide "
                         "services through this bridge")

    # -------------------------------------------------------------- session ops
    def _auth(self, client: _Client, op: P.Auth) -> None:
        role, reason = self.auth.check(op)
        if role is None:
            raise _Refused(reason)
        client.role = role
        if role is Role.OPERATOR:
            self.stats.authenticated += 1
        _log.info("%s: authenticated as %s (%s)", client.link.peer, role.value, reason)
        self._status(client, "info", f"auth: {role.value} ({reason})", op.id)

    def _set_level(self, client: _Client, op: P.SetLevel) -> None:
        client.link.status_level = op.level

    def _unsupported(self, client: _Client, op: P.Unsupported) -> None:
        raise CarmaError(f"not supported: {op.reason}")

    def _require_operator(self, client: _Client, what: str) -> None:
        if client.role is not Role.OPERATOR:
            raise _Refused(f"{what} refused: observers may only subscribe and call read-only services; "
                           f"authenticate with the operator token (op 'auth') first")

    # -------------------------------------------------------------- status
    def _status(self, client: _Client, level: str, text: str, op_id: Any = None) -> None:
        wanted = client.link.status_level
        if wanted == "none" or P.STATUS_LEVELS.index(level) > P.STATUS_LEVELS.index(wanted):
            return
        self._deliver(client, P.status_frame(level, text, op_id))

    def _error(self, client: _Client, text: str, op_id: Any = None) -> None:
        self.stats.errors += 1
        self._status(client, "error", text, op_id)

    _HANDLERS: dict[type, Callable[..., None]] = {
        P.Subscribe: _subscribe, P.Unsubscribe: _unsubscribe, P.Advertise: _advertise,
        P.Unadvertise: _unadvertise, P.Publish: _publish, P.CallService: _call_service,
        P.ServiceResponse: _service_response, P.Auth: _auth, P.SetLevel: _set_level,
        P.Unsupported: _unsupported,
    }


class _Refused(CarmaError):
    """An operation the client's role does not allow (counted apart from errors)."""


_OP_NAMES = {P.Subscribe: "subscribe", P.Unsubscribe: "unsubscribe", P.Advertise: "advertise",
             P.Unadvertise: "unadvertise", P.Publish: "publish", P.CallService: "call_service",
             P.ServiceResponse: "service_response", P.Auth: "auth", P.SetLevel: "set_level"}


def _op_text(op: P.Op, text: str) -> str:
    """Prefix an error with the op and its topic or service, unless it already names them."""
    name = op.op if isinstance(op, P.Unsupported) else _OP_NAMES[type(op)]
    target = getattr(op, "topic", None) or getattr(op, "service", None) or ""
    prefix = f"{name} {target}".strip()
    return text if text.startswith(prefix) else f"{prefix}: {text}"


def _is_periodic(topic: str) -> bool:
    """True for a topic the platform's topic table lists with a rate (a stream whose next
    message replaces this one); events (rate 0) and topics outside the table are not."""
    parts = topic.strip("/").split("/", 1)
    for name in (topic, parts[1] if len(parts) == 2 else ""):
        try:
            return topic_table.by_name(name).rate_hz > 0.0
        except KeyError:
            continue
    return False


def _full_type(name: str, kind: str) -> str:
    """``pkg/Name`` -> ``pkg/<kind>/Name``; full names pass unchanged."""
    parts = name.split("/")
    if len(parts) == 2 and all(parts):
        return f"{parts[0]}/{kind}/{parts[1]}"
    return name


def _from_json(msg_type: Any, data: dict, where: str) -> Any:
    """``from_dict`` with errors that name the op's field: ``msg.speed_mps: expected a number``."""
    try:
        return msgs.from_dict(msg_type, data, path=f"{where}.")
    except msgs.MessageError as exc:
        text = str(exc)
        if text.startswith(f"{where}.:"):
            text = where + text[len(where) + 1:]
        raise msgs.MessageError(text) from None


def _dataclass_fields(cls: type):
    import dataclasses
    return dataclasses.fields(cls)
