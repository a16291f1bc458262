"""The interface manager's state machine, with no runtime dependency.

:class:`InterfaceMonitor` takes driver status reports and clock ticks and returns the
system alerts to raise.  States::

    WAITING ──(wait over, critical capabilities present)──► DRIVERS_READY
    WAITING ──(wait over, one missing)──► NOT_READY ──(it appears)──► DRIVERS_READY
    NOT_READY ──(still missing ``give_up_after_s`` after the wait)──► FATAL (latched)
    DRIVERS_READY ──(last usable provider of a critical capability lost)──► CAPABILITY_LOST
    CAPABILITY_LOST ──(every critical capability usable again)──► DRIVERS_READY

The wait (``driver_wait_time_s``) restarts whenever a driver not seen before reports,
as in CARMA v2.  A driver is *usable* when it reports OPERATIONAL (or DEGRADED, if the
capability accepts that) and is not silent.  Per-driver changes are edge-triggered:
becoming unusable or DEGRADED raises WARNING (naming the critical capability it took
away, if any); recovering raises CAUTION.

A fault is a state, not a latch: losing a critical capability after readiness (a GNSS
gap, a controller fault) is reported as a WARNING and through the capability model
(:mod:`carma.interface_manager.capability`), and the monitor returns to DRIVERS_READY
when a provider is usable again.  FATAL is kept for what cannot recover: a critical
capability with no usable driver ``give_up_after_s`` after the driver wait ended
(a vehicle that never found its controller).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from carma.interface_manager.errors import InterfaceManagerConfigError
from carma.interface_manager.health import DEFAULT_CAPABILITIES, CapabilitySpec, spec_for

__all__ = [
    "AlertType",
    "Alert",
    "ImState",
    "CapabilityHealth",
    "DriverRecord",
    "InterfaceMonitor",
    "STATUS_NAMES",
]

# DriverStatus values (carma_msgs/DriverStatus); repeated here because the interface
# manager may depend on messages only, never on the drivers package.
OFF, OPERATIONAL, DEGRADED, FAULT = 0, 1, 2, 3
STATUS_NAMES = {OFF: "OFF", OPERATIONAL: "OPERATIONAL", DEGRADED: "DEGRADED", FAULT: "FAULT"}


class AlertType(enum.IntEnum):
    """SystemAlert types (carma_msgs/SystemAlert constants)."""

    CAUTION = 1
    WARNING = 2
    FATAL = 3
    NOT_READY = 4
    DRIVERS_READY = 5
    SHUTDOWN = 6


@dataclass(frozen=True, slots=True)
class Alert:
    """One system alert to publish."""

    type: AlertType
    description: str


class ImState(enum.Enum):
    """Interface manager states."""

    WAITING = "waiting"
    DRIVERS_READY = "drivers_ready"
    NOT_READY = "not_ready"
    CAPABILITY_LOST = "capability_lost"
    FATAL = "fatal"


class CapabilityHealth(enum.Enum):
    """Derived health of one capability across all its providers."""

    AVAILABLE = "available"      # at least one OPERATIONAL provider, none lost
    DEGRADED = "degraded"        # usable, but only through DEGRADED providers, or a provider was lost
    UNAVAILABLE = "unavailable"  # no usable provider


class _Usability(enum.Enum):
    OK = "ok"
    DEGRADED = "degraded"
    UNUSABLE = "unusable"


@dataclass(slots=True)
class DriverRecord:
    """What the interface manager knows about one driver."""

    name: str
    capabilities: tuple[str, ...]
    api: tuple[str, ...]
    status: int
    message: str
    first_seen_s: float
    last_seen_s: float
    silence_timeout_s: float
    critical: bool
    lost: bool = False
    _usability: _Usability | None = field(default=None, repr=False)
    _alerted: bool = field(default=False, repr=False)  # a WARNING/FATAL about it is outstanding

    @property
    def status_name(self) -> str:
        return "LOST" if self.lost else STATUS_NAMES.get(self.status, f"status {self.status}")

    def describe(self) -> str:
        """``/veh1/drivers/gnss FAULT: no data on 'truth' for 3.0 s``"""
        detail = f"silent for more than {self.silence_timeout_s:g} s" if self.lost else self.message
        return f"{self.name} {self.status_name}" + (f": {detail}" if detail else "")


class InterfaceMonitor:
    """Driver discovery, readiness and health monitoring (pure logic, time passed in)."""

    def __init__(
        self,
        driver_wait_time_s: float,
        capabilities: Mapping[str, CapabilitySpec] = DEFAULT_CAPABILITIES,
        expected_drivers: Sequence[str] = (),
        give_up_after_s: float = 30.0,
    ) -> None:
        for key, value in (("driver_wait_time_s", driver_wait_time_s), ("give_up_after_s", give_up_after_s)):
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value >= 0.0):
                raise InterfaceManagerConfigError(f"{key} must be a number >= 0, got {value!r}")
        self._wait_s = float(driver_wait_time_s)
        self._give_up_s = float(give_up_after_s)
        self._not_ready_since_s: float | None = None
        self._lost_reason = ""
        self._table = dict(capabilities)
        self._expected = tuple(expected_drivers)
        self._drivers: dict[str, DriverRecord] = {}
        self._state = ImState.WAITING
        self._wait_from_s: float | None = None
        self._fatal_reason = ""
        self._not_ready_reason = ""

    # ----------------------------------------------------------------- queries
    @property
    def state(self) -> ImState:
        return self._state

    @property
    def critical_capabilities(self) -> list[str]:
        return sorted(name for name, spec in self._table.items() if spec.critical)

    def drivers(self) -> list[DriverRecord]:
        """Every driver ever seen, sorted by name."""
        return [self._drivers[n] for n in sorted(self._drivers)]

    def driver(self, name: str) -> DriverRecord | None:
        return self._drivers.get(name)

    def drivers_with_capability(self, capability: str) -> list[DriverRecord]:
        """Usable providers of ``capability``: OPERATIONAL ones first, then DEGRADED, by name."""
        found = [
            r for r in self._drivers.values()
            if capability in r.capabilities and self._usability(r, capability) is not _Usability.UNUSABLE
        ]
        return sorted(found, key=lambda r: (r.status != OPERATIONAL, r.name))

    def capability_health(self, capability: str) -> CapabilityHealth:
        """AVAILABLE, DEGRADED (only degraded providers, or one was lost) or UNAVAILABLE."""
        providers = [r for r in self._drivers.values() if capability in r.capabilities]
        usability = [self._usability(r, capability) for r in providers]
        if not any(u is not _Usability.UNUSABLE for u in usability):
            return CapabilityHealth.UNAVAILABLE
        if all(u is _Usability.OK for u in usability):
            return CapabilityHealth.AVAILABLE
        return CapabilityHealth.DEGRADED

    def state_alert(self) -> Alert | None:
        """The alert that states the current readiness (for periodic re-announcement).

        None while WAITING and in CAPABILITY_LOST: the loss was a WARNING when it happened,
        and the capability message repeats it every second."""
        if self._state is ImState.DRIVERS_READY:
            return Alert(AlertType.DRIVERS_READY, self._ready_description())
        if self._state is ImState.NOT_READY:
            return Alert(AlertType.NOT_READY, self._not_ready_reason)
        if self._state is ImState.FATAL:
            return Alert(AlertType.FATAL, self._fatal_reason)
        return None

    # ------------------------------------------------------------------ events
    def start(self, now: float) -> None:
        """Begin the driver wait at ``now``."""
        self._wait_from_s = float(now)

    def on_status(
        self,
        name: str,
        status: int,
        capabilities: Iterable[str],
        api: Iterable[str],
        message: str,
        now: float,
    ) -> list[Alert]:
        """A DriverStatus arrived; returns the alerts it causes."""
        if not name:
            return []
        if self._wait_from_s is None:
            self.start(now)
        caps = tuple(capabilities)
        specs = [spec_for(self._table, c) for c in caps] or [CapabilitySpec("unknown")]
        record = self._drivers.get(name)
        if record is None:
            record = DriverRecord(
                name=name, capabilities=caps, api=tuple(api), status=int(status), message=message,
                first_seen_s=now, last_seen_s=now,
                silence_timeout_s=min(s.silence_timeout_s for s in specs),
                critical=any(s.critical for s in specs),
            )
            self._drivers[name] = record
            if self._state is ImState.WAITING:
                self._wait_from_s = float(now)  # the wait restarts on every new driver
        else:
            record.capabilities = caps
            record.api = tuple(api)
            record.status = int(status)
            record.message = message
            record.last_seen_s = now
            record.silence_timeout_s = min(s.silence_timeout_s for s in specs)
            record.critical = any(s.critical for s in specs)
            record.lost = False
        alerts = self._driver_change(record)
        alerts += self._evaluate(now)
        return alerts

    def tick(self, now: float) -> list[Alert]:
        """Advance time: detect silent drivers and end the wait; returns alerts."""
        if self._wait_from_s is None:
            self.start(now)
        alerts: list[Alert] = []
        for record in self.drivers():
            if not record.lost and now - record.last_seen_s > record.silence_timeout_s:
                record.lost = True
                alerts += self._driver_change(record)
        alerts += self._evaluate(now)
        return alerts

    # --------------------------------------------------------------- internals
    def _usability(self, record: DriverRecord, capability: str | None = None) -> _Usability:
        if record.lost or record.status not in (OPERATIONAL, DEGRADED):
            return _Usability.UNUSABLE
        if record.status == OPERATIONAL:
            return _Usability.OK
        caps = [capability] if capability is not None else list(record.capabilities)
        accepts = all(spec_for(self._table, c).accept_degraded for c in caps) if caps else True
        return _Usability.DEGRADED if accepts else _Usability.UNUSABLE

    def _driver_change(self, record: DriverRecord) -> list[Alert]:
        """Edge-triggered alerts for one driver whose usability may have changed."""
        before = record._usability
        after = self._usability(record)
        if before is None and after is _Usability.UNUSABLE and record.status == OFF and not record.lost:
            return []  # not judged yet: its POST is still running
        record._usability = after
        if before is after:
            return []
        if after is _Usability.OK:
            if not record._alerted:
                return []  # first report, or POST just finished: not news
            record._alerted = False
            return [Alert(AlertType.CAUTION, f"driver {record.name} recovered: {record.status_name}")]
        record._alerted = True
        if after is _Usability.UNUSABLE and self._state in (ImState.DRIVERS_READY, ImState.CAPABILITY_LOST):
            lost = [c for c in record.capabilities
                    if spec_for(self._table, c).critical
                    and self.capability_health(c) is CapabilityHealth.UNAVAILABLE]
            if lost:
                self._state = ImState.CAPABILITY_LOST
                self._lost_reason = (
                    f"critical capability {', '.join(repr(c) for c in lost)} lost: {record.describe()}"
                )
                return [Alert(AlertType.WARNING, self._lost_reason)]
        return [Alert(AlertType.WARNING, f"driver {record.describe()}{self._capability_note(record)}")]

    def _capability_note(self, record: DriverRecord) -> str:
        notes = [f"{c} {self.capability_health(c).value}" for c in record.capabilities]
        return f" (capability {', '.join(notes)})" if notes else ""

    def _missing(self) -> list[str]:
        return [c for c in self.critical_capabilities
                if self.capability_health(c) is CapabilityHealth.UNAVAILABLE]

    def _ready_description(self) -> str:
        parts = []
        for cap in self.critical_capabilities:
            names = ", ".join(r.name for r in self.drivers_with_capability(cap))
            parts.append(f"{cap}: {names}")
        return "drivers ready (" + "; ".join(parts) + ")"

    def _not_ready_description(self, missing: list[str]) -> str:
        parts = []
        for cap in missing:
            seen = [r.describe() for r in self.drivers() if cap in r.capabilities]
            parts.append(f"{cap} ({'; '.join(seen) if seen else 'no driver reported it'})")
        text = "missing critical capability " + ", ".join(parts)
        never = [n for n in self._expected if n not in self._drivers]
        if never:
            text += f"; expected driver(s) never reported: {', '.join(never)}"
        return text

    def _evaluate(self, now: float) -> list[Alert]:
        if self._state is ImState.WAITING:
            since = self._wait_from_s if self._wait_from_s is not None else now
            if now - since < self._wait_s:
                return []
            missing = self._missing()
            if missing:
                self._state = ImState.NOT_READY
                self._not_ready_since_s = float(now)
                self._not_ready_reason = self._not_ready_description(missing)
                return [Alert(AlertType.NOT_READY, self._not_ready_reason)]
            self._state = ImState.DRIVERS_READY
            return [Alert(AlertType.DRIVERS_READY, self._ready_description())]
        if self._state is ImState.NOT_READY:
            missing = self._missing()
            if missing:
                self._not_ready_reason = self._not_ready_description(missing)
                since = self._not_ready_since_s if self._not_ready_since_s is not None else now
                if self._give_up_s > 0.0 and now - since >= self._give_up_s:
                    self._state = ImState.FATAL
                    self._fatal_reason = (f"gave up {self._give_up_s:g} s after the driver wait: "
                                          f"{self._not_ready_reason}")
                    return [Alert(AlertType.FATAL, self._fatal_reason)]
                return []
            self._state = ImState.DRIVERS_READY
            return [Alert(AlertType.DRIVERS_READY, self._ready_description())]
        if self._state is ImState.CAPABILITY_LOST and not self._missing():
            self._state = ImState.DRIVERS_READY
            return [Alert(AlertType.DRIVERS_READY, "critical capabilities back: " + self._ready_description())]
        return []
