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
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["CallResult", "CallRecord", "PluginWorker", "OK", "RAISED", "LATE", "BUSY"]

OK, RAISED, LATE, BUSY = "ok", "raised", "late", "busy"

_local = threading.local()


class CallRecord:
    """One call handed to a worker: when it started, time spent in nested plug-in calls,
    and (once it finished) its outcome.  Written by the worker, read by the caller."""

    __slots__ = ("label", "budget_s", "started_s", "nested_s", "nested_since_s", "done",
                 "finished_s", "value", "error")

    def __init__(self, label: str, budget_s: float, started_s: float) -> None:
        self.label = label
        self.budget_s = budget_s
        self.started_s = started_s
        self.nested_s = 0.0
        self.nested_since_s: float | None = None
        self.done = threading.Event()
        self.finished_s: float | None = None
        self.value: Any = None
        self.error: BaseException | None = None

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
    """A thread that runs one plug-in's calls, one at a time, each under a budget."""

    def __init__(self, name: str, monotonic: Callable[[], float] = time.monotonic) -> None:
        self.name = name
        self._monotonic = monotonic
        self._lock = threading.Lock()  # held from hand-over until the call finished
        self._job: tuple[Callable[..., Any], tuple, CallRecord] | None = None
        self._wake = threading.Event()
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
        self._wake.set()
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

    def stop(self) -> None:
        """Let the thread end (after the call it is running, if any)."""
        self._stopping = True
        self._wake.set()

    # ------------------------------------------------------------------ the thread
    def _start(self) -> None:
        # A fresh wake-up event per thread: a stopped thread still waiting on the old one
        # sees it was superseded and ends without touching the new thread's jobs.
        self._stopping = False
        self._wake = wake = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(wake,), name=f"plugin-{self.name}", daemon=True)
        self._thread.start()

    def _run(self, wake: threading.Event) -> None:
        while True:
            wake.wait()
            wake.clear()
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
