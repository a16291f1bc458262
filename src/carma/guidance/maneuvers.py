"""Maneuvers: the building blocks of a trajectory (seed: Guidance.Maneuvers).

A *simple* maneuver describes motion in one dimension between a start and an end
downtrack distance (metres from the start of the route) and can compute a definite
command anywhere in that span:

* longitudinal: :class:`SpeedUp`, :class:`SlowDown`, :class:`SteadySpeed`
* lateral: :class:`LaneKeeping`, :class:`LaneChange`

A *complex* maneuver (:class:`ComplexManeuver`) reserves a block of both dimensions
for real-time control (platooning, speed harmonization); its commands are computed as
it executes and it always ends the trajectory.

Every longitudinal maneuver, simple or complex, applies the car-following (ACC)
override of :class:`AccController` when the executor passes one in: the planned speed
is reduced as needed to keep ``min_gap_m + time_gap_s * speed`` behind a slower
leader.  :class:`ManeuverPlanner` builds maneuvers from an entry speed and the
vehicle's acceleration limits; plug-ins get one from their service locator.

Conventions: distances in metres downtrack, speeds in m/s, accelerations in m/s^2,
acceleration *limits* are positive magnitudes, lane index 0 is the rightmost lane and
a change to the left increases the index.
"""

from __future__ import annotations

import enum
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

from carma.core.vehicle import VehicleCharacteristics
from carma.guidance.errors import ManeuverError

#: The reference vehicle (the shipped default car): where component defaults come from when no
#: vehicle is given.  Guidance itself always builds its components from the real vehicle.
_REFERENCE_VEHICLE = VehicleCharacteristics()

#: Distances closer than this are the same point [m].
DISTANCE_EPSILON_M = 1e-6
#: Speeds closer than this are the same speed [m/s].
SPEED_EPSILON_MPS = 1e-6


class Dimension(enum.Enum):
    """Which half of a trajectory a maneuver occupies."""

    LONGITUDINAL = "longitudinal"
    LATERAL = "lateral"
    COMPLEX = "complex"  # both at once


class LateralAction(enum.IntEnum):
    """Lateral command kinds; values match ``carma_msgs/LateralControl`` constants."""

    KEEP_LANE = 0
    CHANGE_LANE_LEFT = 1
    CHANGE_LANE_RIGHT = 2


@dataclass(frozen=True)
class ManeuverInputs:
    """What a maneuver needs to compute a command at execution time.

    ``leader_gap_m`` is the bumper-to-bumper distance to the nearest vehicle ahead in
    the host's lane and ``leader_speed_mps`` its speed; both ``None`` when there is
    none.  ``lookahead_s``: the speed command is the planned speed this many seconds
    later along the maneuver's profile (about the controller's response lag), so a
    lagging vehicle still tracks the plan and a stopped one starts moving.
    """

    downtrack_m: float
    speed_mps: float
    now_s: float
    leader_gap_m: float | None = None
    leader_speed_mps: float | None = None
    lookahead_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("downtrack_m", "speed_mps", "now_s", "lookahead_s"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ManeuverError(f"ManeuverInputs.{name} must be finite, got {value}")
        if (self.leader_gap_m is None) != (self.leader_speed_mps is None):
            raise ManeuverError("ManeuverInputs: leader_gap_m and leader_speed_mps must both be set or both None")
        if self.lookahead_s < 0.0:
            raise ManeuverError(f"ManeuverInputs.lookahead_s must be >= 0, got {self.lookahead_s}")


@dataclass(frozen=True)
class LongitudinalCommand:
    """A speed command for the controller driver (``carma_msgs/SpeedAccel``).

    ``max_accel_mps2`` is the acceleration magnitude limit to reach the speed with when
    speeding up, ``max_decel_mps2`` the deceleration magnitude limit when slowing down
    (``None``: the same as ``max_accel_mps2``, for one-limit commands); ``acc_active``
    tells whether the car-following override changed the command.
    """

    speed_mps: float
    max_accel_mps2: float
    acc_active: bool = False
    max_decel_mps2: float | None = None

    @property
    def decel_limit_mps2(self) -> float:
        """The deceleration magnitude limit [m/s^2]."""
        return self.max_accel_mps2 if self.max_decel_mps2 is None else self.max_decel_mps2


@dataclass(frozen=True)
class LateralCommand:
    """A lateral command for the lateral controller (``carma_msgs/LateralControl``)."""

    action: LateralAction
    target_lane: int
    end_downtrack_m: float


def _check_finite(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ManeuverError(f"{owner}.{name} must be a finite number, got {value!r}")


@dataclass(frozen=True)
class Maneuver(ABC):
    """Base of every maneuver: a span ``[start_dist_m, end_dist_m]`` of downtrack.

    ``planner`` names the plug-in that planned it (shown on the UI and in the plan).
    """

    dimension: ClassVar[Dimension]
    start_dist_m: float
    end_dist_m: float
    planner: str = field(default="", kw_only=True)

    def __post_init__(self) -> None:
        _check_finite(type(self).__name__, start_dist_m=self.start_dist_m, end_dist_m=self.end_dist_m)
        if self.end_dist_m <= self.start_dist_m + DISTANCE_EPSILON_M:
            raise ManeuverError(
                f"{type(self).__name__}: end_dist_m {self.end_dist_m:.3f} must be after "
                f"start_dist_m {self.start_dist_m:.3f}"
            )

    @property
    def length_m(self) -> float:
        """Length of the maneuver along the route [m]."""
        return self.end_dist_m - self.start_dist_m

    def contains(self, downtrack_m: float) -> bool:
        """True when ``downtrack_m`` lies in ``[start, end)``."""
        return self.start_dist_m <= downtrack_m < self.end_dist_m

    @property
    def kind(self) -> str:
        """Short name of the maneuver type, e.g. ``"SpeedUp"``."""
        return type(self).__name__


# --------------------------------------------------------------------------- ACC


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
        _check_finite(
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


# ------------------------------------------------------------------ longitudinal


@dataclass(frozen=True)
class LongitudinalManeuver(Maneuver):
    """A constant-acceleration speed profile from ``start_speed_mps`` to ``end_speed_mps``.

    ``max_accel_mps2`` is the acceleration magnitude the maneuver may command; the
    profile's own acceleration (``accel_mps2``) never exceeds it.
    """

    dimension: ClassVar[Dimension] = Dimension.LONGITUDINAL
    start_speed_mps: float = 0.0
    end_speed_mps: float = 0.0
    max_accel_mps2: float = _REFERENCE_VEHICLE.max_accel_mps2

    def __post_init__(self) -> None:
        super().__post_init__()
        name = type(self).__name__
        _check_finite(
            name,
            start_speed_mps=self.start_speed_mps,
            end_speed_mps=self.end_speed_mps,
            max_accel_mps2=self.max_accel_mps2,
        )
        if self.start_speed_mps < 0 or self.end_speed_mps < 0:
            raise ManeuverError(f"{name}: speeds must be >= 0, got {self.start_speed_mps}, {self.end_speed_mps}")
        if self.max_accel_mps2 <= 0:
            raise ManeuverError(f"{name}.max_accel_mps2 must be > 0, got {self.max_accel_mps2}")
        self._check_direction()
        if abs(self.accel_mps2) > self.max_accel_mps2 * (1 + 1e-9) + 1e-9:
            raise ManeuverError(
                f"{name}: profile acceleration {self.accel_mps2:.3f} m/s^2 over "
                f"[{self.start_dist_m:.1f}, {self.end_dist_m:.1f}] m exceeds its limit {self.max_accel_mps2:.3f}"
            )

    @property
    def accel_mps2(self) -> float:
        """Signed constant acceleration of the profile [m/s^2]."""
        return (self.end_speed_mps**2 - self.start_speed_mps**2) / (2.0 * self.length_m)

    @property
    def duration_s(self) -> float:
        """Time to drive the maneuver along its profile [s] (inf when it ends stopped at 0)."""
        mean = 0.5 * (self.start_speed_mps + self.end_speed_mps)
        return math.inf if mean <= 0 else self.length_m / mean

    def _check_direction(self) -> None:
        """Subclasses refuse speeds that go the wrong way."""

    def planned_speed_at(self, downtrack_m: float) -> float:
        """Planned speed at ``downtrack_m`` (clamped to the maneuver's span) [m/s]."""
        d = min(max(downtrack_m, self.start_dist_m), self.end_dist_m)
        v2 = self.start_speed_mps**2 + 2.0 * self.accel_mps2 * (d - self.start_dist_m)
        return math.sqrt(max(v2, 0.0))

    def planned_accel_at(self, downtrack_m: float) -> float:
        """Planned acceleration at ``downtrack_m`` [m/s^2]."""
        return self.accel_mps2

    def command_at(self, inputs: ManeuverInputs, acc: AccController | None = None) -> LongitudinalCommand:
        """Speed command at ``inputs.downtrack_m``, with the ACC override when ``acc`` is given."""
        speed = self.planned_speed_at(inputs.downtrack_m)
        if inputs.lookahead_s > 0.0:
            # the planned speed lookahead_s later along the constant-acceleration profile
            low, high = sorted((self.start_speed_mps, self.end_speed_mps))
            speed = min(max(speed + self.accel_mps2 * inputs.lookahead_s, low), high)
        command = LongitudinalCommand(speed, self.max_accel_mps2)
        return acc.apply(command, inputs) if acc is not None else command


@dataclass(frozen=True)
class SpeedUp(LongitudinalManeuver):
    """Accelerate from ``start_speed_mps`` to a higher ``end_speed_mps``."""

    def _check_direction(self) -> None:
        if self.end_speed_mps <= self.start_speed_mps + SPEED_EPSILON_MPS:
            raise ManeuverError(
                f"SpeedUp: end speed {self.end_speed_mps:.3f} must exceed start speed {self.start_speed_mps:.3f}"
            )


@dataclass(frozen=True)
class SlowDown(LongitudinalManeuver):
    """Decelerate from ``start_speed_mps`` to a lower ``end_speed_mps``."""

    def _check_direction(self) -> None:
        if self.end_speed_mps >= self.start_speed_mps - SPEED_EPSILON_MPS:
            raise ManeuverError(
                f"SlowDown: end speed {self.end_speed_mps:.3f} must be below start speed {self.start_speed_mps:.3f}"
            )


@dataclass(frozen=True)
class SteadySpeed(LongitudinalManeuver):
    """Hold one speed; ``end_speed_mps`` defaults to ``start_speed_mps``."""

    end_speed_mps: float = math.nan

    def __post_init__(self) -> None:
        if math.isnan(self.end_speed_mps):
            object.__setattr__(self, "end_speed_mps", self.start_speed_mps)
        super().__post_init__()

    def _check_direction(self) -> None:
        if abs(self.end_speed_mps - self.start_speed_mps) > SPEED_EPSILON_MPS:
            raise ManeuverError(
                f"SteadySpeed: start {self.start_speed_mps:.3f} and end {self.end_speed_mps:.3f} speeds differ"
            )

    @property
    def speed_mps(self) -> float:
        """The held speed [m/s]."""
        return self.start_speed_mps


# ----------------------------------------------------------------------- lateral


@dataclass(frozen=True)
class LateralManeuver(Maneuver):
    """Base of lateral maneuvers: lane at the start and at the end of the span."""

    dimension: ClassVar[Dimension] = Dimension.LATERAL

    @property
    @abstractmethod
    def start_lane(self) -> int:
        """Lane index at the start of the maneuver."""

    @property
    @abstractmethod
    def end_lane(self) -> int:
        """Lane index at the end of the maneuver."""

    @abstractmethod
    def command_at(self, downtrack_m: float) -> LateralCommand:
        """Lateral command at ``downtrack_m``."""


@dataclass(frozen=True)
class LaneKeeping(LateralManeuver):
    """Stay in ``lane_index`` over the span."""

    lane_index: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.lane_index, int) or self.lane_index < 0:
            raise ManeuverError(f"LaneKeeping.lane_index must be an int >= 0, got {self.lane_index!r}")

    @property
    def start_lane(self) -> int:
        return self.lane_index

    @property
    def end_lane(self) -> int:
        return self.lane_index

    def command_at(self, downtrack_m: float) -> LateralCommand:
        return LateralCommand(LateralAction.KEEP_LANE, self.lane_index, self.end_dist_m)


@dataclass(frozen=True)
class LaneChange(LateralManeuver):
    """Move from ``from_lane`` to the adjacent ``to_lane`` within the span.

    In v2 the human driver performs it on a prompt; ``command_at`` gives the action
    and the lane to end in.
    """

    from_lane: int = 0
    to_lane: int = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("from_lane", "to_lane"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise ManeuverError(f"LaneChange.{name} must be an int >= 0, got {value!r}")
        if abs(self.to_lane - self.from_lane) != 1:
            raise ManeuverError(
                f"LaneChange: to_lane {self.to_lane} must be adjacent to from_lane {self.from_lane}"
            )

    @property
    def start_lane(self) -> int:
        return self.from_lane

    @property
    def end_lane(self) -> int:
        return self.to_lane

    @property
    def action(self) -> LateralAction:
        """Left when the lane index grows, else right."""
        return LateralAction.CHANGE_LANE_LEFT if self.to_lane > self.from_lane else LateralAction.CHANGE_LANE_RIGHT

    def command_at(self, downtrack_m: float) -> LateralCommand:
        return LateralCommand(self.action, self.to_lane, self.end_dist_m)


# ----------------------------------------------------------------------- complex


class ComplexManeuver(ABC):
    """Reserves ``[start_dist_m, end_dist_m]`` in both dimensions for real-time control.

    Subclasses (written by plug-ins such as platooning) implement
    :meth:`compute_command`; the base applies the ACC override unless ``uses_acc`` is
    False, holds the lane, and validates the reservation.  The end speed is unknown:
    ``min_expected_speed_mps`` / ``max_expected_speed_mps`` bound what the plug-in
    expects, and ``start_speed_mps`` must match the speed planned before it.
    """

    dimension: ClassVar[Dimension] = Dimension.COMPLEX
    uses_acc: ClassVar[bool] = True

    def __init__(
        self,
        start_dist_m: float,
        end_dist_m: float,
        start_speed_mps: float,
        min_expected_speed_mps: float,
        max_expected_speed_mps: float,
        lane_index: int,
        planner: str = "",
        max_accel_mps2: float = _REFERENCE_VEHICLE.max_accel_mps2,
    ) -> None:
        name = type(self).__name__
        _check_finite(
            name,
            start_dist_m=start_dist_m,
            end_dist_m=end_dist_m,
            start_speed_mps=start_speed_mps,
            min_expected_speed_mps=min_expected_speed_mps,
            max_expected_speed_mps=max_expected_speed_mps,
            max_accel_mps2=max_accel_mps2,
        )
        if end_dist_m <= start_dist_m + DISTANCE_EPSILON_M:
            raise ManeuverError(f"{name}: end_dist_m {end_dist_m:.3f} must be after start_dist_m {start_dist_m:.3f}")
        if not 0 <= min_expected_speed_mps <= max_expected_speed_mps:
            raise ManeuverError(
                f"{name}: need 0 <= min_expected_speed_mps <= max_expected_speed_mps, got "
                f"{min_expected_speed_mps}, {max_expected_speed_mps}"
            )
        if start_speed_mps < 0 or max_accel_mps2 <= 0:
            raise ManeuverError(f"{name}: start_speed_mps must be >= 0 and max_accel_mps2 > 0")
        if not isinstance(lane_index, int) or lane_index < 0:
            raise ManeuverError(f"{name}.lane_index must be an int >= 0, got {lane_index!r}")
        self.start_dist_m = float(start_dist_m)
        self.end_dist_m = float(end_dist_m)
        self.start_speed_mps = float(start_speed_mps)
        self.min_expected_speed_mps = float(min_expected_speed_mps)
        self.max_expected_speed_mps = float(max_expected_speed_mps)
        self.lane_index = lane_index
        self.planner = planner
        self.max_accel_mps2 = float(max_accel_mps2)

    @property
    def length_m(self) -> float:
        """Length of the reservation [m]."""
        return self.end_dist_m - self.start_dist_m

    @property
    def kind(self) -> str:
        """Short name of the maneuver type."""
        return type(self).__name__

    def contains(self, downtrack_m: float) -> bool:
        """True when ``downtrack_m`` lies in ``[start, end)``."""
        return self.start_dist_m <= downtrack_m < self.end_dist_m

    @abstractmethod
    def compute_command(self, inputs: ManeuverInputs) -> LongitudinalCommand:
        """Compute the real-time longitudinal command (implemented by the plug-in)."""

    def command_at(self, inputs: ManeuverInputs, acc: AccController | None = None) -> LongitudinalCommand:
        """The plug-in's command, limited to the expected speeds and overridden by ACC."""
        raw = self.compute_command(inputs)
        if not isinstance(raw, LongitudinalCommand):
            raise ManeuverError(f"{self.kind}.compute_command returned {type(raw).__name__}, not LongitudinalCommand")
        if not math.isfinite(raw.speed_mps) or not math.isfinite(raw.max_accel_mps2):
            raise ManeuverError(f"{self.kind}.compute_command returned a non-finite command {raw}")
        speed = min(max(raw.speed_mps, self.min_expected_speed_mps), self.max_expected_speed_mps)
        accel = min(max(raw.max_accel_mps2, 0.0), self.max_accel_mps2) or self.max_accel_mps2
        command = LongitudinalCommand(speed, accel)
        if acc is not None and self.uses_acc:
            return acc.apply(command, inputs)
        return command

    def lateral_command_at(self, downtrack_m: float) -> LateralCommand:
        """Complex maneuvers hold the lane they start in."""
        return LateralCommand(LateralAction.KEEP_LANE, self.lane_index, self.end_dist_m)

    def __repr__(self) -> str:
        return (
            f"{self.kind}(start_dist_m={self.start_dist_m:.1f}, end_dist_m={self.end_dist_m:.1f}, "
            f"start_speed_mps={self.start_speed_mps:.2f}, planner={self.planner!r})"
        )


# ----------------------------------------------------------------------- planner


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
        _check_finite(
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


__all__ = [
    "DISTANCE_EPSILON_M",
    "SPEED_EPSILON_MPS",
    "Dimension",
    "LateralAction",
    "ManeuverInputs",
    "LongitudinalCommand",
    "LateralCommand",
    "Maneuver",
    "AccParams",
    "AccController",
    "LongitudinalManeuver",
    "SpeedUp",
    "SlowDown",
    "SteadySpeed",
    "LateralManeuver",
    "LaneKeeping",
    "LaneChange",
    "ComplexManeuver",
    "VehicleLimits",
    "ManeuverPlanner",
]
