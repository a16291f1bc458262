"""Scripted scenario events (inputs to the world) and world events (its outputs)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from carma.sim.errors import InvalidValueError

__all__ = [
    "SpeedDisturbance",
    "BrakeTap",
    "AccSwitch",
    "DriverFault",
    "CutIn",
    "WorldEvent",
    "EVENT_KINDS",
    "FAULT_DEVICES",
    "FAULT_KINDS",
]

FAULT_DEVICES = ("gnss", "radar", "controller", "comms", "can", "cellular", "steering")
FAULT_KINDS = ("dropout", "fault", "off")

# Kinds of WorldEvent; numbered as the SimEvent.msg constants.
EVENT_KINDS = {
    "collision": 1,
    "spawned": 2,
    "left": 3,
    "driver_fault": 4,
    "driver_override": 5,
    "lane_change_started": 6,
    "lane_change_completed": 7,
    "lane_change_abandoned": 8,
    "radio_degradation": 9,
    "speed_disturbance": 10,
    "acc_switch": 11,
    "red_violation": 12,
}


@dataclass(frozen=True, slots=True)
class SpeedDisturbance:
    """A vehicle's speed follows a scripted profile: from ``start_s`` it slows (or speeds up)
    at ``change_rate_mps2`` to ``target_speed_mps``, holds for ``hold_s``, then returns at
    ``return_rate_mps2`` to ``return_speed_mps`` (default: its desired speed).  Car
    following still applies (the vehicle never drives into its leader).  The world drives
    human-driven vehicles through it; on a CARMA vehicle it becomes the operator's
    speed-limit schedule (:func:`carma.sim.scenario.operator_speed_limits`) and the world
    only announces it."""

    vehicle_id: str
    start_s: float
    target_speed_mps: float
    change_rate_mps2: float = 2.0
    hold_s: float = 20.0
    return_rate_mps2: float = 1.0
    return_speed_mps: float | None = None

    def __post_init__(self) -> None:
        if self.target_speed_mps < 0.0 or self.hold_s < 0.0:
            raise InvalidValueError(f"speed disturbance of {self.vehicle_id}: negative speed or hold")
        if self.change_rate_mps2 <= 0.0 or self.return_rate_mps2 <= 0.0:
            raise InvalidValueError(f"speed disturbance of {self.vehicle_id}: rates must be positive")

    def reference_speed(self, t_s: float, v_start: float, v_return: float) -> tuple[float, float]:
        """(speed, its time derivative) of the profile at ``t_s``, starting from ``v_start``."""
        dt = t_s - self.start_s
        v1 = self.target_speed_mps
        t1 = abs(v1 - v_start) / self.change_rate_mps2
        if dt < t1:
            sign = math.copysign(1.0, v1 - v_start)
            return v_start + sign * self.change_rate_mps2 * dt, sign * self.change_rate_mps2
        if dt < t1 + self.hold_s:
            return v1, 0.0
        t3 = abs(v_return - v1) / self.return_rate_mps2
        k = dt - t1 - self.hold_s
        if k < t3:
            sign = math.copysign(1.0, v_return - v1)
            return v1 + sign * self.return_rate_mps2 * k, sign * self.return_rate_mps2
        return v_return, 0.0

    def end_time_s(self, v_start: float, v_return: float) -> float:
        t1 = abs(self.target_speed_mps - v_start) / self.change_rate_mps2
        t3 = abs(v_return - self.target_speed_mps) / self.return_rate_mps2
        return self.start_s + t1 + self.hold_s + t3


@dataclass(frozen=True, slots=True)
class BrakeTap:
    """The human driver of a CARMA vehicle taps the brake at ``at_s`` (disengages guidance)."""

    vehicle_id: str
    at_s: float


@dataclass(frozen=True, slots=True)
class AccSwitch:
    """The operator turns the ACC/automation switch on or off at ``at_s``."""

    vehicle_id: str
    at_s: float
    on: bool


@dataclass(frozen=True, slots=True)
class DriverFault:
    """A simulated device of a vehicle misbehaves from ``at_s`` for ``duration_s``
    (0 = for the rest of the run).  The world only announces it; drivers react."""

    vehicle_id: str
    at_s: float
    device: str
    kind: str
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        if self.device not in FAULT_DEVICES:
            raise InvalidValueError(f"driver fault of {self.vehicle_id}: device {self.device!r} "
                           f"not one of {', '.join(FAULT_DEVICES)}")
        if self.kind not in FAULT_KINDS:
            raise InvalidValueError(f"driver fault of {self.vehicle_id}: kind {self.kind!r} "
                           f"not one of {', '.join(FAULT_KINDS)}")
        if self.duration_s < 0.0:
            raise InvalidValueError(f"driver fault of {self.vehicle_id}: negative duration")


@dataclass(frozen=True, slots=True)
class CutIn:
    """From ``at_s`` on, the named vehicle ``cutter_id`` (in a lane next to ``vehicle_id``'s,
    the vehicle cut in on) changes into ``vehicle_id``'s lane as soon as it is ahead of it by
    at most ``time_gap_s`` times ``vehicle_id``'s speed (bumper to bumper), taking
    ``duration_s`` for the lane change.  It fires once; ``give_up_s`` after ``at_s`` it is
    dropped."""

    vehicle_id: str
    at_s: float
    cutter_id: str
    time_gap_s: float = 0.5
    duration_s: float = 2.5
    give_up_s: float = 120.0

    def __post_init__(self) -> None:
        if self.vehicle_id == self.cutter_id:
            raise InvalidValueError(f"cut-in of {self.cutter_id}: cannot cut in front of itself")
        for name in ("time_gap_s", "duration_s", "give_up_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InvalidValueError(f"cut-in of {self.cutter_id}: {name} must be positive, got {value!r}")


@dataclass(frozen=True, slots=True)
class WorldEvent:
    """Something that happened in the world at ``time_s``."""

    time_s: float
    kind: str
    vehicle_ids: tuple[str, ...] = ()
    detail: str = ""
    data: dict = field(default_factory=dict)

    @property
    def code(self) -> int:
        return EVENT_KINDS[self.kind]
