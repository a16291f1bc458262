"""The trajectory executor: turns the executing trajectory into commands (10 Hz in v2).

Each :meth:`TrajectoryExecutor.step` asks the trajectory for the maneuvers at the
current downtrack and returns the longitudinal command (for the controller driver,
``carma_msgs/SpeedAccel``) and the lateral command (for the lateral controller,
``carma_msgs/LateralControl``).  A queued trajectory takes over when the vehicle
reaches its start.  Past the end of the last trajectory the executor holds the last
planned speed (with ACC) and the current lane until a new plan arrives.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from carma.guidance.acc import AccController
from carma.guidance.maneuvers import (
    ComplexManeuver,
    LateralAction,
    LateralCommand,
    LongitudinalCommand,
    ManeuverInputs,
)
from carma.guidance.trajectory import JOIN_TOLERANCE_M, Trajectory


@dataclass(frozen=True)
class ExecutorOutput:
    """Commands for one step and what produced them."""

    longitudinal: LongitudinalCommand | None
    lateral: LateralCommand | None
    longitudinal_maneuver: str = ""
    lateral_maneuver: str = ""
    planned_speed_mps: float | None = None
    switched_trajectory: bool = False
    past_end: bool = False


class TrajectoryExecutor:
    """Executes one trajectory, with at most one queued behind it."""

    def __init__(self, acc: AccController | None = None,
                 command_limits: tuple[float, float] | None = None) -> None:
        """``command_limits`` (accel, decel magnitudes in m/s^2): the authority the controller
        gets for plan-following commands, sent as separate acceleration and deceleration
        limits.  Plans use less than that (see
        GuidanceParams.planning_accel_fraction), so a lagging vehicle can catch up with its
        plan; ACC commands keep their own limits."""
        self.acc = acc or AccController()
        self.command_limits = command_limits
        self._current: Trajectory | None = None
        self._queued: Trajectory | None = None
        self._hold: LongitudinalCommand | None = None
        self._hold_lane: int | None = None

    @property
    def current(self) -> Trajectory | None:
        """The trajectory being executed."""
        return self._current

    @property
    def queued(self) -> Trajectory | None:
        """The trajectory that starts when the current one ends."""
        return self._queued

    def run(self, trajectory: Trajectory) -> None:
        """Execute ``trajectory`` now, dropping the current and queued ones."""
        self._current = trajectory
        self._queued = None

    def queue(self, trajectory: Trajectory) -> None:
        """Execute ``trajectory`` once the vehicle reaches its start (replaces any queued one)."""
        if self._current is None:
            self._current = trajectory
        else:
            self._queued = trajectory

    def abort(self) -> None:
        """Drop every trajectory and the ACC state; commands stop."""
        self._current = None
        self._queued = None
        self._hold = None
        self._hold_lane = None
        self.acc.reset()

    def step(self, inputs: ManeuverInputs) -> ExecutorOutput:
        """Commands at ``inputs.downtrack_m``."""
        switched = False
        d = inputs.downtrack_m
        if self._queued is not None and d >= self._queued.start_dist_m - JOIN_TOLERANCE_M:
            self._current, self._queued = self._queued, None
            switched = True
        trajectory = self._current
        if trajectory is None:
            return ExecutorOutput(None, None)
        cplx = trajectory.complex_maneuver
        # before the start, the first maneuvers apply (their profiles clamp)
        query = max(d, trajectory.start_dist_m)
        if cplx is not None and cplx.start_dist_m <= query < cplx.end_dist_m:
            lon = cplx.command_at(inputs, self.acc)
            lat = cplx.lateral_command_at(query)
            self._hold_lane = cplx.lane_index
            self._hold = LongitudinalCommand(lon.speed_mps, lon.max_accel_mps2, max_decel_mps2=lon.max_decel_mps2)
            return ExecutorOutput(lon, lat, cplx.kind, cplx.kind, None, switched)
        lon_m = trajectory.longitudinal_at(query)
        lat_m = trajectory.lateral_at(query)
        past_end = query >= trajectory.end_dist_m
        if lon_m is not None:
            lon = self._with_authority(lon_m.command_at(inputs, self.acc), inputs.speed_mps)
            self._hold = LongitudinalCommand(lon_m.end_speed_mps, lon_m.max_accel_mps2)
            planned = lon_m.planned_speed_at(query)
            lon_name = lon_m.kind
        else:
            hold = self._hold_command(trajectory)
            lon = None if hold is None else self.acc.apply(self._with_authority(hold, inputs.speed_mps), inputs)
            planned = None
            lon_name = "Hold" if lon is not None else ""
        if lat_m is not None:
            lat: LateralCommand | None = lat_m.command_at(query)
            self._hold_lane = lat_m.end_lane
            lat_name = lat_m.kind
        elif self._hold_lane is not None or trajectory.lateral:
            lane = self._hold_lane if self._hold_lane is not None else trajectory.lateral[-1].end_lane
            lat = LateralCommand(LateralAction.KEEP_LANE, lane, trajectory.end_dist_m)
            lat_name = "Hold"
        else:
            lat, lat_name = None, ""
        return ExecutorOutput(lon, lat, lon_name, lat_name, planned, switched, past_end)

    def _with_authority(self, command: LongitudinalCommand, speed_mps: float) -> LongitudinalCommand:
        """A plan-following command gets the controller authority: its own acceleration and
        deceleration limits (``command_limits``), never less than the maneuver planned with."""
        if self.command_limits is None or command.acc_active:
            return command
        accel, decel = self.command_limits
        return replace(command, max_accel_mps2=max(command.max_accel_mps2, accel),
                       max_decel_mps2=max(command.decel_limit_mps2, decel))

    def _hold_command(self, trajectory: Trajectory) -> LongitudinalCommand | None:
        if self._hold is not None:
            return self._hold
        if trajectory.longitudinal:
            last = trajectory.longitudinal[-1]
            return LongitudinalCommand(last.end_speed_mps, last.max_accel_mps2)
        cplx: ComplexManeuver | None = trajectory.complex_maneuver
        if cplx is not None:
            return LongitudinalCommand(cplx.start_speed_mps, cplx.max_accel_mps2)
        return None


__all__ = ["ExecutorOutput", "TrajectoryExecutor"]
