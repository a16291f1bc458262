"""Clocks.  Every node and model takes ``now`` from a :class:`Clock`; nothing in logic reads
the wall clock directly.

- :class:`WallClock`: seconds since the Unix epoch (live runs), plus a monotonic source for
  measuring intervals.
- :class:`SimClock`: set by the simulation executor; starts at ``start_s``.
- :class:`ReplayClock`: follows recorded timestamps (driven by a bag player).
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "WallClock", "SimClock", "ReplayClock"]


@runtime_checkable
class Clock(Protocol):
    """Anything with ``now() -> float`` seconds."""

    def now(self) -> float: ...


class WallClock:
    """The system clock.  ``now`` is Unix time; ``monotonic`` is for intervals."""

    simulated = False

    def now(self) -> float:
        return time.time()

    @staticmethod
    def monotonic() -> float:
        return time.monotonic()


class SimClock:
    """Simulated time, advanced only by its executor (or a test)."""

    simulated = True

    __slots__ = ("_now",)

    def __init__(self, start_s: float = 0.0) -> None:
        self._now = float(start_s)

    def now(self) -> float:
        return self._now

    def monotonic(self) -> float:
        return self._now

    def set(self, t_s: float) -> None:
        if t_s < self._now:
            raise ValueError(f"simulated time cannot go back ({t_s} < {self._now})")
        self._now = float(t_s)


class ReplayClock(SimClock):
    """Time taken from a recording: the player sets it to each message's log time."""
