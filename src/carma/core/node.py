"""Nodes: publishers, subscriptions, services, clients, timers, parameters and a logger,
with an explicit lifecycle.

Lifecycle (after rclpy's managed nodes)::

    unconfigured --configure--> inactive --activate--> active
         ^                        |  ^                   |
         +-------cleanup----------+  +----deactivate-----+
    any state --shutdown--> finalized        (shutdown is idempotent)

Entities are created in :meth:`Node.on_configure`.  Subscriptions and timers deliver only
while the node is active; a publisher of an inactive node drops what it is given.  A hook
that raises leaves the node where it was and the error is logged; the context carries on.
"""

from __future__ import annotations

import dataclasses
import logging
from heapq import heappush
from typing import Any, Callable, Generic, TypeVar

from carma.core import names
from carma.core.errors import CarmaError, ConfigError, LifecycleError, ServiceError
from carma.core.params import validate_params

__all__ = ["Node", "Publisher", "Subscription", "Service", "Client", "Timer", "Future", "NodeLogger"]

T = TypeVar("T")

UNCONFIGURED = "unconfigured"
INACTIVE = "inactive"
ACTIVE = "active"
FINALIZED = "finalized"

_LEVELS = {"debug": 10, "info": 20, "warn": 30, "error": 40, "fatal": 50}


class Future(Generic[T]):
    """The result of a service call, completed on the executor."""

    __slots__ = ("_done", "_result", "_exception", "_callbacks")

    def __init__(self) -> None:
        self._done = False
        self._result: Any = None
        self._exception: BaseException | None = None
        self._callbacks: list[Callable[["Future[T]"], None]] = []

    def done(self) -> bool:
        return self._done

    def result(self) -> T:
        if not self._done:
            raise ServiceError("result() called before the call completed")
        if self._exception is not None:
            raise self._exception
        return self._result

    def exception(self) -> BaseException | None:
        return self._exception

    def add_done_callback(self, callback: Callable[["Future[T]"], None]) -> None:
        if self._done:
            callback(self)
        else:
            self._callbacks.append(callback)

    def _set(self, value: Any) -> None:
        if self._done:
            return
        self._done = True
        if isinstance(value, BaseException):
            self._exception = value
        else:
            self._result = value
        callbacks, self._callbacks = self._callbacks, []
        for callback in callbacks:
            callback(self)


class Publisher(Generic[T]):
    __slots__ = ("topic", "msg_type", "_publish", "_node")

    def __init__(self, node: "Node", topic: str, msg_type: type, publish: Callable[[Any], None]) -> None:
        self.topic = topic
        self.msg_type = msg_type
        self._publish = publish
        self._node = node

    def publish(self, msg: T) -> None:
        if self._node._active:
            self._publish(msg)


class Subscription:
    __slots__ = ("topic", "msg_type", "token")

    def __init__(self, topic: str, msg_type: type, token: Any) -> None:
        self.topic = topic
        self.msg_type = msg_type
        self.token = token


class Service:
    __slots__ = ("name", "srv_type", "token")

    def __init__(self, name: str, srv_type: Any, token: Any) -> None:
        self.name = name
        self.srv_type = srv_type
        self.token = token


class Client:
    """Calls one service.  ``call_async`` returns a :class:`Future`."""

    def __init__(self, node: "Node", name: str, srv_type: Any) -> None:
        self.name = name
        self.srv_type = srv_type
        self._node = node

    def service_is_ready(self) -> bool:
        return self._node.context.transport.has_server(self.name)

    def call_async(self, request: Any, timeout_s: float = 1.0) -> Future:
        future: Future = Future()
        self._node.context.transport.request(self.name, self.srv_type, request, future._set, timeout_s)
        return future

    def call(self, request: Any, timeout_s: float = 1.0) -> Any:
        """Blocking call: spins the context until the reply.  Not for use inside callbacks."""
        future = self.call_async(request, timeout_s)
        self._node.context.spin_until_done(future.done, timeout_s + 1.0)
        return future.result()


class Timer:
    """Fires every ``period_s`` of the context clock, first at creation + period.  Due
    times advance by exact multiples of the period (no drift); a real-time timer that
    falls behind skips the missed periods."""

    __slots__ = ("period_s", "callback", "_node", "_origin", "_count", "_due", "_handle", "cancelled",
                 "_executor", "_clock", "_heap", "_seq")

    def __init__(self, node: "Node", period_s: float, callback: Callable[[], None]) -> None:
        if not period_s > 0:
            raise CarmaError(f"timer period must be > 0 s, got {period_s!r}")
        self.period_s = float(period_s)
        self.callback = callback
        self._node = node
        self.cancelled = False
        self._executor = executor = node.context.executor
        self._clock = node.context.clock
        # Re-arming pushes onto the executor's heap directly (Executor._reschedule, inlined).
        self._heap = executor._timers
        self._seq = executor._seq
        self._start(self._clock.now())

    def _start(self, origin: float) -> None:
        # Due times are origin + k * period, so they do not accumulate rounding error.
        self._origin = origin
        self._count = 1
        self._due = origin + self.period_s
        self._handle = self._executor.call_at(self._due, self._fire)

    def _fire(self) -> None:
        if self.cancelled:
            return
        self._count = count = self._count + 1
        self._due = due = self._origin + count * self.period_s
        now = self._clock.now()
        if due <= now:  # only in real time: we fell behind
            self._count = count = count + int((now - due) // self.period_s) + 1
            self._due = due = self._origin + count * self.period_s
        # The handle that just fired goes back on the heap (it is not there any more;
        # cancel() and reset() still reach it through self._handle): what
        # Executor._reschedule does, inlined -- this runs for every timer fire.
        handle = self._handle
        handle.due = due
        heappush(self._heap, (due, next(self._seq), handle))
        if self._node._active:
            self.callback()

    def cancel(self) -> None:
        self.cancelled = True
        self._handle.cancel()

    def reset(self) -> None:
        """Restart the period from now."""
        self._handle.cancel()
        self._start(self._node.context.clock.now())


class NodeLogger:
    """Writes each record to the ``/rosout`` topic and to Python logging (the log file)."""

    def __init__(self, node: "Node") -> None:
        self._node = node
        self._py = logging.getLogger("carma" + node.fqn.replace("/", "."))
        self._publish: Callable[[Any], None] | None = None
        self._log_type: type | None = None

    def _bind(self, publish: Callable[[Any], None], log_type: type) -> None:
        self._publish = publish
        self._log_type = log_type

    def log(self, level: int, msg: str) -> None:
        node = self._node
        now = node.context.clock.now()
        self._py.log(level, msg, extra={"carma_time": now, "carma_node": node.fqn})
        if self._publish is not None:
            from carma.msgs import stamp
            self._publish(self._log_type(stamp=stamp(now), level=level, name=node.fqn, msg=msg))

    def debug(self, msg: str) -> None:
        if self._py.isEnabledFor(10):
            self.log(10, msg)

    def info(self, msg: str) -> None:
        self.log(20, msg)

    def warn(self, msg: str) -> None:
        self.log(30, msg)

    warning = warn

    def error(self, msg: str) -> None:
        self.log(40, msg)

    def fatal(self, msg: str) -> None:
        self.log(50, msg)


class Node:
    """Base class of every node.

    Subclasses override the lifecycle hooks (``on_configure`` creates entities) and may
    declare ``Params``: a dataclass whose fields are the node's parameters; the mapping
    given to the context is validated into it (unknown keys and wrong types are rejected
    naming the key) and is available as ``self.params``.
    """

    Params: Any = None

    def __init__(self, context: Any, name: str, namespace: str = "/", params: Any = None,
                 *, params_source: str = "parameters", params_origins: Any = None,
                 params_prefix: str = "") -> None:
        self.context = context
        self._clock = context.clock  # a context's clock is fixed for its life
        self.name = names.validate_node_name(name)
        self.namespace = names.validate_namespace(namespace)
        self.fqn = names.join(self.namespace, self.name)
        self._vehicle_id = names.vehicle_of(self.namespace)
        self.state = UNCONFIGURED
        self._active = False
        self._publishers: list[Publisher] = []
        self._subscriptions: list[Subscription] = []
        self._services: list[Service] = []
        self._clients: list[Client] = []
        self._timers: list[Timer] = []
        self.params = self._make_params(params, params_source, params_origins, params_prefix)
        context.graph.add_node(self.fqn)
        self.log = NodeLogger(self)
        rosout = context.rosout_publisher()
        if rosout is not None:
            self.log._bind(*rosout)

    @property
    def vehicle_id(self) -> str:
        """The vehicle this node belongs to: the first token of its namespace
        (``/veh1/environment`` -> ``veh1``), derived once here for every node; ``""`` for a
        node outside any vehicle (the world, tools)."""
        return self._vehicle_id

    @property
    def vehicle_ns(self) -> str:
        """The vehicle's namespace, ``/veh1`` (``/`` outside any vehicle)."""
        return f"/{self._vehicle_id}" if self._vehicle_id else "/"

    def require_vehicle(self) -> str:
        """The vehicle id; a ConfigError naming the node when it runs outside a vehicle namespace."""
        if not self._vehicle_id:
            raise ConfigError(f"{self.fqn}: must run in a vehicle namespace (/<vehicle>/...)")
        return self._vehicle_id

    def _make_params(self, params: Any, source: str, origins: Any, prefix: str) -> Any:
        """Validate into ``Params``.  ``origins`` (dotted key -> file or argument, as kept by
        :class:`~carma.core.params.ConfigLayers`) and ``prefix`` (where this node's section
        sits in that configuration) let an error name the layer that set the bad key."""
        if self.Params is None:
            return dict(params or {})
        if isinstance(params, self.Params):
            return params
        return validate_params(self.Params, params or {}, f"{source} of {self.fqn}",
                               origins=origins, prefix=prefix)

    # ------------------------------------------------------------------ time
    def now(self) -> float:
        """Seconds from the context clock (simulated, wall or replay)."""
        return self._clock.now()

    @property
    def rng(self):
        """A numpy Generator seeded from the context seed and this node's name."""
        return self.context.rng_for(self.fqn)

    # ------------------------------------------------------------------ names
    def resolve(self, name: str) -> str:
        return names.resolve(name, self.namespace, self.name)

    # ------------------------------------------------------------------ entities
    def create_publisher(self, msg_type: type, topic: str) -> Publisher:
        full = self.resolve(topic)
        typename = msg_type.__msgtype__
        publish = self.context.transport.advertise(full, msg_type)
        pub = Publisher(self, full, msg_type, publish)
        self._publishers.append(pub)
        self.context.graph.add_endpoint("publisher", self.fqn, full, typename)
        return pub

    def create_subscription(self, msg_type: type, topic: str, callback: Callable[[Any], None]) -> Subscription:
        full = self.resolve(topic)

        def deliver(msg: Any, _node: Node = self, _callback: Callable[[Any], None] = callback) -> None:
            if _node._active:
                _callback(msg)

        token = self.context.transport.subscribe(full, msg_type, deliver)
        sub = Subscription(full, msg_type, token)
        self._subscriptions.append(sub)
        self.context.graph.add_endpoint("subscription", self.fqn, full, msg_type.__msgtype__)
        return sub

    def destroy_subscription(self, sub: Subscription) -> None:
        if sub in self._subscriptions:
            self._subscriptions.remove(sub)
            self.context.transport.unsubscribe(sub.topic, sub.token)
            self.context.graph.remove_endpoint("subscription", self.fqn, sub.topic)

    def create_service(self, srv_type: Any, name: str, handler: Callable[[Any], Any]) -> Service:
        full = self.resolve(name)

        def handle(request: Any, reply: Callable[[Any], None]) -> None:
            if not self._active:
                reply(ServiceError(f"service {full}: node {self.fqn} is {self.state}"))
                return
            try:
                response = handler(request)
            except Exception as exc:
                self.log.error(f"service {full} handler raised {type(exc).__name__}: {exc}")
                reply(ServiceError(f"service {full}: handler raised {type(exc).__name__}: {exc}"))
                return
            if not isinstance(response, srv_type.Response):
                reply(ServiceError(f"service {full}: handler returned {type(response).__name__}, "
                                   f"not {srv_type.Response.__name__}"))
                return
            reply(response)

        token = self.context.transport.serve(full, srv_type, handle)
        service = Service(full, srv_type, token)
        self._services.append(service)
        self.context.graph.add_endpoint("service", self.fqn, full, srv_type.name)
        return service

    def create_client(self, srv_type: Any, name: str) -> Client:
        full = self.resolve(name)
        client = Client(self, full, srv_type)
        self._clients.append(client)
        self.context.graph.add_endpoint("client", self.fqn, full, srv_type.name)
        return client

    def create_timer(self, period_s: float, callback: Callable[[], None]) -> Timer:
        timer = Timer(self, period_s, callback)
        self._timers.append(timer)
        return timer

    def call_later(self, delay_s: float, callback: Callable[[], None]):
        """One-shot callback after ``delay_s`` (only runs if the node is still active)."""
        def fire() -> None:
            if self._active:
                callback()
        return self.context.executor.call_later(delay_s, fire)

    # ------------------------------------------------------------------ parameters
    def get_parameter(self, name: str, default: Any = None) -> Any:
        if isinstance(self.params, dict):
            return self.params.get(name, default)
        return getattr(self.params, name, default)

    def parameters_as_dict(self) -> dict[str, Any]:
        if isinstance(self.params, dict):
            return dict(self.params)
        if dataclasses.is_dataclass(self.params):
            return dataclasses.asdict(self.params)
        return {}

    # ------------------------------------------------------------------ lifecycle hooks
    def on_configure(self) -> None:
        """Create publishers, subscriptions, services and timers."""

    def on_activate(self) -> None:
        """Start acting (the node is already marked active)."""

    def on_deactivate(self) -> None:
        """Stop acting; entities stay."""

    def on_cleanup(self) -> None:
        """Release what on_configure acquired (entities are destroyed by the base)."""

    def on_shutdown(self) -> None:
        """Last words before the node is finalized."""

    # ------------------------------------------------------------------ transitions
    def _transition(self, allowed: tuple[str, ...], hook: Callable[[], None], target: str, label: str) -> bool:
        if self.state not in allowed:
            raise LifecycleError(f"node {self.fqn}: cannot {label} from state {self.state}")
        previous, was_active = self.state, self._active
        if target == ACTIVE:
            self._active = True
        try:
            hook()
        except Exception as exc:
            self._active = was_active
            self.state = previous
            self.log.error(f"{label} failed: {type(exc).__name__}: {exc}")
            self.context.report_failure(self, label, exc)
            return False
        if target != ACTIVE:
            self._active = False
        self.state = target
        self.context.graph.set_state(self.fqn, target)
        return True

    def configure(self) -> bool:
        return self._transition((UNCONFIGURED,), self.on_configure, INACTIVE, "configure")

    def activate(self) -> bool:
        return self._transition((INACTIVE,), self.on_activate, ACTIVE, "activate")

    def deactivate(self) -> bool:
        return self._transition((ACTIVE,), self.on_deactivate, INACTIVE, "deactivate")

    def cleanup(self) -> bool:
        ok = self._transition((INACTIVE,), self.on_cleanup, UNCONFIGURED, "cleanup")
        if ok:
            self._destroy_entities()
        return ok

    def shutdown(self) -> None:
        """Idempotent: the second and later calls do nothing."""
        if self.state == FINALIZED:
            return
        try:
            if self._active:
                self.on_deactivate()
            self.on_shutdown()
        except Exception as exc:
            self.log.error(f"shutdown hook failed: {type(exc).__name__}: {exc}")
        self._active = False
        self._destroy_entities()
        self.state = FINALIZED
        self.context.graph.remove_node(self.fqn)
        self.context._forget(self)

    @property
    def is_active(self) -> bool:
        return self._active

    def _destroy_entities(self) -> None:
        transport = self.context.transport
        for timer in self._timers:
            timer.cancel()
        for sub in self._subscriptions:
            transport.unsubscribe(sub.topic, sub.token)
            self.context.graph.remove_endpoint("subscription", self.fqn, sub.topic)
        for service in self._services:
            transport.unserve(service.name, service.token)
            self.context.graph.remove_endpoint("service", self.fqn, service.name)
        for pub in self._publishers:
            transport.unadvertise(pub.topic, pub._publish)
            self.context.graph.remove_endpoint("publisher", self.fqn, pub.topic)
        for client in self._clients:
            self.context.graph.remove_endpoint("client", self.fqn, client.name)
        self._timers.clear()
        self._subscriptions.clear()
        self._services.clear()
        self._publishers.clear()
        self._clients.clear()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.fqn} {self.state}>"
