"""Transports: how a context's messages and service calls travel.

A transport moves typed messages between endpoints by fully qualified name.  Nodes never
see it: they use :class:`carma.core.node.Node`.  Two exist:

- ``inproc`` (default): objects are handed to subscribers without copying, through the
  context's executor, so delivery order is deterministic.
- ``zenoh``: CDR payloads over eclipse-zenoh (services as queryables, the graph as
  liveliness tokens), for nodes in several processes or machines.

Both also offer taps for recorders (``add_tap(tap)`` / ``remove_tap(tap)``: ``tap(topic,
msg)`` on every publish in this process, after the subscribers' deliveries are queued) and
the ``clock`` of the context they are attached to; subscribers see no difference.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol

__all__ = ["Transport", "create_transport", "TRANSPORTS"]

Deliver = Callable[[Any], None]
Reply = Callable[[Any], None]


class Transport(Protocol):
    name: str

    def attach(self, context: Any) -> None:
        """Called once by the context that owns the transport."""

    def advertise(self, topic: str, msg_type: type) -> Callable[[Any], None]:
        """Return a function that publishes one message on ``topic``."""

    def unadvertise(self, topic: str, publish: Callable[[Any], None]) -> None: ...

    def subscribe(self, topic: str, msg_type: type, deliver: Deliver) -> Any:
        """Call ``deliver(msg)`` on the executor for each message; returns a token."""

    def unsubscribe(self, topic: str, token: Any) -> None: ...

    def serve(self, name: str, srv_type: Any, handle: Callable[[Any, Reply], None]) -> Any:
        """``handle(request, reply)`` runs on the executor; ``reply(response)`` answers."""

    def unserve(self, name: str, token: Any) -> None: ...

    def request(self, name: str, srv_type: Any, request: Any, on_reply: Reply, timeout_s: float) -> None:
        """Send one request; ``on_reply`` gets the response or a ServiceError, once, on the executor."""

    def has_server(self, name: str) -> bool: ...

    def close(self) -> None: ...


def create_transport(name: str, **options: Any) -> Transport:
    if name == "inproc":
        from carma.core.transport.inproc import InprocTransport
        return InprocTransport(**options)
    if name == "zenoh":
        from carma.core.transport.zenoh import ZenohTransport
        return ZenohTransport(**options)
    from carma.core.errors import ConfigError
    raise ConfigError(f"transport: unknown transport {name!r} (choose inproc or zenoh)")


TRANSPORTS = ("inproc", "zenoh")
