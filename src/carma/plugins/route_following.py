"""Route Following: the default lateral plan -- keep the lane, change where the route says,
and never stay in a lane that ends.

The plug-in fills every lateral span the higher-priority plug-ins left free.  It keeps
the current lane, except where the route requires another lane ahead (e.g. to take a
ramp): then, from ``lane_change_lead_m`` before the required stretch, it asks the Lane
Change tactical plug-in to plan the change, one lane at a time.  While Lane Change waits
on a negotiation, Route Following keeps the lane and asks the arbitrator for a delayed
replan.  Being last in priority with Cruising, it guarantees the trajectory is full.

Lane ends.  A lane that ends on the route (``route.lane_end_m``: an acceleration lane,
a lane drop) is a constraint, not a hint:

* the merge out of it is asked for (toward the route's required lane, else toward the
  neighbouring lane that continues) and must be finished ``lane_end_margin_m`` before
  the end -- the *stop point*; Lane Change retries at every replan while the host
  approaches (the arbitrator is asked for a replan every ``merge_retry_s``);
* as long as the host is still in the ending lane, the longitudinal plan keeps it able
  to stop at the stop point within the planning deceleration: Route Following plans the
  stop (a SlowDown to 0 at the stop point, starting where that deceleration needs it,
  then standing) and Cruising plans up to it.  The brake point is as late as the
  planning limits allow after speeding up toward the speed limit (:func:`plan_stop`),
  so the host keeps up with the traffic it merges into until it must slow down; then
  the target lane's traffic slides past and gaps come by;
* once a lane change no longer fits before the stop point (or lateral control is not
  available), it asks the driver to take over (``TAKE_CONTROL``), once per lane end.

Lateral control.  When ``VehicleState.lateral_control_ok`` is False (the interface
manager's capability model: no working lateral controller), the plug-in plans lane
keeping only -- no lane change is asked for and no replan is requested for one -- and
says why in :attr:`RouteFollowingPlugin.limitation`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from carma.guidance.plugins import (
    AlertLevel,
    Dimension,
    InstructionAction,
    InstructionType,
    LaneKeeping,
    LongitudinalManeuver,
    PlanResponse,
    PluginServices,
    RouteView,
    SlowDown,
    SteadySpeed,
    StrategicPlugin,
    Trajectory,
)

__all__ = ["RouteFollowingPlugin", "find_required_lane_change", "lane_end_ahead", "StopPlan", "plan_stop",
           "LATERAL_CONTROL_UNAVAILABLE"]

#: Lower bound of a parameter that must be > 0 (``carma.core.params`` bounds are inclusive).
_POSITIVE = 1e-9
#: The reason given when lateral control is not available.
LATERAL_CONTROL_UNAVAILABLE = "lateral control unavailable: lane keeping only, no lane changes"

_SPEED_EPS_MPS = 1e-6


def find_required_lane_change(route: RouteView, lane: int, start_dist_m: float,
                              end_dist_m: float) -> tuple[float, int] | None:
    """First ``(downtrack, required lane)`` in ``[start, end]`` whose required lane is not ``lane``.

    ``lane`` is numbered as at ``start_dist_m``; lanes count from the rightmost present,
    so past the end of a lane to its right (an acceleration lane, a lane drop) the same
    physical lane has a lower number, and it is compared in that span's numbering.
    Exact: reads the route's lane spans (one entry per change of lane layout).
    """
    if end_dist_m < start_dist_m:
        return None
    ends = [end for end in (lane_end_ahead(route, start_dist_m, k) for k in range(max(lane, 0)))
            if end is not None]
    for span in route.lane_spans(start_dist_m, end_dist_m):
        here = lane - sum(1 for end in ends if end <= span.start_dist_m + 1e-6)
        if span.required_lane is not None and span.required_lane != here:
            return max(span.start_dist_m, start_dist_m), span.required_lane + (lane - here)
    return None


def lane_end_ahead(route: RouteView, downtrack_m: float, lane: int) -> float | None:
    """Where ``lane`` ends ahead of ``downtrack_m`` (None: it does not, or the route cannot say)."""
    query = getattr(route, "lane_end_m", None)
    if query is None or lane < 0:
        return None
    end = query(downtrack_m, lane)
    return None if end is None or not math.isfinite(end) else float(end)


@dataclass(frozen=True, slots=True)
class StopPlan:
    """Where to start braking (at ``decel_mps2``, from ``start_speed_mps``) to stand still at ``stop_m``.

    ``feasible`` is False when the stop needs more than the allowed deceleration: then the
    plan brakes at the limit from ``brake_start_m`` and stands still at ``stop_m`` later
    than asked (``stop_m`` is where it stops)."""

    brake_start_m: float
    stop_m: float
    start_speed_mps: float
    decel_mps2: float
    feasible: bool


def plan_stop(start_m: float, speed_mps: float, stop_m: float, max_decel_mps2: float,
              max_accel_mps2: float = 0.0, speed_cap_mps: float = math.inf, lag_s: float = 0.0) -> StopPlan:
    """The latest braking at ``max_decel_mps2`` that stands still at ``stop_m``.

    From ``speed_mps`` at ``start_m`` the host may first speed up at ``max_accel_mps2``
    (0: keep the speed), up to ``speed_cap_mps``: the brake point is where that speed-up
    meets the braking curve, so the host goes as fast as it can while still able to stop
    (in an acceleration lane it keeps up with the traffic it merges into).  If even
    braking at once from ``start_m`` needs more than the limit, the best effort brakes at
    the limit from ``start_m``.

    ``lag_s`` (the actuator lag): the vehicle reaches the brake point still speeding up
    and brakes fully only about ``lag_s`` later, so the brake point is where braking at
    the limit would stop ``v * lag_s`` short of ``stop_m``; the plan's braking to
    ``stop_m`` is then a little gentler than the limit, and the lagging vehicle, braking
    late at up to the limit, still stands at ``stop_m`` and not past it (each replan
    from where it really is then stays feasible).
    """
    v0 = max(speed_mps, 0.0)
    reach = stop_m - start_m
    if lag_s > 0.0:
        lagged = plan_stop(start_m, v0, stop_m, max_decel_mps2, max_accel_mps2, speed_cap_mps)
        short = lagged.start_speed_mps * lag_s
        if lagged.feasible and short > 0.0:
            ahead = plan_stop(start_m, v0, stop_m - short, max_decel_mps2, max_accel_mps2, speed_cap_mps)
            if ahead.feasible:
                v = ahead.start_speed_mps
                decel = v * v / (2.0 * (stop_m - ahead.brake_start_m)) if v > 0.0 else max_decel_mps2
                return StopPlan(ahead.brake_start_m, stop_m, v, decel, True)
            # too close for the margin: brake at once, at what standing at stop_m needs
            decel = v0 * v0 / (2.0 * reach) if reach > 0.0 else max_decel_mps2
            return StopPlan(start_m, stop_m, v0, max(decel, 1e-6), True)
        return lagged
    if v0 * v0 > 2.0 * max_decel_mps2 * max(reach, 0.0) + 1e-9:
        return StopPlan(start_m, start_m + v0 * v0 / (2.0 * max_decel_mps2), v0, max_decel_mps2, False)
    peak2 = v0 * v0
    if max_accel_mps2 > 0.0:
        peak2 = (v0 * v0 * max_decel_mps2 + 2.0 * max_accel_mps2 * max_decel_mps2 * reach) / (
            max_accel_mps2 + max_decel_mps2)
    v_brake = min(math.sqrt(max(peak2, 0.0)), max(speed_cap_mps, 0.0)) if max_accel_mps2 > 0.0 else v0
    return StopPlan(stop_m - v_brake * v_brake / (2.0 * max_decel_mps2), stop_m, v_brake, max_decel_mps2, True)


class RouteFollowingPlugin(StrategicPlugin):
    """Lane keeping everywhere free, with route-required lane changes through LaneChange and
    no staying in a lane that ends.

    Parameters: ``lane_change_lead_m`` (300.0) how far before the required stretch a
    change may start; ``lane_change_plugin`` ("LaneChange") the tactical plug-in to use;
    ``lane_end_margin_m`` (15.0) where, before a lane's end, the merge must be done and
    otherwise the host stands; ``merge_retry_s`` (1.0) how soon to replan while a merge
    out of an ending lane is pending; ``stop_response_s`` (1.0) how much later than the
    actuator lag the vehicle's speed follows a braking plan (the speed loop): the stop's
    brake point is moved ahead by the speed times their sum (see :func:`plan_stop`), so
    the host stands at the stop point, not past it.
    """

    name = "RouteFollowing"
    version = "1.1.0"
    description = "Keeps the lane, changes lanes where the route requires it, leaves lanes that end."

    @dataclass(frozen=True)
    class Params:
        """RouteFollowing's parameters (``guidance.plugin_params.RouteFollowing``)."""

        #: How far before the required stretch a lane change may start [m].
        lane_change_lead_m: float = field(default=300.0, metadata={"min": 0.0, "unit": "m"})
        #: The tactical plug-in that plans lane changes.
        lane_change_plugin: str = "LaneChange"
        #: Where, before a lane's end, the merge must be done; otherwise the host stands there [m].
        lane_end_margin_m: float = field(default=15.0, metadata={"min": 0.0, "unit": "m"})
        #: How soon to replan while a merge out of an ending lane is pending [s] (> 0).
        merge_retry_s: float = field(default=1.0, metadata={"min": _POSITIVE, "unit": "s"})
        #: How much later than the actuator lag the speed follows a braking plan [s].
        stop_response_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s"})

    def __init__(self, services: PluginServices) -> None:
        super().__init__(services)
        p = self.params
        self.lead_m = p.lane_change_lead_m
        self.tactical_name = p.lane_change_plugin
        self.lane_end_margin_m = p.lane_end_margin_m
        self.merge_retry_s = p.merge_retry_s
        self.stop_response_s = p.stop_response_s
        self._warned_no_tactical = False
        self._takeover_for: set[int] = set()  # lane ends (rounded downtrack) a take-over was asked for
        self.limitation = ""  # why the plug-in plans less than it would (empty: it does not)
        self.last_stop: StopPlan | None = None

    def loop(self) -> None:
        self.set_available(self.services.route is not None)
        self._update_limitation()

    def _update_limitation(self) -> bool:
        """True when lane changes may be planned; keeps :attr:`limitation` current (logs changes)."""
        ok = bool(getattr(self.services.vehicle, "lateral_control_ok", True))
        reason = "" if ok else LATERAL_CONTROL_UNAVAILABLE
        if reason != self.limitation:
            self.limitation = reason
            self.services.log.warning(f"RouteFollowing: {reason}") if reason else \
                self.services.log.info("RouteFollowing: lateral control available again")
        return ok

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        route = self.services.route
        can_change = self._update_limitation()
        delay_ms: int | None = None
        ending = self._ending_lane(trajectory, route)
        for span_start, span_end in trajectory.free_spans(Dimension.LATERAL):
            lane = self._lane_before(trajectory, span_start)
            cursor = span_start
            while cursor < span_end - 0.01:
                change = None
                if route is not None and can_change:
                    change = self._needed_change(route, lane, cursor, span_end, ending)
                window_start = cursor if change is None else max(cursor, change[0] - self.lead_m)
                if change is None or window_start >= span_end - 0.01:
                    self._keep(trajectory, cursor, span_end, lane, renumber=True)
                    break
                window_end = min(change[0], span_end)
                speed = trajectory.planned_speed_at(window_start)
                needed = self.services.maneuver_planner.lane_change_length_m(
                    max(speed if speed is not None else self.services.vehicle.speed_mps, 0.0))
                if window_end - window_start < needed:
                    window_end = span_end  # too late to finish before the stretch: change as soon as possible
                if ending is not None and ending[0] == lane:
                    window_end = min(window_end, ending[1] - self.lane_end_margin_m)  # done before the stop point
                planned = self._ask_lane_change(trajectory, window_start, window_end, change[1]) \
                    if window_end > window_start else None
                if planned is not None:
                    self._keep(trajectory, cursor, planned.start_dist_m, lane)
                    cursor, lane = planned.end_dist_m, planned.end_lane
                    continue
                delay_ms = self._pending_delay(delay_ms)
                self._keep(trajectory, cursor, span_end, lane, renumber=True)
                break
        if ending is not None:
            merging = any(m.kind == "LaneChange" and m.start_lane == ending[0] for m in trajectory.lateral)
            delay_ms = self._lane_end_constraint(trajectory, expected_entry_speed_mps, ending,
                                                 can_change, delay_ms, merging)
        return PlanResponse(delayed_replan_ms=delay_ms) if delay_ms is not None else None

    # -- lane ends ----------------------------------------------------------------------
    def _ending_lane(self, trajectory: Trajectory, route: RouteView | None) -> tuple[int, float] | None:
        """``(lane, end downtrack)`` when the lane the host is in ends ahead of the trajectory start."""
        vehicle = self.services.vehicle
        lane = trajectory.lane_before(trajectory.start_dist_m, vehicle.lane_index)
        if route is None or not vehicle.valid or lane < 0:
            return None
        end = lane_end_ahead(route, trajectory.start_dist_m, lane)
        if end is None or end < trajectory.start_dist_m:
            return None
        return lane, end

    def _needed_change(self, route: RouteView, lane: int, cursor: float, span_end: float,
                       ending: tuple[int, float] | None) -> tuple[float, int] | None:
        """The route's required change ahead, or the merge out of a lane that ends."""
        change = find_required_lane_change(route, lane, cursor, min(span_end + self.lead_m, route.length_m))
        if change is not None or ending is None or ending[0] != lane:
            return change
        target = self._merge_target(route, lane, cursor)
        return None if target is None else (ending[1] - self.lane_end_margin_m, target)

    @staticmethod
    def _merge_target(route: RouteView, lane: int, downtrack_m: float) -> int | None:
        """The neighbouring lane that does not end (left first), None when there is none."""
        count = route.lane_count_at(downtrack_m)
        for other in (lane + 1, lane - 1):
            if 0 <= other < count and lane_end_ahead(route, downtrack_m, other) is None:
                return other
        for other in (lane + 1, lane - 1):
            if 0 <= other < count:
                return other
        return None

    def _lane_end_constraint(self, trajectory: Trajectory, entry_speed_mps: float, ending: tuple[int, float],
                             can_change: bool, delay_ms: int | None, merging: bool) -> int | None:
        """Keep the host able to stand at the stop point while it is in the ending lane.

        ``merging``: the trajectory holds the merge; the replan that follows it lifts the
        stop once the host is out of the lane (asked for after the change's duration)."""
        lane, end = ending
        stop_m = end - self.lane_end_margin_m
        vehicle = self.services.vehicle
        limits = self.services.maneuver_planner.limits
        spans = trajectory.free_spans(Dimension.LONGITUDINAL)
        span = next(((a, b) for a, b in spans if a < stop_m + 1e-6), None)
        if span is not None:
            start, span_end = span
            planned = trajectory.planned_speed_at(start) if start > trajectory.start_dist_m + 1e-6 else None
            speed = entry_speed_mps if planned is None else planned
            route = self.services.route
            cap = min((span.speed_limit_mps for span in route.speed_limit_spans(start, max(stop_m, start),
                                                                                   self.services.now())),
                      default=limits.speed_cap_mps) if route is not None else limits.speed_cap_mps
            stop = plan_stop(start, speed, stop_m, limits.max_decel_mps2, limits.max_accel_mps2,
                             min(cap, limits.speed_cap_mps),
                             lag_s=getattr(limits, "actuator_lag_s", 0.0) + self.stop_response_s)
            self.last_stop = stop
            for maneuver in self._stop_maneuvers(stop, span_end, limits.max_decel_mps2):
                trajectory.add_maneuver(maneuver)
        # can a merge still be done before the stop point?
        length = self.services.maneuver_planner.lane_change_length_m(max(vehicle.speed_mps, 0.0))
        too_late = stop_m - vehicle.downtrack_m < length
        if (too_late or not can_change) and round(end) not in self._takeover_for:
            self._takeover_for.add(round(end))
            why = LATERAL_CONTROL_UNAVAILABLE if not can_change else \
                f"no merge possible before {stop_m - vehicle.downtrack_m:.0f} m"
            text = (f"RouteFollowing: lane {lane} ends in {end - vehicle.downtrack_m:.0f} m and {why}; "
                    f"stopping before its end, take control")
            self.services.alert(AlertLevel.WARNING, text)
            self.services.ui.instruct(text, InstructionType.ACK_REQUIRED, InstructionAction.TAKE_CONTROL)
            self.services.log.warning(text)
        if can_change and not too_late:
            if merging:  # let the driver act on the prompt; replan when the change should be done
                wait_s = self.services.maneuver_planner.limits.lane_change_duration_s
            else:
                wait_s = self.merge_retry_s
            retry = int(round(wait_s * 1000.0))
            delay_ms = retry if delay_ms is None else min(delay_ms, retry)
        return delay_ms

    def _stop_maneuvers(self, stop: StopPlan, span_end: float, max_decel: float) -> list[LongitudinalManeuver]:
        """SlowDown from the brake point to the stop (cut at ``span_end``), then standing."""
        out: list[LongitudinalManeuver] = []
        if stop.brake_start_m >= span_end - 0.05 or stop.start_speed_mps <= _SPEED_EPS_MPS:
            if stop.start_speed_mps <= _SPEED_EPS_MPS and span_end > stop.brake_start_m + 0.05:
                out.append(SteadySpeed(stop.brake_start_m, span_end, start_speed_mps=0.0,
                                       max_accel_mps2=max_decel, planner=self.name))
            return out
        end = min(stop.stop_m, span_end)
        v0 = stop.start_speed_mps
        reach = math.sqrt(max(v0 * v0 - 2.0 * stop.decel_mps2 * (end - stop.brake_start_m), 0.0))
        if end < stop.stop_m - 1e-6 and reach > _SPEED_EPS_MPS:
            out.append(SlowDown(stop.brake_start_m, end, start_speed_mps=v0, end_speed_mps=reach,
                                max_accel_mps2=max_decel, planner=self.name))
            return out
        out.append(SlowDown(stop.brake_start_m, stop.stop_m, start_speed_mps=v0, end_speed_mps=0.0,
                            max_accel_mps2=max_decel, planner=self.name))
        if span_end > stop.stop_m + 0.05:
            out.append(SteadySpeed(stop.stop_m, span_end, start_speed_mps=0.0, max_accel_mps2=max_decel,
                                   planner=self.name))
        return out

    # -- lane changes -------------------------------------------------------------------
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
        return max(trajectory.lane_before(downtrack_m, self.services.vehicle.lane_index), 0)

    def _keep(self, trajectory: Trajectory, start: float, end: float, lane: int, *, renumber: bool = False) -> None:
        """Lane keeping in ``lane`` (numbered as at ``start``) over ``[start, end]``.

        With ``renumber`` (the last lateral maneuver of a span) it is cut where a lane to its
        right ends, and continues in the same physical lane under its new, lower number
        (lanes count from the rightmost present), so every piece is in range of the route."""
        lane = max(lane, 0)
        route = self.services.route
        if renumber and route is not None and lane > 0:
            ends = sorted(e for e in (lane_end_ahead(route, start, k) for k in range(lane))
                          if e is not None and start + 0.01 < e < end - 0.01)
            for cut in ends:
                trajectory.add_maneuver(LaneKeeping(start, cut, lane_index=lane, planner=self.name))
                start, lane = cut, max(lane - 1, 0)
        if end - start > 0.01:
            trajectory.add_maneuver(LaneKeeping(start, end, lane_index=lane, planner=self.name))
