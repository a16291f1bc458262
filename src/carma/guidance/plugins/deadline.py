"""Plug-in calls with a wall-time budget that cannot stall the caller.

Python cannot interrupt a running function, so every plug-in gets one worker thread
(:class:`PluginWorker`, a daemon started on first use) and the caller hands it each
call, then waits at most the call's budget:

* a call that returns (or raises) within its budget gives the caller exactly what a
  direct call gives: same value, same exception, same side effects, in the same order,
  because the caller does nothing while it waits.  Simulated runs stay deterministic;
* a call still running when the budget is spent comes back as ``late``; the caller
  goes on without it.  The worker finishes the call in its own time and its result is
  thrown away; until then the worker refuses new calls (``busy``), so a plug-in is never
  called twice at once.

Budgets are wall time measured with a monotonic clock (``time.monotonic``), never the
context clock.  Time a call spends waiting on *another* plug-in's worker (a strategic
plug-in asking a tactical one) is charged to that plug-in, not to the caller, so a slow
tactical plug-in does not get its innocent caller marked late too.

Inline workers (``PluginWorker(name, threaded=False)``, what guidance uses on a simulated
clock).  A thread hand-over costs two OS wake-ups per call: measured in a 5-vehicle
simulated run on a loaded 2-core machine, about 0.9 ms per call against 35 us of plug-in
work, 8 % of the whole run.  On a simulated clock nothing advances while the caller
waits, so the wait buys nothing but protection from a call that never returns.  An
inline worker runs the call on the caller's thread and judges it when it returns: within
its own budget it is ``ok``/``raised`` exactly as on a thread; over it, it is ``late``
with a record that has already returned (the caller discards the value; the plug-in
manager's cooldown follows as for a late threaded call that returned).  Nested calls are
charged to the callee as above.  A call that does not return is not left to stall the run:
one watchdog thread for all inline workers raises :class:`PluginHung` inside it once it has
run ``HANG_FACTOR`` times its budget (at least ``HANG_MIN_S``), and the call comes back as
``raised`` with that error, so the plug-in manager marks the plug-in faulted with an alert
and the run goes on.  The exception is delivered between Python bytecodes: a plug-in
blocked inside C code (a long ``time.sleep``, a socket read) is interrupted only when
that returns.  Real-time guidance keeps threaded workers.  The thread hand-over uses bare
locks (``_thread.allocate_lock``), not ``threading.Event`` (a Condition and a fresh
waiter lock per wait).
"""

from __future__ import annotations

import _thread
import ctypes
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["CallResult", "CallRecord", "PluginWorker", "PluginHung", "OK", "RAISED", "LATE", "BUSY",
           "HANG_FACTOR", "HANG_MIN_S"]

OK, RAISED, LATE, BUSY = "ok", "raised", "late", "busy"

_local = threading.local()

#: An inline call is interrupted after this many times its budget ...
HANG_FACTOR = 20.0
#: ... and never before this many seconds [s] of wall time.
HANG_MIN_S = 2.0


class PluginHung(BaseException):
    """Raised inside an inline plug-in call that ran past its hang limit.  A
    ``BaseException`` so that the plug-in's own ``except Exception`` does not swallow it."""


class _HangWatchdog:
    """One daemon thread watching every inline call in flight; it raises
    :class:`PluginHung` in the thread of a call past its deadline.

    Arming and disarming are a dict store and a pop under a bare lock (no thread
    hand-over).  The lock makes "fire" and "finish" exclusive: a call that finished first
    is never interrupted, and one that is fired at clears any exception still pending
    before it returns (:meth:`disarm`), so nothing is raised after the call is over."""

    PERIOD_S = 0.1

    def __init__(self) -> None:
        self._lock = _thread.allocate_lock()
        self._armed: dict[int, tuple[float, int, CallRecord]] = {}
        self._thread: threading.Thread | None = None

    def arm(self, record: CallRecord, deadline_s: float) -> None:
        with self._lock:
            self._armed[id(record)] = (deadline_s, threading.get_ident(), record)
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, name="plugin-hang-watchdog", daemon=True)
                self._thread.start()

    def disarm(self, record: CallRecord) -> None:
        with self._lock:
            self._armed.pop(id(record), None)
            if record.hung:  # fired at: drop the exception if it is still pending
                _set_async_exc(threading.get_ident(), None)

    def _run(self) -> None:
        while True:
            time.sleep(self.PERIOD_S)
            now = time.monotonic()
            with self._lock:
                for key, (deadline, ident, record) in list(self._armed.items()):
                    if now >= deadline:
                        del self._armed[key]
                        record.hung = True
                        _set_async_exc(ident, PluginHung)


def _set_async_exc(ident: int, exc: type[BaseException] | None) -> None:
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(ident), ctypes.py_object(exc) if exc else None)


_WATCHDOG = _HangWatchdog()


class _Done:
    """A one-shot completion flag for one call: set once by the worker, waited on by the
    caller.  A bare lock held from creation until :meth:`set` (``threading.Event`` builds
    a Condition and a fresh waiter lock on every wait)."""

    __slots__ = ("_lock", "_set")

    def __init__(self) -> None:
        self._lock = _thread.allocate_lock()
        self._lock.acquire()
        self._set = False

    def set(self) -> None:
        """Mark the call finished and wake the waiter (idempotent)."""
        if not self._set:
            self._set = True
            self._lock.release()

    def is_set(self) -> bool:
        return self._set

    def wait(self, timeout_s: float) -> bool:
        """Wait at most ``timeout_s`` for :meth:`set`; True once it was set."""
        if self._set:
            return True
        if self._lock.acquire(True, timeout_s):
            self._lock.release()  # leave it free for any other waiter
        return self._set


class _Returned:
    """The completion flag of an inline call: set before anyone can look (the caller
    only sees the record after the call returned), so one shared object serves them all."""

    __slots__ = ()

    def set(self) -> None:
        pass

    def is_set(self) -> bool:
        return True

    def wait(self, timeout_s: float) -> bool:
        return True


_RETURNED = _Returned()


class CallRecord:
    """One call handed to a worker: when it started, time spent in nested plug-in calls,
    and (once it finished) its outcome.  Written by the worker, read by the caller."""

    __slots__ = ("label", "budget_s", "started_s", "nested_s", "nested_since_s", "done",
                 "finished_s", "value", "error", "hung")

    def __init__(self, label: str, budget_s: float, started_s: float, *, inline: bool = False) -> None:
        self.label = label
        self.budget_s = budget_s
        self.started_s = started_s
        self.nested_s = 0.0
        self.nested_since_s: float | None = None
        self.done: _Done | _Returned = _RETURNED if inline else _Done()
        self.finished_s: float | None = None
        self.value: Any = None
        self.error: BaseException | None = None
        self.hung = False  # interrupted by the hang watchdog (inline calls)

    def own_elapsed_s(self, now_s: float) -> float:
        """Time spent so far minus time spent waiting on other plug-ins' workers."""
        nested = self.nested_s
        since = self.nested_since_s
        if since is not None:
            nested += max(0.0, now_s - since)
        return (now_s - self.started_s) - nested

    @property
    def elapsed_s(self) -> float | None:
        """Wall time the call took (None while it runs)."""
        return None if self.finished_s is None else self.finished_s - self.started_s


@dataclass(frozen=True)
class CallResult:
    """What the caller got: ``outcome`` is ``ok``, ``raised``, ``late`` or ``busy``.

    ``elapsed_s`` is the time the caller waited (for ``late``: about the budget).
    ``record`` is the worker's record of the call (still running when ``late``)."""

    outcome: str
    value: Any = None
    error: BaseException | None = None
    elapsed_s: float = 0.0
    record: CallRecord | None = None


class PluginWorker:
    """A thread that runs one plug-in's calls, one at a time, each under a budget.

    ``threaded=False``: run each call on the caller's thread and judge it against its
    budget when it returns (see the module docstring); no thread is ever started."""

    def __init__(self, name: str, monotonic: Callable[[], float] = time.monotonic, *,
                 threaded: bool = True) -> None:
        self.name = name
        self._monotonic = monotonic
        #: False: calls run inline on the caller's thread (simulated clocks).
        self.threaded = bool(threaded)
        self._inline_depth = 0  # > 0 while an inline call of this plug-in runs
        self._lock = _thread.allocate_lock()  # held from hand-over until the call finished
        self._job: tuple[Callable[..., Any], tuple, CallRecord] | None = None
        # Released (by the caller's thread only) to wake the worker; the worker re-takes it.
        self._wake = _thread.allocate_lock()
        self._wake.acquire()
        self._thread: threading.Thread | None = None
        self._stopping = False
        #: The call in flight (set while busy; the late one when a caller gave up on it).
        self.current: CallRecord | None = None

    @property
    def busy(self) -> bool:
        """True while a call runs (a late call keeps the worker busy until it returns)."""
        return self._lock.locked()

    @property
    def on_worker_thread(self) -> bool:
        return self._thread is not None and threading.current_thread() is self._thread

    def call(self, label: str, fn: Callable[..., Any], args: tuple, budget_s: float) -> CallResult:
        """Run ``fn(*args)`` on the worker; wait at most ``budget_s`` of its own time."""
        monotonic = self._monotonic
        if not self.threaded:
            return self._call_inline(label, fn, args, budget_s)
        if self.on_worker_thread:  # the plug-in calls itself: run inline, no hand-over
            return _direct(label, fn, args, budget_s, monotonic)
        if not self._lock.acquire(blocking=False):
            return CallResult(BUSY, record=self.current)
        if self._thread is None or self._stopping or not self._thread.is_alive():
            self._start()
        outer: CallRecord | None = getattr(_local, "record", None)  # set when a plug-in calls another
        t0 = monotonic()
        if outer is not None:
            outer.nested_since_s = t0
        record = CallRecord(label, budget_s, t0)
        self.current = record
        self._job = (fn, args, record)
        self._signal(self._wake)
        try:
            while True:
                remaining = budget_s - record.own_elapsed_s(monotonic())
                if remaining <= 0.0 or record.done.wait(remaining):
                    break
            waited = monotonic() - t0
        finally:
            if outer is not None:
                outer.nested_s += monotonic() - t0
                outer.nested_since_s = None
        if not record.done.is_set():
            return CallResult(LATE, elapsed_s=waited, record=record)
        if record.error is not None:
            return CallResult(RAISED, error=record.error, elapsed_s=waited, record=record)
        return CallResult(OK, value=record.value, elapsed_s=waited, record=record)

    def _call_inline(self, label: str, fn: Callable[..., Any], args: tuple, budget_s: float) -> CallResult:
        """``call`` without a thread: run now, then judge the call's own time against its budget."""
        monotonic = self._monotonic
        outer: CallRecord | None = getattr(_local, "record", None)  # set when a plug-in calls another
        if self._inline_depth and outer is self.current:  # the plug-in calls itself: no new record
            return _direct(label, fn, args, budget_s, monotonic)
        if not self._lock.acquire(blocking=False):  # its call is on the stack, below another
            return CallResult(BUSY, record=self.current)  # plug-in's (as on a thread)
        t0 = monotonic()
        if outer is not None:
            outer.nested_since_s = t0
        record = CallRecord(label, budget_s, t0, inline=True)
        self.current = record
        self._inline_depth += 1
        _local.record = record
        hang_s = budget_s * HANG_FACTOR
        _WATCHDOG.arm(record, t0 + (hang_s if hang_s > HANG_MIN_S else HANG_MIN_S))
        try:
            try:
                record.value = fn(*args)
            finally:
                _WATCHDOG.disarm(record)
        except PluginHung:
            record.error = PluginHung(f"{label} did not return within {max(hang_s, HANG_MIN_S):.1f} s "
                                      "and was interrupted")
        except Exception as exc:  # as on a thread; KeyboardInterrupt still stops the run
            record.error = exc
        finally:
            _local.record = outer
            self._inline_depth -= 1
            record.finished_s = t1 = monotonic()
            self._lock.release()
            if outer is not None:
                outer.nested_s += t1 - t0
                outer.nested_since_s = None
        waited = t1 - t0
        if record.own_elapsed_s(t1) > budget_s and not record.hung:
            return CallResult(LATE, elapsed_s=waited, record=record)
        if record.error is not None:
            return CallResult(RAISED, error=record.error, elapsed_s=waited, record=record)
        return CallResult(OK, value=record.value, elapsed_s=waited, record=record)

    def stop(self) -> None:
        """Let the thread end (after the call it is running, if any)."""
        self._stopping = True
        self._signal(self._wake)

    @staticmethod
    def _signal(wake: Any) -> None:
        # Only the caller's thread releases the wake lock and the worker only takes it
        # while it is free, so "locked" means "not signalled yet": a second signal before
        # the worker woke is a no-op, as Event.set() was.
        if wake.locked():
            wake.release()

    # ------------------------------------------------------------------ the thread
    def _start(self) -> None:
        # A fresh wake-up lock per thread: a stopped thread still waiting on the old one
        # sees it was superseded and ends without touching the new thread's jobs.
        self._stopping = False
        self._wake = wake = _thread.allocate_lock()
        wake.acquire()
        self._thread = threading.Thread(target=self._run, args=(wake,), name=f"plugin-{self.name}", daemon=True)
        self._thread.start()

    def _run(self, wake: Any) -> None:
        while True:
            wake.acquire()
            if self._wake is not wake:
                return
            job, self._job = self._job, None
            if job is None:
                if self._stopping:
                    return
                continue
            fn, args, record = job
            _local.record = record
            try:
                record.value = fn(*args)
            except BaseException as exc:  # handed to the caller, or dropped when late
                record.error = exc
            finally:
                _local.record = None
                record.finished_s = self._monotonic()
                self._lock.release()
                record.done.set()
            if self._stopping:
                return


def _direct(label: str, fn: Callable[..., Any], args: tuple, budget_s: float,
            monotonic: Callable[[], float]) -> CallResult:
    t0 = monotonic()
    record = CallRecord(label, budget_s, t0)
    try:
        value = fn(*args)
    except Exception as exc:
        record.finished_s = monotonic()
        return CallResult(RAISED, error=exc, elapsed_s=record.finished_s - t0, record=record)
    record.finished_s = monotonic()
    return CallResult(OK, value=value, elapsed_s=record.finished_s - t0, record=record)
