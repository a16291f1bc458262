"""The maneuver planner plug-ins build maneuvers with, and the limits it plans within.

:class:`ManeuverPlanner` turns an entry speed and the vehicle's limits
(:class:`VehicleLimits`) into the maneuvers of :mod:`carma.guidance.maneuvers`; plug-ins
get one from their service locator (``services.maneuver_planner``).  Units: metres,
seconds, m/s, m/s^2 (limits are positive magnitudes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from carma.core.vehicle import VehicleCharacteristics
from carma.guidance.errors import ManeuverError
from carma.guidance.maneuvers import (
    DISTANCE_EPSILON_M,
    SPEED_EPSILON_MPS,
    LaneChange,
    LaneKeeping,
    SlowDown,
    SpeedUp,
    SteadySpeed,
    check_finite,
)

#: The reference vehicle (the shipped default car): where the defaults come from when no
#: vehicle is given.  Guidance itself always builds its limits from the real vehicle.
_REFERENCE_VEHICLE = VehicleCharacteristics()


@dataclass(frozen=True)
class VehicleLimits:
    """Limits maneuvers are planned within (acceleration limits are magnitudes).

    Defaults: the reference car's acceleration and comfort deceleration; guidance builds
    them from the real vehicle (see GuidanceParams.vehicle_limits)."""

    max_accel_mps2: float = _REFERENCE_VEHICLE.max_accel_mps2
    max_decel_mps2: float = _REFERENCE_VEHICLE.comfort_decel_mps2
    speed_cap_mps: float = 34.0
    lane_change_duration_s: float = 5.0
    min_lane_change_length_m: float = 30.0
    #: The vehicle's actuator lag [s]: how long a new command takes to show in the motion
    #: (plug-ins that time a reaction, such as Yield, add it).
    actuator_lag_s: float = _REFERENCE_VEHICLE.actuator_lag_s

    def __post_init__(self) -> None:
        if not (math.isfinite(self.actuator_lag_s) and self.actuator_lag_s >= 0.0):
            raise ManeuverError(f"VehicleLimits.actuator_lag_s must be >= 0, got {self.actuator_lag_s!r}")
        check_finite(
            "VehicleLimits",
            max_accel_mps2=self.max_accel_mps2,
            max_decel_mps2=self.max_decel_mps2,
            speed_cap_mps=self.speed_cap_mps,
            lane_change_duration_s=self.lane_change_duration_s,
            min_lane_change_length_m=self.min_lane_change_length_m,
        )
        if min(self.max_accel_mps2, self.max_decel_mps2, self.speed_cap_mps, self.lane_change_duration_s) <= 0:
            raise ManeuverError("VehicleLimits: accelerations, speed cap and lane-change duration must be > 0")
        if self.min_lane_change_length_m < 0:
            raise ManeuverError("VehicleLimits.min_lane_change_length_m must be >= 0")


class ManeuverPlanner:
    """Builds maneuvers from an entry speed and the vehicle's limits.

    Given to plug-ins through the service locator as ``services.maneuver_planner``.
    """

    def __init__(self, limits: VehicleLimits | None = None) -> None:
        self.limits = limits or VehicleLimits()

    def _limit_for(self, entry_speed_mps: float, target_speed_mps: float) -> float:
        return self.limits.max_accel_mps2 if target_speed_mps > entry_speed_mps else self.limits.max_decel_mps2

    def _check_speeds(self, where: str, *speeds: float) -> None:
        for speed in speeds:
            if not math.isfinite(speed) or speed < 0:
                raise ManeuverError(f"{where}: speed {speed!r} must be finite and >= 0")
            if speed > self.limits.speed_cap_mps + SPEED_EPSILON_MPS:
                raise ManeuverError(f"{where}: speed {speed:.2f} m/s exceeds the cap {self.limits.speed_cap_mps:.2f}")

    def _check_change(self, where: str, entry_speed_mps: float, target_speed_mps: float) -> None:
        """Like _check_speeds, but a slow-down may start above the cap."""
        if target_speed_mps < entry_speed_mps and math.isfinite(entry_speed_mps):
            self._check_speeds(where, target_speed_mps)
        else:
            self._check_speeds(where, entry_speed_mps, target_speed_mps)

    def distance_to_change_speed(self, entry_speed_mps: float, target_speed_mps: float,
                                 accel_mps2: float | None = None) -> float:
        """Distance to go from entry to target speed at ``accel_mps2`` (default: the limit) [m]."""
        self._check_change("distance_to_change_speed", entry_speed_mps, target_speed_mps)
        accel = accel_mps2 if accel_mps2 is not None else self._limit_for(entry_speed_mps, target_speed_mps)
        if accel <= 0:
            raise ManeuverError(f"distance_to_change_speed: accel_mps2 must be > 0, got {accel}")
        return abs(target_speed_mps**2 - entry_speed_mps**2) / (2.0 * accel)

    def speed_change(self, start_dist_m: float, entry_speed_mps: float, target_speed_mps: float,
                     accel_mps2: float | None = None, planner: str = "") -> SpeedUp | SlowDown:
        """A SpeedUp or SlowDown from the entry to the target speed at ``accel_mps2``.

        The acceleration defaults to the vehicle limit; a larger one is refused.
        """
        self._check_change("speed_change", entry_speed_mps, target_speed_mps)
        if abs(target_speed_mps - entry_speed_mps) <= SPEED_EPSILON_MPS:
            raise ManeuverError(f"speed_change: entry and target speed are both {entry_speed_mps:.2f} m/s")
        limit = self._limit_for(entry_speed_mps, target_speed_mps)
        accel = limit if accel_mps2 is None else accel_mps2
        if not 0 < accel <= limit + 1e-9:
            raise ManeuverError(f"speed_change: accel_mps2 {accel} must be in (0, {limit}]")
        length = self.distance_to_change_speed(entry_speed_mps, target_speed_mps, accel)
        cls = SpeedUp if target_speed_mps > entry_speed_mps else SlowDown
        return cls(start_dist_m, start_dist_m + length, start_speed_mps=entry_speed_mps,
                   end_speed_mps=target_speed_mps, max_accel_mps2=limit, planner=planner)

    def speed_change_over(self, start_dist_m: float, end_dist_m: float, entry_speed_mps: float,
                          target_speed_mps: float, planner: str = "") -> SpeedUp | SlowDown:
        """A speed change that spans exactly ``[start, end]``; refused if it needs more than the limit."""
        self._check_change("speed_change_over", entry_speed_mps, target_speed_mps)
        if end_dist_m <= start_dist_m:
            raise ManeuverError(f"speed_change_over: end {end_dist_m:.2f} must be after start {start_dist_m:.2f}")
        limit = self._limit_for(entry_speed_mps, target_speed_mps)
        cls = SpeedUp if target_speed_mps > entry_speed_mps else SlowDown
        return cls(start_dist_m, end_dist_m, start_speed_mps=entry_speed_mps,
                   end_speed_mps=target_speed_mps, max_accel_mps2=limit, planner=planner)

    def speed_change_within(self, start_dist_m: float, max_end_dist_m: float, entry_speed_mps: float,
                            target_speed_mps: float, planner: str = "") -> SpeedUp | SlowDown:
        """Change toward the target at the limit, stopping at ``max_end_dist_m`` if it does not fit.

        When the full change does not fit, the maneuver ends at ``max_end_dist_m`` with
        the speed reachable there.
        """
        self._check_change("speed_change_within", entry_speed_mps, target_speed_mps)
        full = self.speed_change(start_dist_m, entry_speed_mps, target_speed_mps, planner=planner)
        if full.end_dist_m <= max_end_dist_m + DISTANCE_EPSILON_M:
            return full
        limit = self._limit_for(entry_speed_mps, target_speed_mps)
        length = max_end_dist_m - start_dist_m
        if length <= DISTANCE_EPSILON_M:
            raise ManeuverError(f"speed_change_within: no room between {start_dist_m:.2f} and {max_end_dist_m:.2f}")
        sign = 1.0 if target_speed_mps > entry_speed_mps else -1.0
        reachable = math.sqrt(max(entry_speed_mps**2 + sign * 2.0 * limit * length, 0.0))
        cls = SpeedUp if sign > 0 else SlowDown
        return cls(start_dist_m, max_end_dist_m, start_speed_mps=entry_speed_mps,
                   end_speed_mps=reachable, max_accel_mps2=limit, planner=planner)

    def steady_speed(self, start_dist_m: float, end_dist_m: float, speed_mps: float,
                     planner: str = "") -> SteadySpeed:
        """Hold ``speed_mps`` over ``[start, end]``."""
        self._check_speeds("steady_speed", speed_mps)
        return SteadySpeed(start_dist_m, end_dist_m, start_speed_mps=speed_mps,
                           max_accel_mps2=self.limits.max_accel_mps2, planner=planner)

    def lane_keeping(self, start_dist_m: float, end_dist_m: float, lane_index: int,
                     planner: str = "") -> LaneKeeping:
        """Stay in ``lane_index`` over ``[start, end]``."""
        return LaneKeeping(start_dist_m, end_dist_m, lane_index=lane_index, planner=planner)

    def lane_change_length_m(self, entry_speed_mps: float) -> float:
        """Distance a lane change needs at ``entry_speed_mps`` [m]."""
        return max(entry_speed_mps * self.limits.lane_change_duration_s, self.limits.min_lane_change_length_m)

    def lane_change(self, start_dist_m: float, entry_speed_mps: float, from_lane: int, to_lane: int,
                    planner: str = "") -> LaneChange:
        """A lane change lasting ``lane_change_duration_s`` at the entry speed."""
        self._check_speeds("lane_change", entry_speed_mps)
        length = self.lane_change_length_m(entry_speed_mps)
        return LaneChange(start_dist_m, start_dist_m + length, from_lane=from_lane, to_lane=to_lane,
                          planner=planner)


__all__ = ["VehicleLimits", "ManeuverPlanner"]
