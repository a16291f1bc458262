"""Pacing a simulated-clock run for people watching it.

A simulation on the simulated clock runs as fast as its callbacks allow: the cruise
scenario's 138 s pass in a few seconds, too fast for anyone at the operator or observer
page.  :class:`Pacer` holds such a run to ``speed`` times real time: a timer on the
simulated clock, every ``period_s`` of simulated time, sleeps until the wall clock has
caught up with ``simulated time / speed``.  The run stays on the simulated clock (every
callback sees the same times as in a fast run; only operator commands, which arrive when a
person clicks, make it differ), and operations from the UI, queued with the executor's
``call_soon_threadsafe``, are carried out between two pacing ticks (at most ``period_s /
speed`` of wall time later).

When the machine cannot keep up (the simulation is slower than ``speed`` times real time)
the pacer never sleeps and the run goes as fast as it can; :meth:`figures` says how far
behind it fell.  It has the shape of a scenario runner's metric collector (``attach(ctx)``,
``finish()``), so ``carma sim run NAME --ui`` appends it to the session's collectors.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

from carma.core.errors import ConfigError

__all__ = ["Pacer"]


class Pacer:
    """Hold a simulated-clock context to ``speed`` x real time (see the module docstring)."""

    name = "pacing"

    def __init__(self, speed: float = 1.0, *, period_s: float = 0.05,
                 monotonic: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep) -> None:
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not math.isfinite(speed) or speed <= 0:
            raise ConfigError(f"ui speed: must be a positive number (1 = real time), got {speed!r}")
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ConfigError(f"ui pacing period_s: must be > 0 s, got {period_s!r}")
        self.speed = float(speed)
        self.period_s = float(period_s)
        self._monotonic = monotonic
        self._sleep = sleep
        self._ctx: Any = None
        self._sim0: float | None = None
        self._wall0 = 0.0
        self._handle: Any = None
        self.ticks = 0
        self.slept_s = 0.0
        #: The most the run fell behind its pace [s of wall time] (the machine was too slow).
        self.worst_behind_s = 0.0

    def attach(self, ctx: Any) -> None:
        """Start pacing ``ctx`` (a simulated-clock context; a real-time one needs no pacing)."""
        if not getattr(ctx, "simulated_time", False):
            raise ConfigError("ui pacing: the run follows the wall clock already (--realtime); pacing is "
                              "for simulated-clock runs")
        self._ctx = ctx
        self._handle = ctx.executor.call_later(0.0, self._tick)

    def _tick(self) -> None:
        ctx = self._ctx
        now_sim = ctx.now()
        wall = self._monotonic()
        if self._sim0 is None:  # the first tick: the run starts now
            self._sim0, self._wall0 = now_sim, wall
        due = self._wall0 + (now_sim - self._sim0) / self.speed
        wait = due - wall
        if wait > 0.0:
            self._sleep(wait)
            self.slept_s += wait
        elif -wait > self.worst_behind_s:
            self.worst_behind_s = -wait
        self.ticks += 1
        self._handle = ctx.executor.call_later(self.period_s, self._tick)

    def figures(self) -> dict[str, Any]:
        """The pace asked for and how the run kept it."""
        wall = self._monotonic() - self._wall0 if self._sim0 is not None else 0.0
        simulated = (self._ctx.now() - self._sim0) if self._sim0 is not None and self._ctx is not None else 0.0
        return {"speed": self.speed, "ticks": self.ticks, "slept_s": round(self.slept_s, 3),
                "achieved_speed": round(simulated / wall, 3) if wall > 0 else None,
                "worst_behind_s": round(self.worst_behind_s, 3)}

    def finish(self) -> dict[str, Any]:
        """The figures for a run report (``metrics.pacing``); stops pacing."""
        if self._handle is not None:
            self._handle.cancel()
            self._handle = None
        return self.figures()
