"""Playback: publish a recording onto a transport at its pace, or ``rate`` times it.

:class:`BagPlayer` is a node: it advertises each recorded topic with the recorded type and
publishes every message decoded into this platform's classes, so any node (another
process over Zenoh, the UI, a test in the same context) subscribes as it would to the live
system.  On a simulated clock messages are scheduled at their log times (relative to the
context's start, divided by ``rate``) and the executor runs them deterministically; in
real time the player paces itself on the wall clock (:meth:`BagPlayer.play_realtime`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import Any

from carma import msgs
from carma.bag.errors import BagError
from carma.bag.reader import BagReader, RawMessage
from carma.core.node import Node

__all__ = ["BagPlayer", "PlaybackResult"]


class PlaybackResult:
    def __init__(self) -> None:
        self.published = 0
        self.skipped_undecodable = 0
        self.topics: dict[str, int] = {}
        self.wall_s = 0.0
        self.recorded_s = 0.0


class BagPlayer(Node):
    """Publishes a recording.  ``topics`` limits it (exact names); ``exclude`` drops names."""

    def __init__(self, context: Any, name: str = "bag_player", namespace: str = "/", params: Any = None, *,
                 reader: BagReader, rate: float = 1.0, topics: Iterable[str] | None = None,
                 exclude: Iterable[str] = ()) -> None:
        if not rate > 0.0:
            raise BagError(f"bag play: --rate must be > 0, got {rate}")
        self.reader = reader
        self.rate = float(rate)
        self.only = set(topics) if topics else None
        self.exclude = set(exclude)
        self.result = PlaybackResult()
        self._pubs: dict[tuple[str, str], Any] = {}
        super().__init__(context, name, namespace, params)

    def _publisher(self, m: RawMessage) -> Any:
        key = (m.topic, m.typename)
        pub = self._pubs.get(key)
        if pub is None:
            pub = self._pubs[key] = self.create_publisher(msgs.get_type(m.typename), m.topic)
        return pub

    def _messages(self) -> Iterable[RawMessage]:
        for m in self.reader.messages(self.only):
            if m.topic not in self.exclude:
                yield m

    def _publish(self, m: RawMessage) -> None:
        try:  # a type this platform does not define, or bytes that do not decode: skipped, counted
            msg = msgs.deserialize(m.data, m.typename)
            pub = self._publisher(m)
        except msgs.MessageError:
            self.result.skipped_undecodable += 1
            return
        pub.publish(msg)
        self.result.published += 1
        self.result.topics[m.topic] = self.result.topics.get(m.topic, 0) + 1

    # ------------------------------------------------------------------ simulated clock
    def schedule(self, on_message: Callable[[RawMessage], None] | None = None) -> float:
        """Schedule every message at ``start + (log time - first log time) / rate`` on the
        context's executor; returns the playback's end time on the context clock."""
        executor = self.context.executor
        start = self.now()
        first: int | None = None
        end = start
        for m in self._messages():
            if first is None:
                first = m.log_time_ns
            at = start + (m.log_time_ns - first) / 1e9 / self.rate
            end = at
            executor.call_at(at, self._deliver, m, on_message)
        return end

    def _deliver(self, m: RawMessage, on_message: Callable[[RawMessage], None] | None) -> None:
        if self._active:
            self._publish(m)
            if on_message is not None:
                on_message(m)

    # ------------------------------------------------------------------ wall clock
    def play_realtime(self, *, stop: Callable[[], bool] = lambda: False,
                      spin: Callable[[float], None] | None = None) -> PlaybackResult:
        """Publish at the recorded pace (divided by ``rate``) on the wall clock; ``spin(s)``
        lets the context's executor run between messages (default: sleep)."""
        wall0 = time.monotonic()
        first: int | None = None
        for m in self._messages():
            if stop():
                break
            if first is None:
                first = m.log_time_ns
            due = wall0 + (m.log_time_ns - first) / 1e9 / self.rate
            wait = due - time.monotonic()
            if wait > 0:
                if spin is not None:
                    spin(wait)
                else:
                    time.sleep(wait)
            self._publish(m)
            self.result.recorded_s = (m.log_time_ns - first) / 1e9
        self.result.wall_s = time.monotonic() - wall0
        return self.result
