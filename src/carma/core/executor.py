"""Executors: where every callback of a context runs.

Both executors share one model: a FIFO *ready* queue of callbacks due now, and a heap of
timed callbacks ordered by (due time, sequence number).  Messages published in-process
are appended to the ready queue, so delivery order is defined: publish order, then
subscription order; timers due at the same instant fire in creation order.

- :class:`SimExecutor` owns a :class:`~carma.core.clock.SimClock` and jumps it from one
  due time to the next: runs are deterministic and as fast as the callbacks allow.
- :class:`RealtimeExecutor` follows the wall clock and also accepts callbacks from other
  threads (transport threads) with :meth:`call_soon_threadsafe`.  Timers run at their due
  time: while a timer runs (and every callback it causes), the context clock reads the
  timer's due time, as on the simulated clock.  So when a slow callback made the executor
  late, the missed timers are replayed in due order, each at its own time -- the world
  ticks, the drivers hear their devices and check their health in the order they would
  have -- instead of firing once, all at the late instant, where a health check would
  find every stream stale.  Beyond ``max_replay_s`` of lateness the executor gives up
  replaying (timers skip the missed periods, counted in ``replay_skips``).  The clock never
  goes back.  It also times every callback
  (monotonic) and records a *stall* when one runs longer than ``stall_threshold_s``: every
  timer and message behind it is late by that much, so the stall, not the late streams,
  is the cause to report (:attr:`RealtimeExecutor.stalls`, :meth:`~RealtimeExecutor.recent_stall`).
"""

from __future__ import annotations

import gc
import heapq
import itertools
import logging
import threading
import time
from collections import deque
from typing import Any, Callable

from carma.core.clock import SimClock, WallClock

__all__ = ["Executor", "SimExecutor", "RealtimeExecutor", "RealtimeClock", "TimerHandle", "Stall",
           "describe_callback"]

_log = logging.getLogger("carma.executor")


class TimerHandle:
    """A scheduled callback; :meth:`cancel` stops it."""

    __slots__ = ("due", "callback", "args", "cancelled")

    def __init__(self, due: float, callback: Callable[..., Any], args: tuple) -> None:
        self.due = due
        self.callback = callback
        self.args = args
        self.cancelled = False

    def cancel(self) -> None:
        self.cancelled = True


def describe_callback(callback: Callable[..., Any]) -> str:
    """A readable name for a callback: ``node fqn: Class.method`` where it can tell.

    Node timers and subscriptions wrap the user's callback; the wrapped callable (its
    ``callback`` attribute) and the owning node (``_node``) name it better than the wrapper."""
    owner = getattr(callback, "__self__", None)
    inner = getattr(owner, "callback", None) if owner is not None else None
    target = inner if callable(inner) else callback
    name = getattr(target, "__qualname__", None) or type(target).__name__
    node = getattr(owner, "_node", None) or getattr(getattr(target, "__self__", None), "fqn", None)
    fqn = getattr(node, "fqn", node)
    return f"{fqn}: {name}" if isinstance(fqn, str) and fqn else str(name)


class Stall:
    """One callback that held the executor longer than the stall threshold."""

    __slots__ = ("callback", "duration_s", "ended_monotonic_s", "ended_clock_s")

    def __init__(self, callback: str, duration_s: float, ended_monotonic_s: float, ended_clock_s: float) -> None:
        self.callback = callback
        self.duration_s = duration_s
        self.ended_monotonic_s = ended_monotonic_s
        self.ended_clock_s = ended_clock_s

    def __str__(self) -> str:
        return f"executor stalled {self.duration_s:.2f} s in {self.callback}"

    def __repr__(self) -> str:
        return f"Stall({self.callback!r}, {self.duration_s:.3f} s)"


class Executor:
    """Ready queue plus timer heap; subclasses decide how time advances."""

    def __init__(self, clock) -> None:
        self.clock = clock
        self._ready: deque[tuple[Callable[..., Any], tuple]] = deque()
        self._timers: list[tuple[float, int, TimerHandle]] = []
        self._seq = itertools.count()
        self._stopping = False
        self.error_handler: Callable[[BaseException, Callable[..., Any]], None] = self._default_error
        self.callbacks_run = 0

    # -------------------------------------------------------------- scheduling
    def call_soon(self, callback: Callable[..., Any], *args: Any) -> None:
        self._ready.append((callback, args))

    def call_at(self, due_s: float, callback: Callable[..., Any], *args: Any) -> TimerHandle:
        handle = TimerHandle(due_s, callback, args)
        heapq.heappush(self._timers, (due_s, next(self._seq), handle))
        return handle

    def call_later(self, delay_s: float, callback: Callable[..., Any], *args: Any) -> TimerHandle:
        return self.call_at(self.clock.now() + delay_s, callback, *args)

    def _reschedule(self, handle: TimerHandle, due_s: float) -> None:
        """Push a handle that already fired back onto the heap at ``due_s``, on the
        executor's own thread (a periodic timer re-arming itself from its callback): the
        same entry :meth:`call_at` would make, without a new handle.  The sequence number
        is taken now, exactly where ``call_at`` would take it, so the order is the same."""
        handle.due = due_s
        heapq.heappush(self._timers, (due_s, next(self._seq), handle))

    def call_soon_threadsafe(self, callback: Callable[..., Any], *args: Any) -> None:
        self.call_soon(callback, *args)

    def stop(self) -> None:
        self._stopping = True

    # -------------------------------------------------------------- running
    def _run_ready(self) -> None:
        ready = self._ready
        popleft = ready.popleft
        run = 0
        while ready:
            callback, args = popleft()
            try:
                callback(*args)
            except Exception as exc:  # a callback never takes the executor down
                self.error_handler(exc, callback)
            run += 1
        self.callbacks_run += run

    def _pop_due(self, now: float) -> bool:
        """Move every timer due at or before ``now`` to the ready queue.  True if any."""
        timers = self._timers
        append = self._ready.append
        heappop = heapq.heappop
        moved = False
        while timers and timers[0][0] <= now:
            handle = heappop(timers)[2]
            if not handle.cancelled:
                append((handle.callback, handle.args))
                moved = True
        return moved

    def next_due(self) -> float | None:
        timers = self._timers
        while timers and timers[0][2].cancelled:
            heapq.heappop(timers)
        return timers[0][0] if timers else None

    @staticmethod
    def _default_error(exc: BaseException, callback: Callable[..., Any]) -> None:
        _log.error("callback %r raised %s: %s", callback, type(exc).__name__, exc)

    def spin_once(self) -> None:
        self._run_ready()


#: The cyclic garbage collector's youngest-generation threshold while a
#: :class:`SimExecutor` spins (Python's default is 700).  A simulated run allocates
#: millions of short-lived containers a second (messages, headers, tuples of filter
#: state), nearly all freed by reference counting; at 700 the collector ran about 55
#: times per simulated second with twenty vehicles and, through the older generations it
#: then visits, took 6-12 % of the loop.  At 50,000 it takes about 2 %.  What the
#: collector frees, and when a finaliser runs, never feeds back into the simulation
#: (nothing in the platform depends on collection timing), so the trace is unchanged;
#: memory held by cyclic garbage between collections grows by at most a few MB.
SIM_GC_THRESHOLD0 = 50_000


class _CollectorTuned:
    """Raise the collector's generation-0 threshold to at least ``threshold0`` for the
    duration of a ``with`` block, then restore what was set (a threshold already higher,
    or a disabled collector, is left alone).  Nested blocks change nothing."""

    __slots__ = ("threshold0", "_saved", "_depth")

    def __init__(self, threshold0: int) -> None:
        self.threshold0 = threshold0
        self._saved: tuple[int, int, int] | None = None
        self._depth = 0

    def __enter__(self) -> None:
        self._depth += 1
        if self._depth > 1:
            return
        current = gc.get_threshold()
        if 0 < current[0] < self.threshold0:
            self._saved = current
            gc.set_threshold(self.threshold0, current[1], current[2])

    def __exit__(self, *exc: object) -> None:
        self._depth -= 1
        if self._depth:
            return
        saved, self._saved = self._saved, None
        if saved is not None and gc.get_threshold()[0] == self.threshold0:
            gc.set_threshold(*saved)      # unless someone set another threshold meanwhile


class SimExecutor(Executor):
    """Deterministic executor over simulated time.

    While it spins, the garbage collector's generation-0 threshold is
    :data:`SIM_GC_THRESHOLD0` (restored afterwards; see there why)."""

    def __init__(self, clock: SimClock | None = None) -> None:
        super().__init__(clock if clock is not None else SimClock())
        self._collector = _CollectorTuned(SIM_GC_THRESHOLD0)

    def spin_until(self, t_end_s: float) -> None:
        """Run every callback due up to and including ``t_end_s``; the clock ends there."""
        with self._collector:
            self._spin_until(t_end_s)

    def _spin_until(self, t_end_s: float) -> None:
        self._stopping = False
        clock = self.clock
        timers = self._timers
        append = self._ready.append
        heappop = heapq.heappop
        run_ready = self._run_ready
        run_ready()
        # next_due + clock.set + _pop_due + _run_ready, fused: one round per due instant.
        while not self._stopping:
            while timers and timers[0][2].cancelled:
                heappop(timers)
            if not timers:
                break
            due = timers[0][0]
            if due > t_end_s:
                break
            if due > clock.now():
                clock.set(due)
            while timers and timers[0][0] <= due:
                handle = heappop(timers)[2]
                if not handle.cancelled:
                    append((handle.callback, handle.args))
            run_ready()
        if not self._stopping and clock.now() < t_end_s:
            clock.set(t_end_s)

    def spin_for(self, duration_s: float) -> None:
        self.spin_until(self.clock.now() + duration_s)

    def spin_until_done(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Advance until ``predicate()`` holds or ``timeout_s`` of simulated time passed."""
        with self._collector:
            return self._spin_until_done(predicate, timeout_s)

    def _spin_until_done(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        t_end = self.clock.now() + timeout_s
        self._run_ready()
        while not predicate():
            due = self.next_due()
            if due is None or due > t_end:
                if self.clock.now() < t_end:
                    self.clock.set(t_end)
                return predicate()
            if due > self.clock.now():
                self.clock.set(due)
            self._pop_due(due)
            self._run_ready()
        return True


class RealtimeClock:
    """The clock a :class:`RealtimeExecutor` gives its context: the wall clock, or the due
    time of the timer being run while the executor holds it.  Never goes back."""

    simulated = False

    __slots__ = ("wall", "_held", "_floor")

    def __init__(self, wall: Any) -> None:
        self.wall = wall
        self._held: float | None = None
        self._floor = -float("inf")

    def now(self) -> float:
        held = self._held
        if held is not None:
            return held
        t = self.wall.now()
        if t < self._floor:
            return self._floor
        self._floor = t
        return t

    def monotonic(self) -> float:
        return self.wall.monotonic()

    @property
    def held(self) -> bool:
        return self._held is not None

    def hold(self, t_s: float) -> float:
        """Read ``t_s`` (or the latest time already read, if later) until :meth:`release`."""
        t = t_s if t_s > self._floor else self._floor
        self._held = self._floor = t
        return t

    def release(self) -> None:
        self._held = None


class RealtimeExecutor(Executor):
    """Executor over wall time, fed also from other threads.

    Other threads append to an inbox (a deque: appends are atomic) and wake the executor
    only when it sleeps, so a burst of messages costs one wake-up, not one per message.
    ``clock`` is the wall clock; the context reads :attr:`clock`, a :class:`RealtimeClock`
    over it (see the module docstring for how timers are run at their due time)."""

    #: Lateness [s] up to which missed timers are replayed at their due times.
    max_replay_s = 5.0

    #: A callback running longer than this [s] is a stall (logged, counted, kept).
    stall_threshold_s = 0.25
    #: How many recent stalls are kept in :attr:`stalls`.
    max_stalls_kept = 32

    def __init__(self, clock: WallClock | None = None, stall_threshold_s: float | None = None) -> None:
        wall = clock if clock is not None else WallClock()
        super().__init__(RealtimeClock(wall))
        self.wall_clock = wall
        #: Times the executor was more than ``max_replay_s`` late and let timers skip.
        self.replay_skips = 0
        #: The worst lateness of a timer [s] (replayed or skipped), after start-up.
        self.worst_timer_lag_s = 0.0
        #: How late the timers were when spinning first started [s] (nodes built long
        #: before spinning); not counted as lag or as a skip.
        self.startup_lag_s: float | None = None
        self._inbox: deque[tuple[Callable[..., Any], tuple]] = deque()
        self._wake = threading.Event()
        self._sleeping = False
        self._owner: threading.Thread | None = None
        if stall_threshold_s is not None:
            if not stall_threshold_s > 0:
                raise ValueError(f"stall_threshold_s must be > 0, got {stall_threshold_s!r}")
            self.stall_threshold_s = float(stall_threshold_s)
        self._monotonic = time.monotonic
        #: The most recent stalls, oldest first.
        self.stalls: deque[Stall] = deque(maxlen=self.max_stalls_kept)
        self.stall_count = 0
        #: The longest stall of the run (None until one happened).
        self.worst_stall: Stall | None = None

    def _run_ready(self) -> None:
        ready = self._ready
        popleft = ready.popleft
        monotonic = self._monotonic
        threshold = self.stall_threshold_s
        run = 0
        while ready:
            callback, args = popleft()
            t0 = monotonic()
            try:
                callback(*args)
            except Exception as exc:  # a callback never takes the executor down
                self.error_handler(exc, callback)
            run += 1
            elapsed = monotonic() - t0
            if elapsed > threshold:
                self._record_stall(callback, elapsed)
        self.callbacks_run += run

    def _record_stall(self, callback: Callable[..., Any], elapsed_s: float) -> None:
        stall = Stall(describe_callback(callback), elapsed_s, self._monotonic(), self.clock.now())
        self.stalls.append(stall)
        self.stall_count += 1
        if self.worst_stall is None or elapsed_s > self.worst_stall.duration_s:
            self.worst_stall = stall
        _log.error("%s: every timer and message behind it is late by as much", stall)

    def recent_stall(self, within_s: float) -> Stall | None:
        """The longest stall that ended in the last ``within_s`` seconds (monotonic), if any.

        For health monitors: a stream that went stale right after a stall went stale
        because the executor did not run, not because its device fell silent."""
        horizon = self._monotonic() - within_s
        found = [s for s in self.stalls if s.ended_monotonic_s >= horizon]
        return max(found, key=lambda s: s.duration_s) if found else None

    def stall_report(self) -> dict[str, Any]:
        """Counts for the session report."""
        worst = self.worst_stall
        return {"stalls": self.stall_count, "stall_threshold_s": self.stall_threshold_s,
                "worst_stall_s": round(worst.duration_s, 6) if worst else 0.0,
                "worst_stall_callback": worst.callback if worst else "",
                "worst_timer_lag_s": round(self.worst_timer_lag_s, 6), "replay_skips": self.replay_skips,
                "startup_lag_s": round(self.startup_lag_s or 0.0, 6)}

    def call_soon_threadsafe(self, callback: Callable[..., Any], *args: Any) -> None:
        self._inbox.append((callback, args))
        if self._sleeping:
            self._wake.set()

    def call_at(self, due_s: float, callback: Callable[..., Any], *args: Any) -> TimerHandle:
        if self._owner is not None and threading.current_thread() is not self._owner:
            handle = TimerHandle(due_s, callback, args)
            self.call_soon_threadsafe(self._push_timer, handle)
            return handle
        return super().call_at(due_s, callback, *args)

    def _push_timer(self, handle: TimerHandle) -> None:
        heapq.heappush(self._timers, (handle.due, next(self._seq), handle))

    def stop(self) -> None:
        """Stop the spin within one wait slice (at most 50 ms).

        Only a flag: no wake-up event is set, because ``stop`` is called from signal
        handlers (Ctrl-C, SIGTERM), which run on the main thread between two bytecodes,
        possibly while that same thread holds the wake-up event's internal lock inside
        ``Event.wait``; setting the event there deadlocks the process for good."""
        super().stop()

    def _drain_inbox(self, block_s: float) -> None:
        inbox, ready = self._inbox, self._ready
        if not inbox and block_s > 0:
            self._sleeping = True
            if not inbox:  # re-check after announcing sleep: no lost wake-ups
                self._wake.wait(block_s)
            self._sleeping = False
            self._wake.clear()
        popleft = inbox.popleft
        while inbox:
            ready.append(popleft())

    def spin_until(self, t_end_s: float | None = None, predicate: Callable[[], bool] | None = None) -> None:
        """Run until ``stop()``, the wall time ``t_end_s``, or ``predicate()`` holds."""
        self._stopping = False
        self._owner = threading.current_thread()
        clock = self.clock
        wall = self.wall_clock
        try:
            while not self._stopping:
                real = wall.now()
                if t_end_s is not None and real >= t_end_s:
                    break
                self._drain_inbox(0)
                due = self.next_due()
                if due is not None and due <= real:
                    lag = real - due
                    starting = self.startup_lag_s is None
                    if starting:
                        self.startup_lag_s = lag
                    elif lag > self.worst_timer_lag_s:
                        self.worst_timer_lag_s = lag
                    if lag <= self.max_replay_s:
                        self._pop_due(clock.hold(due))  # the timers due at that instant, at it
                    else:  # too far behind to replay: every timer due fires once, now
                        if not starting:
                            self.replay_skips += 1
                            _log.warning("executor %.2f s behind its timers: skipping the missed periods", lag)
                        clock.release()
                        self._pop_due(real)
                else:
                    if self.startup_lag_s is None:
                        self.startup_lag_s = 0.0
                    clock.release()
                self._run_ready()
                if predicate is not None and predicate():
                    break
                if self._ready or self._inbox:
                    continue
                due = self.next_due()
                real = wall.now()
                if due is not None and due <= real:
                    continue  # more timers to replay
                clock.release()
                wait = 0.05
                if due is not None:
                    wait = min(wait, due - real)
                if t_end_s is not None:
                    wait = min(wait, max(0.0, t_end_s - real))
                self._drain_inbox(wait)
        finally:
            clock.release()
            self._owner = None

    def spin_for(self, duration_s: float) -> None:
        self.spin_until(self.wall_clock.now() + duration_s)

    def spin_until_done(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        self.spin_until(self.wall_clock.now() + timeout_s, predicate)
        return predicate()

    def spin(self) -> None:
        self.spin_until(None)


def wall_sleep(seconds: float) -> None:
    """For tools outside logic only (CLI pacing)."""
    time.sleep(seconds)
