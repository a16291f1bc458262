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
override of :class:`~carma.guidance.acc.AccController` when the executor passes one
in: the planned speed is reduced as needed to keep ``min_gap_m + time_gap_s * speed``
behind a slower leader.  This module is the plan vocabulary only: the ACC law lives in
:mod:`carma.guidance.acc`, the :class:`~carma.guidance.planner.ManeuverPlanner` that
builds maneuvers within the vehicle's limits in :mod:`carma.guidance.planner`.

Conventions: distances in metres downtrack, speeds in m/s, accelerations in m/s^2,
acceleration *limits* are positive magnitudes, lane index 0 is the rightmost lane and
a change to the left increases the index.
"""

from __future__ import annotations

import enum
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

from carma.core.vehicle import VehicleCharacteristics
from carma.guidance.errors import ManeuverError

if TYPE_CHECKING:
    from carma.guidance.acc import AccController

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


def check_finite(owner: str, **values: float) -> None:
    """Raise ManeuverError naming ``owner.field`` for the first value that is not a finite number."""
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
        check_finite(type(self).__name__, start_dist_m=self.start_dist_m, end_dist_m=self.end_dist_m)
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
        check_finite(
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
        check_finite(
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


__all__ = [
    "DISTANCE_EPSILON_M",
    "SPEED_EPSILON_MPS",
    "Dimension",
    "LateralAction",
    "ManeuverInputs",
    "LongitudinalCommand",
    "LateralCommand",
    "check_finite",
    "Maneuver",
    "LongitudinalManeuver",
    "SpeedUp",
    "SlowDown",
    "SteadySpeed",
    "LateralManeuver",
    "LaneKeeping",
    "LaneChange",
    "ComplexManeuver",
]
