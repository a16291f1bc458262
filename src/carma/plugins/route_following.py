"""Route Following: the default lateral plan -- keep the lane, change where the route says.

The plug-in fills every lateral span the higher-priority plug-ins left free.  It keeps
the current lane, except where the route requires another lane ahead (e.g. to take a
ramp): then, from ``lane_change_lead_m`` before the required stretch, it asks the Lane
Change tactical plug-in to plan the change, one lane at a time.  While Lane Change waits
on a negotiation, Route Following keeps the lane and asks the arbitrator for a delayed
replan.  Being last in priority with Cruising, it guarantees the trajectory is full.
"""

from __future__ import annotations

from carma.guidance.plugins import (
    AlertLevel,
    Dimension,
    LaneKeeping,
    PlanResponse,
    PluginServices,
    RouteView,
    StrategicPlugin,
    Trajectory,
)
from carma.plugins._params import check_known, param_float

__all__ = ["RouteFollowingPlugin", "find_required_lane_change"]


def find_required_lane_change(route: RouteView, lane: int, start_dist_m: float,
                              end_dist_m: float) -> tuple[float, int] | None:
    """First ``(downtrack, required lane)`` in ``[start, end]`` whose required lane is not ``lane``.

    Exact: reads the route's lane spans (one entry per change of lane layout).
    """
    if end_dist_m < start_dist_m:
        return None
    for span in route.lane_spans(start_dist_m, end_dist_m):
        if span.required_lane is not None and span.required_lane != lane:
            return max(span.start_dist_m, start_dist_m), span.required_lane
    return None


class RouteFollowingPlugin(StrategicPlugin):
    """Lane keeping everywhere free, with route-required lane changes through LaneChange.

    Parameters: ``lane_change_lead_m`` (300.0) how far before the required stretch a
    change may start; ``lane_change_plugin`` ("LaneChange") the tactical plug-in to use.
    """

    name = "RouteFollowing"
    version = "1.0.0"
    description = "Keeps the lane and changes lanes where the route requires it."

    def __init__(self, services: PluginServices) -> None:
        super().__init__(services)
        p = services.params
        check_known(p, {"lane_change_lead_m", "lane_change_plugin"}, self.name)
        self.lead_m = param_float(p, "lane_change_lead_m", 300.0, self.name, minimum=0.0)
        self.tactical_name = str(p.get("lane_change_plugin", "LaneChange"))
        self._warned_no_tactical = False

    def loop(self) -> None:
        self.set_available(self.services.route is not None)

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        route = self.services.route
        delay_ms: int | None = None
        for span_start, span_end in trajectory.free_spans(Dimension.LATERAL):
            lane = self._lane_before(trajectory, span_start)
            cursor = span_start
            while cursor < span_end - 0.01:
                change = None
                if route is not None:
                    change = find_required_lane_change(route, lane, cursor,
                                                       min(span_end + self.lead_m, route.length_m))
                window_start = cursor if change is None else max(cursor, change[0] - self.lead_m)
                if change is None or window_start >= span_end - 0.01:
                    self._keep(trajectory, cursor, span_end, lane)
                    break
                window_end = min(change[0], span_end)
                speed = trajectory.planned_speed_at(window_start)
                needed = self.services.maneuver_planner.lane_change_length_m(
                    max(speed if speed is not None else self.services.vehicle.speed_mps, 0.0))
                if window_end - window_start < needed:
                    window_end = span_end  # too late to finish before the stretch: change as soon as possible
                planned = self._ask_lane_change(trajectory, window_start, window_end, change[1])
                if planned is not None:
                    self._keep(trajectory, cursor, planned.start_dist_m, lane)
                    cursor, lane = planned.end_dist_m, planned.end_lane
                    continue
                delay_ms = self._pending_delay(delay_ms)
                self._keep(trajectory, cursor, span_end, lane)
                break
        return PlanResponse(delayed_replan_ms=delay_ms) if delay_ms is not None else None

    def _ask_lane_change(self, trajectory: Trajectory, start: float, end: float, target_lane: int):
        tactical = self.services.tactical_plugin(self.tactical_name)
        if tactical is None:
            if not self._warned_no_tactical:
                self._warned_no_tactical = True
                self.services.alert(AlertLevel.CAUTION,
                                    f"RouteFollowing: the route needs a lane change but {self.tactical_name} "
                                    f"is not available; keeping the lane")
            return None
        before = {id(m) for m in (*trajectory.longitudinal, *trajectory.lateral)}
        work = trajectory.copy()
        try:
            planned = tactical.plan_subtrajectory(work, start, end, target_lane=target_lane)
        except Exception as exc:  # another plug-in's code: keep the lane rather than fail the plan
            self.services.alert(AlertLevel.WARNING, f"RouteFollowing: {self.tactical_name}.plan_subtrajectory "
                                                    f"raised {type(exc).__name__}: {exc}; keeping the lane")
            return None
        if not planned:
            return None
        for maneuver in (*work.longitudinal, *work.lateral):  # what it planned, checked again
            if id(maneuver) not in before:
                trajectory.add_maneuver(maneuver)
        added = [m for m in trajectory.lateral if id(m) not in before]
        return max(added, key=lambda m: m.end_dist_m) if added else None

    def _pending_delay(self, current: int | None) -> int | None:
        tactical = self.services.tactical_plugin(self.tactical_name)
        value = tactical.pending_delay_ms() if tactical is not None else None
        if value is None:
            return current
        return value if current is None else min(current, value)

    def _lane_before(self, trajectory: Trajectory, downtrack_m: float) -> int:
        lane = self.services.vehicle.lane_index
        for maneuver in trajectory.lateral:
            if maneuver.end_dist_m <= downtrack_m + 1e-6:
                lane = maneuver.end_lane
        return max(lane, 0)

    def _keep(self, trajectory: Trajectory, start: float, end: float, lane: int) -> None:
        if end - start > 0.01:
            trajectory.add_maneuver(LaneKeeping(start, end, lane_index=max(lane, 0), planner=self.name))
