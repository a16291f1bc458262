"""What every simulated driver shares: the simulated device bus and injected device faults.

Simulated drivers reach the world only through the device-bus topics under
``/<vehicle>/sim/`` (truth, surroundings, actuator_cmd, radio) -- exactly as a real driver
reaches its device through a serial port, a CAN bus or a socket -- so the world can run
in another process.  The world may inject faults into a named device; while one is
active the device delivers nothing (dropout, fault, off), and for ``fault`` and ``off``
the device also says so, which the driver reports as FAULT or OFF.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar

from carma.drivers.base import Driver, DriverParams
from carma.drivers.errors import DriverConfigError
from carma.msgs import carma_msgs

__all__ = ["SimDriver", "SimDriverParams", "FaultKind", "InjectedFaults"]


class FaultKind(enum.Enum):
    """Kinds of injected device faults (SimFault.kind)."""

    DROPOUT = "dropout"  # the device goes silent without saying why
    FAULT = "fault"      # the device reports an internal fault and delivers nothing
    OFF = "off"          # the device is powered off


class InjectedFaults:
    """Active injected faults of one device, each until an expiry time (pure logic)."""

    def __init__(self) -> None:
        self._until: dict[FaultKind, float] = {}

    def inject(self, kind: FaultKind, now: float, duration_s: float) -> None:
        """Start (or extend) ``kind`` for ``duration_s``; ``inf`` means until cleared."""
        if not (duration_s > 0.0):
            raise DriverConfigError(f"injected {kind.value}: duration_s must be > 0, got {duration_s!r}")
        until = now + duration_s
        self._until[kind] = max(until, self._until.get(kind, -math.inf))

    def clear(self, kind: FaultKind | None = None) -> None:
        """End one kind, or all."""
        if kind is None:
            self._until.clear()
        else:
            self._until.pop(kind, None)

    def any_active(self, now: float) -> bool:
        """True while some fault is in force at ``now`` (asked for every device message)."""
        return bool(self._until) and bool(self.active(now))

    def active(self, now: float) -> set[FaultKind]:
        """Kinds still in force at ``now``."""
        if not self._until:
            return set()
        for kind, until in list(self._until.items()):
            if now >= until:
                del self._until[kind]
        return set(self._until)


@dataclass
class SimDriverParams(DriverParams):
    """Parameters of every simulated driver."""

    device_name: str = field(default="", metadata={
        "help": "name the world uses to inject faults (SimFault.device); default: the driver's kind"})


class SimDriver(Driver):
    """A driver whose device is on the simulated device bus."""

    Params = SimDriverParams
    #: SimFault.device naming this kind of device (gnss, radar, controller, comms, can, ...).
    default_device_name: ClassVar[str] = ""

    def on_configure(self) -> None:
        self._faults = InjectedFaults()
        self._fault_state: frozenset[FaultKind] = frozenset()
        super().on_configure()
        self.create_subscription(carma_msgs.SimFault, self.sim_topic("faults"), self._on_sim_fault)

    def _health_tick(self) -> None:
        # Injected faults are applied at the health-check period, right after the status
        # check (what a second timer of the same period, created next, did).
        try:
            super()._health_tick()
        finally:
            self._apply_faults()

    # ---------------------------------------------------------------- helpers
    @property
    def device_name(self) -> str:
        return self.params.device_name or self.default_device_name or self.name

    def sim_topic(self, name: str) -> str:
        """``/<vehicle>/sim/<name>``: a topic of this vehicle's simulated device bus."""
        return f"/{self.vehicle_id}/sim/{name}"

    @property
    def device_delivers(self) -> bool:
        """False while an injected fault silences the device."""
        return not self._faults.any_active(self.now())

    def inject_fault(self, kind: FaultKind | str, duration_s: float = math.inf) -> None:
        """Inject a device fault for ``duration_s`` (what the world's SimFault does)."""
        kind = FaultKind(kind) if isinstance(kind, str) else kind
        self._faults.inject(kind, self.now(), duration_s)
        self.log.warn(f"injected device {kind.value} for {duration_s:g} s")
        self._apply_faults()

    def clear_injected_faults(self) -> None:
        self._faults.clear()
        self._apply_faults()

    def create_device_subscription(self, msg_type: type, topic: str, callback: Callable[[Any], None],
                                   stream: str) -> Any:
        """As :meth:`Driver.create_device_subscription`, but a silenced device delivers nothing."""
        return self.create_subscription(msg_type, topic, self._guarded(callback, topic, stream=stream,
                                                                       silenced=self._faults.any_active))

    # -------------------------------------------------------------- internals
    def _on_sim_fault(self, msg: Any) -> None:
        if msg.device != self.device_name or (msg.vehicle_id and msg.vehicle_id != self.vehicle_id):
            return
        try:
            kind = FaultKind(msg.kind)
        except ValueError:
            self.log.warn(f"ignored SimFault for {msg.device}: unknown kind {msg.kind!r} "
                          f"(expected {', '.join(k.value for k in FaultKind)})")
            return
        duration = float(msg.duration_s)
        if not duration >= 0.0:
            self.log.warn(f"ignored SimFault for {msg.device}: duration_s {duration!r} is negative")
            return
        self.inject_fault(kind, math.inf if duration == 0.0 else duration)

    def _apply_faults(self) -> None:
        if not self._fault_state and not self._faults.any_active(self.now()):
            return  # nothing injected, nothing was: the common case, 10 times a second
        active = frozenset(self._faults.active(self.now()))
        if active == self._fault_state:
            return
        self._fault_state = active
        if FaultKind.FAULT in active:
            self.report_fault("device reports an internal fault (injected)", source="injected")
        else:
            self.clear_fault(source="injected")
        self.report_off("device powered off (injected)" if FaultKind.OFF in active else None)
