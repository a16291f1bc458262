"""The in-process transport: zero-copy delivery through the executor's ready queue."""

from __future__ import annotations

from typing import Any, Callable

from carma.core.errors import ServiceError, ServiceTimeout

__all__ = ["InprocTransport"]


class InprocTransport:
    """Subscribers of a topic receive the very object that was published (treat messages
    as immutable).  Each publish appends one (callback, message) entry per subscriber to
    the ready queue, so the order is publish order then subscription order."""

    name = "inproc"

    def __init__(self) -> None:
        self._subs: dict[str, list[Callable[[Any], None]]] = {}
        self._servers: dict[str, Callable[[Any, Callable[[Any], None]], None]] = {}
        self._executor = None
        self.clock: Any = None
        # Called as tap(topic, msg) on every publish, after the subscribers' deliveries are
        # queued: what a recorder sees.  A tap must not keep a message it will mutate.
        self.taps: list[Callable[[str, Any], None]] = []

    def attach(self, context: Any) -> None:
        self._executor = context.executor
        self.clock = context.clock

    def add_tap(self, tap: Callable[[str, Any], None]) -> None:
        """See every message published in this context: ``tap(topic, msg)`` at publish time."""
        self.taps.append(tap)

    def remove_tap(self, tap: Callable[[str, Any], None]) -> None:
        if tap in self.taps:
            self.taps.remove(tap)

    # ------------------------------------------------------------------ topics
    def advertise(self, topic: str, msg_type: type) -> Callable[[Any], None]:
        subs = self._subs.setdefault(topic, [])
        ready_append = self._executor._ready.append
        taps = self.taps

        def publish(msg: Any) -> None:
            args = (msg,)  # one argument tuple shared by every subscriber's entry
            for deliver in subs:
                ready_append((deliver, args))
            if taps:
                for tap in taps:
                    tap(topic, msg)

        return publish

    def unadvertise(self, topic: str, publish: Callable[[Any], None]) -> None:
        pass

    def subscribe(self, topic: str, msg_type: type, deliver: Callable[[Any], None]) -> Any:
        # The list object is shared with publishers: mutate in place, never replace.
        self._subs.setdefault(topic, []).append(deliver)
        return deliver

    def unsubscribe(self, topic: str, token: Any) -> None:
        subs = self._subs.get(topic)
        if subs and token in subs:
            subs.remove(token)

    # ------------------------------------------------------------------ services
    def serve(self, name: str, srv_type: Any, handle: Callable[[Any, Callable[[Any], None]], None]) -> Any:
        if name in self._servers:
            raise ServiceError(f"service {name} already has a server in this context")
        self._servers[name] = handle
        return handle

    def unserve(self, name: str, token: Any) -> None:
        if self._servers.get(name) is token:
            del self._servers[name]

    def has_server(self, name: str) -> bool:
        return name in self._servers

    def request(self, name: str, srv_type: Any, request: Any, on_reply: Callable[[Any], None],
                timeout_s: float) -> None:
        executor = self._executor
        handle = self._servers.get(name)
        done = [False]

        def finish(result: Any) -> None:
            if not done[0]:
                done[0] = True
                timer.cancel()
                on_reply(result)

        timer = executor.call_later(
            timeout_s, finish, ServiceTimeout(f"service {name}: no response within {timeout_s:g} s"))
        if handle is None:
            executor.call_soon(finish, ServiceError(f"service {name}: no server"))
            return
        executor.call_soon(handle, request, lambda response: executor.call_soon(finish, response))

    def close(self) -> None:
        self._subs.clear()
        self._servers.clear()
