"""Tracking (seed: Guidance.Tracking): compares actual to planned motion and asks for replans.

:class:`TrajectoryTracker` watches the executing trajectory.  It reports

* ``COMPLETION`` once when ``replan_fraction`` (75 %) of it has been consumed, and again
  when the vehicle reaches its end with nothing queued after it;
* ``COMPLEX_COMPLETION`` instead of ``COMPLETION`` for a trajectory ending in a complex
  maneuver;
* ``FAILED`` when the actual speed has differed from the planned speed by more than
  ``max_speed_error_mps`` for ``error_duration_s`` (ignored while the ACC override
  is intentionally slowing the vehicle), or the vehicle is behind the trajectory start
  by more than ``max_behind_m``.

The arbitrator maps these to TRAJECTORY_COMPLETION_ALERT,
COMPLEX_TRAJECTORY_COMPLETION_ALERT and TRAJECTORY_FAILED_EXECUTION.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from carma.guidance.errors import GuidanceConfigError
from carma.guidance.trajectory import Trajectory


class TrackingEvent(enum.Enum):
    """What tracking asks the arbitrator for."""

    COMPLETION = "COMPLETION"
    COMPLEX_COMPLETION = "COMPLEX_COMPLETION"
    FAILED = "FAILED"


@dataclass(frozen=True)
class TrackingParams:
    """Thresholds (v2: replan when 75 % of the trajectory is consumed)."""

    replan_fraction: float = 0.75
    max_speed_error_mps: float = 3.0
    error_duration_s: float = 1.0
    max_behind_m: float = 20.0

    def __post_init__(self) -> None:
        if not 0.0 < self.replan_fraction <= 1.0:
            raise GuidanceConfigError(f"guidance replan_fraction must be in (0, 1], got {self.replan_fraction!r}")
        for key in ("max_speed_error_mps", "error_duration_s", "max_behind_m"):
            value = getattr(self, key)
            if not math.isfinite(value) or value < 0:
                raise GuidanceConfigError(f"guidance tracking {key} must be finite and >= 0, got {value!r}")


@dataclass(frozen=True)
class TrackingSample:
    """One comparison of actual against planned motion."""

    now_s: float
    downtrack_m: float
    speed_mps: float
    planned_speed_mps: float | None
    consumed_fraction: float


class TrajectoryTracker:
    """Follows one trajectory at a time; call :meth:`update` at the executor rate."""

    def __init__(self, params: TrackingParams | None = None) -> None:
        self.params = params or TrackingParams()
        self._trajectory: Trajectory | None = None
        self._alerted_fraction = False
        self._alerted_end = False
        self._failed = False
        self._error_since_s: float | None = None
        self.last_sample: TrackingSample | None = None
        self.squared_error_sum = 0.0
        self.samples = 0

    @property
    def trajectory(self) -> Trajectory | None:
        """The trajectory being tracked."""
        return self._trajectory

    def track(self, trajectory: Trajectory | None) -> None:
        """Start tracking ``trajectory`` (None stops tracking)."""
        self._trajectory = trajectory
        self._alerted_fraction = False
        self._alerted_end = False
        self._failed = False
        self._error_since_s = None

    @property
    def rms_speed_error_mps(self) -> float:
        """RMS of actual minus planned speed over every sample with a plan [m/s]."""
        return math.sqrt(self.squared_error_sum / self.samples) if self.samples else 0.0

    def update(self, now_s: float, downtrack_m: float, speed_mps: float, acc_active: bool = False,
               next_queued: bool = False) -> TrackingEvent | None:
        """Compare and return the event to raise now, if any (each raised once per trajectory)."""
        trajectory = self._trajectory
        if trajectory is None:
            return None
        p = self.params
        consumed = (downtrack_m - trajectory.start_dist_m) / trajectory.length_m
        planned = trajectory.planned_speed_at(downtrack_m)
        self.last_sample = TrackingSample(now_s, downtrack_m, speed_mps, planned, consumed)
        completion = (TrackingEvent.COMPLEX_COMPLETION if trajectory.complex_maneuver is not None
                      else TrackingEvent.COMPLETION)
        if planned is not None and not acc_active:
            error = speed_mps - planned
            self.squared_error_sum += error * error
            self.samples += 1
            if abs(error) > p.max_speed_error_mps:
                if self._error_since_s is None:
                    self._error_since_s = now_s
            else:
                self._error_since_s = None
        else:
            self._error_since_s = None
        if not self._failed:
            behind = trajectory.start_dist_m - downtrack_m > p.max_behind_m
            persistent = self._error_since_s is not None and now_s - self._error_since_s >= p.error_duration_s
            if behind or persistent:
                self._failed = True
                return TrackingEvent.FAILED
        if downtrack_m >= trajectory.end_dist_m and not next_queued and not self._alerted_end:
            self._alerted_end = True
            self._alerted_fraction = True
            return completion
        if consumed >= p.replan_fraction and not self._alerted_fraction:
            self._alerted_fraction = True
            return completion
        return None


__all__ = ["TrackingEvent", "TrackingParams", "TrackingSample", "TrajectoryTracker"]
