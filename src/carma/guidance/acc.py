"""The car-following (ACC) override every longitudinal maneuver applies (seed: Guidance.Maneuvers).

:class:`AccController` is a 10 Hz feedback law, not plan data: the trajectory executor
owns one per vehicle and passes it to each maneuver's ``command_at``, which lowers the
planned speed as needed to keep ``min_gap_m + time_gap_s * speed`` behind a slower
leader.  Units: metres, seconds, m/s, m/s^2 (limits are positive magnitudes).
"""

from __future__ import annotations

from dataclasses import dataclass

from carma.core.vehicle import VehicleCharacteristics
from carma.guidance.errors import ManeuverError
from carma.guidance.maneuvers import (
    SPEED_EPSILON_MPS,
    LongitudinalCommand,
    ManeuverInputs,
    check_finite,
)

#: The reference vehicle (the shipped default car): where the defaults come from when no
#: vehicle is given.  Guidance itself always builds its ACC from the real vehicle.
_REFERENCE_VEHICLE = VehicleCharacteristics()


@dataclass(frozen=True)
class AccParams:
    """Car-following override settings (PID -2.0/0/0.1 as CARMA v2; time gap 1.2 s, not v2's 0.5 s).

    The default time gap is 1.2 s (CARMA's ROS 2 platooning and the string-stable ACC
    setting of REFERENCE.md; v2's 0.5 s rear-ends a leader that brakes to a stop).  The
    acceleration limits default to the reference car's (``max_accel_mps2`` and its
    *comfort* deceleration): guidance passes the real vehicle's.  The forward-collision
    guard, not ACC, has the vehicle's full braking.

    The PID acts on the time-gap error ``e = time_gap_s - (gap - min_gap_m) / speed``
    [s] (v2 sign convention: positive when too close), so a negative ``kp`` lowers
    the speed when too close.  Its output [m/s] is added to the leader's speed.
    ``max_decel_mps2`` is used to start following early enough to match the leader's
    speed before the gap is reached; ``exit_factor`` is the hysteresis for release.
    """

    time_gap_s: float = 1.2
    min_gap_m: float = 5.0
    kp: float = -2.0
    ki: float = 0.0
    kd: float = 0.1
    max_accel_mps2: float = _REFERENCE_VEHICLE.max_accel_mps2
    max_decel_mps2: float = _REFERENCE_VEHICLE.comfort_decel_mps2
    exit_factor: float = 1.5
    min_speed_for_gap_mps: float = 1.0

    def __post_init__(self) -> None:
        check_finite(
            "AccParams",
            time_gap_s=self.time_gap_s,
            min_gap_m=self.min_gap_m,
            kp=self.kp,
            ki=self.ki,
            kd=self.kd,
            max_accel_mps2=self.max_accel_mps2,
            max_decel_mps2=self.max_decel_mps2,
            exit_factor=self.exit_factor,
            min_speed_for_gap_mps=self.min_speed_for_gap_mps,
        )
        if self.time_gap_s <= 0 or self.min_gap_m < 0:
            raise ManeuverError("AccParams: time_gap_s must be > 0 and min_gap_m >= 0")
        if self.kp > 0:
            raise ManeuverError(
                f"AccParams.kp must be <= 0 (error is positive when too close), got {self.kp}"
            )
        if self.max_accel_mps2 <= 0 or self.max_decel_mps2 <= 0:
            raise ManeuverError("AccParams: max_accel_mps2 and max_decel_mps2 must be > 0")
        if self.exit_factor < 1.0:
            raise ManeuverError(f"AccParams.exit_factor must be >= 1, got {self.exit_factor}")
        if self.min_speed_for_gap_mps <= 0:
            raise ManeuverError("AccParams.min_speed_for_gap_mps must be > 0")


class AccController:
    """Stateful ACC override shared by all longitudinal maneuvers of one vehicle.

    The trajectory executor owns one and passes it to ``command_at``; it keeps the PID
    state across maneuvers so a maneuver boundary does not cause a jump.
    """

    def __init__(self, params: AccParams | None = None) -> None:
        self.params = params or AccParams()
        self._active = False
        self._integral = 0.0
        self._last_error: float | None = None
        self._last_time_s: float | None = None

    @property
    def active(self) -> bool:
        """True while the override is following a leader."""
        return self._active

    def reset(self) -> None:
        """Forget the PID state and release the override."""
        self._active = False
        self._integral = 0.0
        self._last_error = None
        self._last_time_s = None

    def desired_gap_m(self, speed_mps: float) -> float:
        """Gap the override keeps at ``speed_mps`` [m]."""
        return self.params.min_gap_m + self.params.time_gap_s * max(speed_mps, 0.0)

    def _trigger_gap_m(self, speed_mps: float, leader_speed_mps: float) -> float:
        closing = max(0.0, speed_mps - leader_speed_mps)
        return self.desired_gap_m(speed_mps) + closing * closing / (2.0 * self.params.max_decel_mps2)

    def apply(self, command: LongitudinalCommand, inputs: ManeuverInputs) -> LongitudinalCommand:
        """Return ``command``, or a lower speed when a slower leader is too close."""
        p = self.params
        if inputs.leader_gap_m is None or inputs.leader_speed_mps is None:
            if self._active:
                self.reset()
            return command
        gap = inputs.leader_gap_m
        leader = max(inputs.leader_speed_mps, 0.0)
        speed = max(inputs.speed_mps, 0.0)
        trigger = self._trigger_gap_m(speed, leader)
        if not self._active:
            slower = leader < command.speed_mps - SPEED_EPSILON_MPS
            if gap < self.desired_gap_m(speed) or (slower and gap < trigger):
                self._active = True
                self._integral = 0.0
                self._last_error = None
                self._last_time_s = None
        elif gap > p.exit_factor * trigger:
            self.reset()
        if not self._active:
            return command
        error_s = p.time_gap_s - (gap - p.min_gap_m) / max(speed, p.min_speed_for_gap_mps)
        derivative = 0.0
        if self._last_time_s is not None and self._last_error is not None:
            dt = inputs.now_s - self._last_time_s
            if dt > 0:
                derivative = (error_s - self._last_error) / dt
                self._integral += error_s * dt
        self._last_error = error_s
        self._last_time_s = inputs.now_s
        output = p.kp * error_s + p.ki * self._integral + p.kd * derivative
        speed_cmd = min(max(leader + output, 0.0), command.speed_mps)
        if speed_cmd >= command.speed_mps - SPEED_EPSILON_MPS:
            return command
        return LongitudinalCommand(speed_cmd, p.max_accel_mps2, acc_active=True, max_decel_mps2=p.max_decel_mps2)


__all__ = ["AccParams", "AccController"]
