"""The host path guidance shares with the mobility router (and so with the neighbours).

The host's planned path is the executing trajectory, then the queued one, predicted in
route space (time, downtrack, crosstrack) from where the host is now.  It goes to the
mobility router through the typed seam :class:`HostPlanSink`; the router publishes it as
a MobilityPath and hands it to the conflict detector.

:class:`HostPathSharer` shares a new plan at once, and predicts the shared path again
(``same_plan``: it keeps its plan id) when the host has drifted from it by more than
``tolerance_m`` (an ACC holding it behind a slower leader, a guard intervention) or when
it is ``period_s`` old -- never more often than :data:`HOST_PATH_MIN_REFRESH_S`.  A path
predicted from a stale start puts the host where it is not (a follower would then be
"ahead" of the vehicle it follows).  While the ACC holds the host behind a leader the
prediction never runs faster than that leader.

Pure: no clock, no transport; ``now`` is passed in (seconds), units are SI.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from carma.guidance.conflict_detector import RoutePath
from carma.guidance.errors import GuidanceConfigError
from carma.guidance.maneuvers import LaneChange
from carma.guidance.plugins.route import RouteView
from carma.guidance.trajectory import Trajectory

__all__ = [
    "HOST_PLAN_MAX_POINTS",
    "HOST_PATH_MIN_REFRESH_S",
    "HostPlanSink",
    "MobilityRouterSeam",
    "WarnLog",
    "HostPathSharer",
    "predicted_host_path",
    "planned_crosstrack_m",
]

#: At most this many 0.1 s points of the host plan are shared with the mobility router (60 s).
HOST_PLAN_MAX_POINTS = 600
#: The shared host path is predicted again at most this often [s].
HOST_PATH_MIN_REFRESH_S = 0.5


class HostPlanSink(Protocol):
    """Where the host's planned path goes (the mobility router's host-path input)."""

    def set_host_plan(self, plan: RoutePath, now: float, same_plan: bool = False) -> None:
        """Take ``plan`` as the host's path at ``now`` [s]; ``same_plan``: the current plan predicted again."""
        ...


class MobilityRouterSeam(HostPlanSink, Protocol):
    """What guidance itself calls on its mobility router: the host path and the periodic tick."""

    def tick(self, now: float) -> None:
        """Resolve timed-out requests and republish the host path when due (``now`` in s)."""
        ...


class WarnLog(Protocol):
    """The part of a logger the sharer writes to."""

    def warn(self, msg: str) -> None: ...


def planned_crosstrack_m(trajectories: tuple[Trajectory, ...], downtrack_m: float, route: RouteView | None,
                         fallback_m: float) -> float:
    """Planned crosstrack at ``downtrack_m``: the centre of the planned lane [m].

    The first of ``trajectories`` covering ``downtrack_m`` decides: lane keeping and
    complex maneuvers give their lane's centre, a lane change moves linearly from the
    centre of the lane it leaves to that of the lane it enters.  ``fallback_m`` (the
    vehicle's crosstrack) where nothing is planned, there is no route, or the lane does
    not exist there.
    """
    if route is None:
        return fallback_m

    def centre(lane: int) -> float | None:
        try:
            return float(route.lane_center_crosstrack_m(downtrack_m, lane))
        except Exception:  # the route's own error for a lane that is not there
            return None

    for trajectory in trajectories:
        if not trajectory.start_dist_m - 0.01 <= downtrack_m <= trajectory.end_dist_m + 0.01:
            continue
        cplx = trajectory.complex_maneuver
        if cplx is not None and downtrack_m >= cplx.start_dist_m:
            value = centre(cplx.lane_index)
            return fallback_m if value is None else value
        maneuver = trajectory.lateral_at(downtrack_m)
        if maneuver is None and trajectory.lateral and abs(downtrack_m - trajectory.lateral[-1].end_dist_m) <= 0.5:
            maneuver = trajectory.lateral[-1]
        if maneuver is None:
            continue
        if isinstance(maneuver, LaneChange):
            a, b = centre(maneuver.from_lane), centre(maneuver.to_lane)
            if a is None or b is None:
                return fallback_m
            span = maneuver.end_dist_m - maneuver.start_dist_m
            f = min(max((downtrack_m - maneuver.start_dist_m) / span, 0.0), 1.0) if span > 0 else 1.0
            return a + f * (b - a)
        value = centre(maneuver.end_lane)
        return fallback_m if value is None else value
    return fallback_m


def predicted_host_path(now: float, current: Trajectory, queued: Trajectory | None, downtrack_m: float,
                        crosstrack_m: float, speed_mps: float, speed_cap_mps: float,
                        route: RouteView | None) -> RoutePath:
    """The path the host will drive from ``now``: ``current``, then ``queued``, in route space.

    Starts at the host's ``downtrack_m`` (or the trajectory's start, if later) at
    ``speed_mps``, never faster than ``speed_cap_mps`` (``math.inf``: no cap); at most
    :data:`HOST_PLAN_MAX_POINTS` points.  The router publishes 6 s of it from "now" every
    3 s, and the conflict detector checks requests against all of it.
    """
    cap = speed_cap_mps
    d0 = max(downtrack_m, current.start_dist_m)
    points = current.time_profile(now, d0, min(speed_mps, cap), max_points=HOST_PLAN_MAX_POINTS, max_speed_mps=cap)
    if queued is not None and len(points) < HOST_PLAN_MAX_POINTS:
        end_speed = current.end_speed_mps()
        entry = min(end_speed if end_speed is not None else speed_mps, cap)
        tail = queued.time_profile(points[-1][0], max(points[-1][1], queued.start_dist_m), entry,
                                   max_points=max(1, HOST_PLAN_MAX_POINTS + 1 - len(points)), max_speed_mps=cap)
        points += tail[1:]
    arr = np.asarray(points, dtype=float)
    plans = (current,) if queued is None else (current, queued)
    crosstrack = np.array([planned_crosstrack_m(plans, float(d), route, crosstrack_m) for d in arr[:, 1]])
    return RoutePath(arr[:, 0], arr[:, 1], crosstrack)


class HostPathSharer:
    """Shares the host's predicted path with a :class:`HostPlanSink` and keeps it fresh.

    ``sink`` None (no mobility router) makes every call a no-op.  ``tolerance_m``: the
    drift [m] that triggers a new prediction; ``period_s``: the age [s] that does.  A sink
    that raises is logged to ``log`` and the previous path stays the shared one.
    """

    def __init__(self, sink: HostPlanSink | None, tolerance_m: float, period_s: float, log: WarnLog) -> None:
        if not (math.isfinite(tolerance_m) and tolerance_m > 0.0):
            raise GuidanceConfigError(f"host path: tolerance_m must be a finite number > 0, got {tolerance_m!r}")
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise GuidanceConfigError(f"host path: period_s must be a finite number > 0, got {period_s!r}")
        self.sink = sink
        self.tolerance_m = tolerance_m
        self.period_s = period_s
        self._log = log
        self.shared: RoutePath | None = None  # the path last given to the sink
        self.shared_at_s = -math.inf

    def share(self, now: float, current: Trajectory | None, queued: Trajectory | None, downtrack_m: float,
              crosstrack_m: float, speed_mps: float, speed_cap_mps: float, route: RouteView | None,
              same_plan: bool = False) -> None:
        """Predict the host path from the host's state now and give it to the sink."""
        if self.sink is None or current is None:
            return
        path = predicted_host_path(now, current, queued, downtrack_m, crosstrack_m, speed_mps, speed_cap_mps, route)
        try:
            self.sink.set_host_plan(path, now, same_plan=same_plan)
        except Exception as exc:
            self._log.warn(f"mobility router refused the host plan: {exc}")
            return
        self.shared = path
        self.shared_at_s = now

    def refresh_due(self, now: float, downtrack_m: float) -> bool:
        """True when the shared path should be predicted again (drift or age; see the module doc)."""
        path = self.shared
        if path is None or len(path) == 0 or now - self.shared_at_s < HOST_PATH_MIN_REFRESH_S:
            return False
        drift = abs(float(np.interp(now, path.time_s, path.downtrack_m)) - downtrack_m)
        return drift > self.tolerance_m or now - self.shared_at_s >= self.period_s

    def clear(self, now: float) -> None:
        """No plan any more: forget the shared path and tell the sink to stop announcing one."""
        self.shared = None
        if self.sink is None:
            return
        try:
            self.sink.set_host_plan(RoutePath.empty(), now)
        except Exception as exc:
            self._log.warn(f"mobility router refused to clear the host plan: {exc}")
