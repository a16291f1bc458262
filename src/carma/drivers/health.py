"""Declared driver health: which device streams a driver expects, and the status derived from them.

A driver declares its device data streams as :class:`StreamSpec` rows (name, expected
rate, whether the device is useless without it).  The driver base feeds every arrival
into a :class:`HealthMonitor`, which derives the driver's status the same way for every
driver, simulated or real:

* ``OFF`` until the power-on self-test (POST) has finished, or while the device says it
  is powered off;
* ``FAULT`` if the device check failed, the device reported a fault, or a required
  stream is stale (nothing for ``stale_after_s``) or never arrived within the POST window;
* ``DEGRADED`` if an optional stream is stale, a stream is slower than
  ``min_rate_fraction`` of its declared rate, or the driver reported a degradation;
* ``OPERATIONAL`` otherwise.

Status recovers when the cause goes away (a device powered up late is picked up), while
the POST result itself is kept and reported.  Time is always passed in.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, field

from carma.drivers.errors import DriverConfigError

__all__ = [
    "DriverState",
    "PostPhase",
    "StreamSpec",
    "HealthReport",
    "HealthMonitor",
]


class DriverState(enum.IntEnum):
    """Driver status values; equal to the ``carma_msgs/DriverStatus`` constants."""

    OFF = 0
    OPERATIONAL = 1
    DEGRADED = 2
    FAULT = 3


class PostPhase(enum.Enum):
    """Where the power-on self-test is."""

    NOT_STARTED = "not started"
    RUNNING = "running"
    PASSED = "passed"
    FAILED = "failed"


@dataclass(frozen=True, slots=True)
class StreamSpec:
    """One device data stream a driver expects.

    ``expected_rate_hz`` is the device's nominal output rate.  The stream is stale when
    nothing arrived for ``stale_after_periods`` nominal periods, and too slow when fewer
    than ``min_rate_fraction`` of the expected messages arrived over the last
    ``rate_window_periods`` periods (at least one second).  A stale ``required`` stream
    means FAULT; a stale optional one, or a slow one, means DEGRADED.
    """

    name: str
    expected_rate_hz: float
    required: bool = True
    stale_after_periods: float = 5.0
    min_rate_fraction: float = 0.5
    rate_window_periods: float = 10.0

    def __post_init__(self) -> None:
        if not self.name:
            raise DriverConfigError("stream spec: name must not be empty")
        for key in ("expected_rate_hz", "stale_after_periods", "rate_window_periods"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0.0):
                raise DriverConfigError(f"stream {self.name!r}: {key} must be > 0, got {value!r}")
        if not 0.0 <= self.min_rate_fraction <= 1.0:
            raise DriverConfigError(
                f"stream {self.name!r}: min_rate_fraction must be in [0, 1], got {self.min_rate_fraction!r}"
            )

    @property
    def period_s(self) -> float:
        """Nominal time between messages."""
        return 1.0 / self.expected_rate_hz

    @property
    def stale_after_s(self) -> float:
        """Silence after which the stream counts as stale."""
        return self.stale_after_periods * self.period_s

    @property
    def rate_window_s(self) -> float:
        """Window over which the arrival rate is measured."""
        return max(1.0, self.rate_window_periods * self.period_s)


@dataclass(slots=True)
class _StreamTracker:
    spec: StreamSpec
    last_s: float | None = None
    first_s: float | None = None
    arrivals: deque[float] = field(default_factory=deque)
    # The spec's derived times, computed once (record runs for every device message).
    stale_after_s: float = field(init=False, default=0.0)
    rate_window_s: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        self.stale_after_s = self.spec.stale_after_s
        self.rate_window_s = self.spec.rate_window_s

    def record(self, now: float) -> None:
        if self.last_s is not None and now - self.last_s > self.stale_after_s:
            # Back after an outage: judge the rate afresh, not across the gap.
            self.first_s = None
            self.arrivals.clear()
        if self.first_s is None:
            self.first_s = now
        self.last_s = now
        self.arrivals.append(now)
        self._prune(now)

    def _prune(self, now: float) -> None:
        horizon = now - self.rate_window_s
        arrivals = self.arrivals
        while arrivals and arrivals[0] < horizon:
            arrivals.popleft()

    def age_s(self, now: float) -> float | None:
        return None if self.last_s is None else now - self.last_s

    def is_stale(self, now: float) -> bool:
        age = self.age_s(now)
        return age is None or age > self.stale_after_s

    def measured_rate_hz(self, now: float) -> float | None:
        """Arrivals per second over the window, or None until a full window has been seen."""
        if self.first_s is None or now - self.first_s < self.rate_window_s:
            return None
        self._prune(now)
        return len(self.arrivals) / self.rate_window_s


@dataclass(frozen=True, slots=True)
class HealthReport:
    """The derived status at one instant, with a one-line human-readable reason."""

    state: DriverState
    message: str
    post: PostPhase


#: What :meth:`HealthMonitor.evaluate` says when POST passed and nothing is wrong (shared:
#: reports are frozen).
_HEALTHY = HealthReport(DriverState.OPERATIONAL, "POST passed; device healthy", PostPhase.PASSED)


class HealthMonitor:
    """Status bookkeeping for one driver: POST sequencing plus freshness of declared streams.

    Sequence: :meth:`start_post` (POST window opens), :meth:`device_check` (result of the
    driver's own device probe), then :meth:`record` for every device message.  POST passes
    once the device check passed and every required stream has been heard; it fails if the
    device check failed or a required stream is still silent ``post_timeout_s`` after the
    start.  :meth:`evaluate` derives the status at any time.
    """

    def __init__(self, streams: tuple[StreamSpec, ...] | list[StreamSpec], post_timeout_s: float) -> None:
        if not (math.isfinite(post_timeout_s) and post_timeout_s >= 0.0):
            raise DriverConfigError(f"post_timeout_s must be >= 0, got {post_timeout_s!r}")
        names = [s.name for s in streams]
        if len(set(names)) != len(names):
            raise DriverConfigError(f"stream names must be unique, got {names}")
        self._trackers = {s.name: _StreamTracker(s) for s in streams}
        self._post_timeout_s = float(post_timeout_s)
        self._post_start_s: float | None = None
        self._post_phase = PostPhase.NOT_STARTED
        self._post_message = ""
        self._device_ok: bool | None = None
        self._device_message = ""
        self._faults: dict[str, str] = {}
        self._degradations: dict[str, str] = {}
        self._off: str | None = None

    # ----------------------------------------------------------------- inputs
    def start_post(self, now: float) -> None:
        """Open the POST window at ``now`` (restarts a POST that already ran)."""
        self._post_start_s = float(now)
        self._post_phase = PostPhase.RUNNING
        self._post_message = ""
        self._device_ok = None
        self._device_message = ""

    def device_check(self, ok: bool, message: str = "") -> None:
        """Record the result of the driver's own device probe (connectivity, self-test)."""
        self._device_ok = bool(ok)
        self._device_message = message

    def record(self, stream: str, now: float) -> None:
        """Record that device data arrived on ``stream`` at ``now``."""
        tracker = self._trackers.get(stream)
        if tracker is None:
            raise DriverConfigError(
                f"unknown stream {stream!r}; declared streams are {sorted(self._trackers)}"
            )
        tracker.record(float(now))

    def set_fault(self, reason: str | None, source: str = "device") -> None:
        """``source`` reports a fault (``reason``) or clears its fault (``None``)."""
        if reason is None:
            self._faults.pop(source, None)
        else:
            self._faults[source] = reason

    def set_degraded(self, reason: str | None, source: str = "device") -> None:
        """``source`` reports reduced capability (``reason``) or recovery (``None``)."""
        if reason is None:
            self._degradations.pop(source, None)
        else:
            self._degradations[source] = reason

    def set_off(self, reason: str | None) -> None:
        """The device is powered off (``reason``) or back on (``None``)."""
        self._off = reason

    # ---------------------------------------------------------------- queries
    @property
    def post_phase(self) -> PostPhase:
        return self._post_phase

    @property
    def post_message(self) -> str:
        """Why POST passed or failed (empty while it runs)."""
        return self._post_message

    @property
    def stream_names(self) -> list[str]:
        return list(self._trackers)

    def stream_age_s(self, stream: str, now: float) -> float | None:
        """Seconds since the last message on ``stream``, or None if never heard."""
        return self._trackers[stream].age_s(now)

    def evaluate(self, now: float) -> HealthReport:
        """Advance POST if due and derive the status at ``now``."""
        self._advance_post(now)
        phase = self._post_phase
        if phase in (PostPhase.NOT_STARTED, PostPhase.RUNNING):
            return HealthReport(DriverState.OFF, f"POST {phase.value}", phase)
        if self._off is not None:
            return HealthReport(DriverState.OFF, f"device off: {self._off}", phase)
        failed = phase is PostPhase.FAILED
        if not failed and self._device_ok is not False and not self._faults and not self._degradations \
                and all(self._stream_fine(t, now) for t in self._trackers.values()):
            return _HEALTHY  # the common case, every health check of every driver: no texts built
        faults: list[str] = []
        if self._device_ok is False and not failed:
            faults.append(f"device check failed: {self._device_message}")
        faults.extend(self._faults.values())
        degraded: list[str] = []
        for tracker in self._trackers.values():
            if failed and tracker.last_s is None:
                continue  # already said by the POST result
            problem = self._stream_problem(tracker, now)
            if problem is None:
                continue
            kind, text = problem
            if kind == "stale" and tracker.spec.required:
                faults.append(text)
            else:
                degraded.append(text)
        degraded.extend(self._degradations.values())
        prefix = f"POST failed: {self._post_message}" if failed else "POST passed"
        never_heard = any(t.spec.required and t.last_s is None for t in self._trackers.values())
        # A failed device probe is not retried; a POST that failed for want of data
        # recovers once every required stream is fresh.
        if faults or (failed and (self._device_ok is not True or never_heard)):
            return HealthReport(DriverState.FAULT, "; ".join([prefix, *faults]), phase)
        if degraded:
            return HealthReport(DriverState.DEGRADED, "; ".join([prefix, *degraded]), phase)
        healthy = "device recovered since" if failed else "device healthy"
        return HealthReport(DriverState.OPERATIONAL, f"{prefix}; {healthy}", phase)

    # -------------------------------------------------------------- internals
    @staticmethod
    def _stream_fine(tracker: _StreamTracker, now: float) -> bool:
        """``_stream_problem(tracker, now) is None``, without building its text."""
        last = tracker.last_s
        if last is None or now - last > tracker.stale_after_s:
            return False
        rate = tracker.measured_rate_hz(now)
        spec = tracker.spec
        return rate is None or not rate < spec.min_rate_fraction * spec.expected_rate_hz

    @staticmethod
    def _stream_problem(tracker: _StreamTracker, now: float) -> tuple[str, str] | None:
        spec = tracker.spec
        age = tracker.age_s(now)
        if age is None:
            return "stale", f"no data on {spec.name!r} yet"
        if age > tracker.stale_after_s:
            return "stale", f"no data on {spec.name!r} for {age:.1f} s (expected {spec.expected_rate_hz:g} Hz)"
        rate = tracker.measured_rate_hz(now)
        if rate is not None and rate < spec.min_rate_fraction * spec.expected_rate_hz:
            return "slow", f"{spec.name!r} at {rate:.1f} Hz (expected {spec.expected_rate_hz:g} Hz)"
        return None

    def _advance_post(self, now: float) -> None:
        if self._post_phase is not PostPhase.RUNNING or self._post_start_s is None:
            return
        if self._device_ok is False:
            self._post_phase = PostPhase.FAILED
            self._post_message = f"device check failed: {self._device_message}"
            return
        missing = [n for n, t in self._trackers.items() if t.spec.required and t.last_s is None]
        if self._device_ok and not missing:
            self._post_phase = PostPhase.PASSED
            self._post_message = self._device_message or "device responded"
            return
        if now - self._post_start_s >= self._post_timeout_s:
            self._post_phase = PostPhase.FAILED
            if self._device_ok is None:
                self._post_message = f"device check did not finish within {self._post_timeout_s:g} s"
            else:
                names = ", ".join(repr(n) for n in missing)
                self._post_message = f"no data on {names} within {self._post_timeout_s:g} s"
