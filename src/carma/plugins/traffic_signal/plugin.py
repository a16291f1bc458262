"""TrafficSignal: pass a signalized intersection on green without stopping, or stop smoothly.

The plug-in listens to the Message node's decoded SPAT and MAP (``environment/spat_inbound``,
``environment/map_inbound`` of the host), places every MAP ingress lane's stop line on the
route (:meth:`RouteView.locate_geodetic`), and takes as its approach the nearest stop line
ahead whose lane is the host's lane.  It is available only while such a stop line lies
within ``approach_range_m`` ahead (and until the host is past it); elsewhere it says it is
not available, without a reason (nothing to do is not a fault).

Each plan follows :func:`carma.plugins.traffic_signal.planning.decide` from the
trajectory's start: *pass* leaves the longitudinal plan to the next plug-in (cruising);
*glide* plans a SlowDown to the glide speed held to the stop line; *stop* a SlowDown to a
standstill at the stop point and standing.  A SPAT older than ``spat_timeout_s`` counts as
lost: the approach is then stop-capable (it stops at the line unless it could no longer).
Whenever the host's signal group changes state, its announced times move by more than
``replan_threshold_s``, or the SPAT goes stale or comes back, it asks guidance to replan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from carma.guidance.plugins import (
    Dimension,
    PlanResponse,
    PluginServices,
    SlowDown,
    SteadySpeed,
    StrategicPlugin,
    Trajectory,
)
from carma.msgs import carma_msgs, topics
from carma.plugins.traffic_signal.planning import (
    GREEN,
    RED,
    UNKNOWN,
    YELLOW,
    ApproachLimits,
    Decision,
    SignalView,
    decide,
)

__all__ = ["Approach", "TrafficSignalPlugin", "phase_state"]

_POSITIVE = 1e-6
_SPEED_EPS_MPS = 1e-3
# WGS-84 radii of curvature for small east/north offsets from a MAP's reference point.
_A_M = 6378137.0
_E2 = 6.69437999014e-3

_STATE_OF = {
    "protected-Movement-Allowed": GREEN, "permissive-Movement-Allowed": GREEN,
    "protected-clearance": YELLOW, "permissive-clearance": YELLOW,
    "stop-And-Remain": RED, "stop-Then-Proceed": RED, "dark": RED,
    "pre-Movement": RED, "caution-Conflicting-Traffic": YELLOW,
}


def phase_state(event_state: str) -> str:
    """green / yellow / red / unknown of a J2735 MovementPhaseState name."""
    return _STATE_OF.get(event_state, UNKNOWN)


def offset_to_geodetic(ref_lat_deg: float, ref_lon_deg: float, east_m: float, north_m: float) -> tuple[float, float]:
    """A point ``east_m``/``north_m`` from a reference point (ellipsoidal radii; mm-accurate
    over the few hundred metres of a MAP)."""
    lat = math.radians(ref_lat_deg)
    s2 = math.sin(lat) ** 2
    meridian = _A_M * (1.0 - _E2) / (1.0 - _E2 * s2) ** 1.5
    normal = _A_M / math.sqrt(1.0 - _E2 * s2)
    return (ref_lat_deg + math.degrees(north_m / meridian),
            ref_lon_deg + math.degrees(east_m / (normal * math.cos(lat))))


@dataclass(frozen=True, slots=True)
class Approach:
    """A MAP ingress lane placed on the route."""

    intersection_id: int
    signal_group: int
    stop_line_m: float
    crosstrack_m: float
    lane_id: int


class TrafficSignalPlugin(StrategicPlugin):
    """See the module docstring.  Parameters: :class:`TrafficSignalPlugin.Params`."""

    name = "TrafficSignal"
    version = "1.0.0"
    description = "Uses SPAT/MAP to pass signals on green without stopping, or to stop smoothly at the stop line."

    @dataclass(frozen=True)
    class Params:
        """TrafficSignal's parameters (``guidance.plugin_params.TrafficSignal``)."""

        #: Available when a stop line on the route is this close ahead [m].
        approach_range_m: float = field(default=300.0, metadata={"min": 1.0, "unit": "m"})
        #: A SPAT older than this is lost [s].
        spat_timeout_s: float = field(default=1.0, metadata={"min": 0.1, "unit": "s"})
        #: The host reference stands this far before the stop line (its front is ahead of it) [m].
        stop_margin_m: float = field(default=4.0, metadata={"min": 0.0, "unit": "m"})
        #: Reach the stop point at least this long after the latest start of green [s].
        green_margin_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s"})
        #: Cross the stop line at least this long before the earliest end of green [s].
        clear_margin_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s"})
        #: Planned stops and glides decelerate at most this (and within the vehicle's limit) [m/s^2].
        comfort_decel_mps2: float = field(default=1.5, metadata={"min": _POSITIVE, "unit": "m/s^2"})
        #: Passing assumes at most this acceleration (and the vehicle's limit) [m/s^2].
        comfort_accel_mps2: float = field(default=1.5, metadata={"min": _POSITIVE, "unit": "m/s^2"})
        #: A glide slower than this is a stop instead [m/s].
        min_glide_speed_mps: float = field(default=3.0, metadata={"min": 0.0, "unit": "m/s"})
        #: Speed response after the actuator lag: a stop's braking starts this much earlier [s].
        stop_response_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s"})
        #: Announced times moving by more than this trigger a replan [s].
        replan_threshold_s: float = field(default=0.5, metadata={"min": 0.0, "unit": "s"})
        #: A MAP lane matches the host lane when its stop line is this close to the lane centre [m].
        lane_match_m: float = field(default=1.75, metadata={"min": 0.1, "unit": "m"})

    def __init__(self, services: PluginServices) -> None:
        super().__init__(services)
        self._maps: dict[int, Any] = {}  # intersection id -> MapIntersection
        self._spat: dict[int, tuple[float, dict[int, Any]]] = {}  # id -> (received at, group -> SpatSignal)
        self._approaches: list[Approach] = []
        self._placed_for: tuple[int, tuple] | None = None  # (route identity, map revisions)
        self._last_key: tuple | None = None
        self.last_decision: Decision | None = None
        #: (time, downtrack, entry speed, kind, reason) of every plan (for tests and traces).
        self.decisions: list[tuple[float, float, float, str, str]] = []
        self.spat_received = 0

    # ------------------------------------------------------------------ lifecycle
    def initialize(self) -> None:
        pubsub = self.services.pubsub
        if pubsub is None:
            return
        pubsub.subscribe(carma_msgs.Spat, pubsub.vehicle_topic(topics.SPAT_INBOUND.name), self._on_spat)
        pubsub.subscribe(carma_msgs.Map, pubsub.vehicle_topic(topics.MAP_INBOUND.name), self._on_map)

    def _on_map(self, msg: Any) -> None:
        for inter in msg.intersections:
            old = self._maps.get(inter.intersection_id)
            if old is None or old.revision != inter.revision or len(old.lanes) != len(inter.lanes):
                self._maps[inter.intersection_id] = inter
                self._placed_for = None

    def _on_spat(self, msg: Any) -> None:
        now = self.services.now()
        for inter in msg.intersections:
            self._spat[inter.intersection_id] = (now, {s.signal_group: s for s in inter.signals})
        self.spat_received += 1
        self._maybe_replan(now)

    def loop(self) -> None:
        approach = self.current_approach()
        self.set_available(approach is not None)
        if approach is not None:
            self._maybe_replan(self.services.now())

    # ------------------------------------------------------------------ geometry
    def _place(self) -> list[Approach]:
        route = self.services.route
        if route is None:
            return []
        key = (id(route), tuple(sorted((k, m.revision) for k, m in self._maps.items())))
        if self._placed_for == key:
            return self._approaches
        out = []
        locate = getattr(route, "locate_geodetic", None)
        for inter in self._maps.values():
            for lane in inter.lanes:
                if not lane.is_vehicle_lane or len(lane.x_m) < 2 or not len(lane.signal_groups):
                    continue
                groups = [int(g) for g in lane.signal_groups if int(g)]
                if not groups or locate is None:
                    continue
                stop = locate(*offset_to_geodetic(inter.ref_latitude_deg, inter.ref_longitude_deg,
                                                  float(lane.x_m[0]), float(lane.y_m[0])))
                up = locate(*offset_to_geodetic(inter.ref_latitude_deg, inter.ref_longitude_deg,
                                                float(lane.x_m[1]), float(lane.y_m[1])))
                if stop is None or up is None or up[0] >= stop[0]:
                    continue  # not an ingress lane in the route's direction
                out.append(Approach(inter.intersection_id, groups[0], stop[0], stop[1], int(lane.lane_id)))
        self._approaches = sorted(out, key=lambda a: a.stop_line_m)
        self._placed_for = key
        return self._approaches

    def current_approach(self) -> Approach | None:
        """The nearest stop line ahead in the host's lane within ``approach_range_m``."""
        vehicle = self.services.vehicle
        route = self.services.route
        if route is None or not vehicle.valid:
            return None
        best = None
        for a in self._place():
            ahead = a.stop_line_m - vehicle.downtrack_m
            if ahead < -1.0 or ahead > self.params.approach_range_m:
                continue
            try:
                centre = route.lane_center_crosstrack_m(a.stop_line_m, max(vehicle.lane_index, 0))
            except Exception:  # noqa: BLE001, S112 - the host's lane does not exist at the stop line (a RouteError)
                continue
            if abs(centre - a.crosstrack_m) <= self.params.lane_match_m and (best is None or
                                                                             a.stop_line_m < best.stop_line_m):
                best = a
        return best

    # ------------------------------------------------------------------ signal
    def signal_view(self, approach: Approach, now: float) -> SignalView | None:
        """The approach's signal group from the last SPAT, None when stale or absent."""
        entry = self._spat.get(approach.intersection_id)
        if entry is None or now - entry[0] > self.params.spat_timeout_s:
            return None
        signal = entry[1].get(approach.signal_group)
        if signal is None:
            return None
        state = phase_state(signal.event_state)
        lo = _from_mark(signal.min_end_s, now) if signal.min_end_known else math.inf
        hi = _from_mark(signal.max_end_s, now) if signal.max_end_known else math.inf
        if not math.isfinite(lo) and signal.likely_end_known:
            lo = _from_mark(signal.likely_end_s, now)
        return SignalView(state, lo, max(hi, lo))

    def _maybe_replan(self, now: float) -> None:
        approach = self.current_approach()
        if approach is None:
            self._last_key = None
            return
        view = self.signal_view(approach, now)
        key = (approach.intersection_id, approach.signal_group, None if view is None else view.state)
        times = None if view is None else (now + view.min_change_s, now + view.max_change_s)
        last = self._last_key
        changed = last is None or last[0] != key
        if not changed and times is not None and last[1] is not None:
            changed = any(math.isfinite(a) != math.isfinite(b) or
                          (math.isfinite(a) and abs(a - b) > self.params.replan_threshold_s)
                          for a, b in zip(times, last[1]))
        if changed:
            self._last_key = (key, times)
            # a new approach, a new state or new times: plan with them now
            self.services.request_replan(f"signal {approach.intersection_id}/{approach.signal_group}: "
                                         f"{key[2] or 'SPAT lost'}")

    # ------------------------------------------------------------------ planning
    def limits(self) -> ApproachLimits:
        planner = self.services.maneuver_planner.limits
        route = self.services.route
        vehicle = self.services.vehicle
        limit = planner.speed_cap_mps
        if route is not None:
            limit = min(limit, route.speed_limit_at(vehicle.downtrack_m, self.services.now()))
        p = self.params
        return ApproachLimits(
            speed_limit_mps=limit, accel_mps2=min(p.comfort_accel_mps2, planner.max_accel_mps2),
            comfort_decel_mps2=min(p.comfort_decel_mps2, planner.max_decel_mps2),
            max_decel_mps2=planner.max_decel_mps2, stop_margin_m=p.stop_margin_m,
            green_margin_s=p.green_margin_s, clear_margin_s=p.clear_margin_s,
            min_glide_speed_mps=p.min_glide_speed_mps,
            lag_s=getattr(planner, "actuator_lag_s", 0.0) + p.stop_response_s)

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        approach = self.current_approach()
        if approach is None:
            return None
        now = self.services.now()
        x0 = trajectory.start_dist_m
        if x0 >= approach.stop_line_m - 0.5:
            return None
        limits = self.limits()
        # Signal times count from when the host reaches the trajectory's start: now when the
        # plan starts at the host, later for a plan queued behind the executing one.
        host = self.services.vehicle
        ahead_m = x0 - host.downtrack_m
        lead_s = ahead_m / max(0.5 * (host.speed_mps + expected_entry_speed_mps), 0.5) if ahead_m > 1.0 else 0.0
        view = self.signal_view(approach, now)
        if view is not None and lead_s > 0.0:
            view = SignalView(view.state, view.min_change_s - lead_s, view.max_change_s - lead_s)
            if view.min_change_s <= 0.0:  # the state will have changed by then: unknown which way
                view = None
        decision = decide(x0, expected_entry_speed_mps, approach.stop_line_m, view, limits)
        if self.last_decision is None or self.last_decision.kind != decision.kind:
            self.services.log.info(f"TrafficSignal: {decision.kind} at {x0:.1f} m, {expected_entry_speed_mps:.1f} m/s "
                                   f"({decision.reason})")
        self.last_decision = decision
        self.decisions.append((round(now, 2), round(x0, 1), round(expected_entry_speed_mps, 2), decision.kind,
                               decision.reason))
        if decision.kind == "pass":
            return None
        spans = trajectory.free_spans(Dimension.LONGITUDINAL)
        span = next(((a, b) for a, b in spans if a <= x0 + 1e-6 < b), None)
        if span is None:
            return None
        if decision.kind == "glide":
            self._glide(trajectory, x0, span[1], expected_entry_speed_mps, decision, approach, limits)
        else:
            self._stop(trajectory, x0, span[1], expected_entry_speed_mps, decision.stop_m, limits)
        return None

    def _glide(self, trajectory: Trajectory, x0: float, span_end: float, v0: float, decision: Decision,
               approach: Approach, limits: ApproachLimits) -> None:
        v1 = min(decision.glide_speed_mps, v0)
        end = min(span_end, approach.stop_line_m + 1.0)
        cursor = x0
        if v0 - v1 > _SPEED_EPS_MPS:
            brake_end = min(x0 + (v0 * v0 - v1 * v1) / (2.0 * limits.comfort_decel_mps2), end)
            reach = math.sqrt(max(v0 * v0 - 2.0 * limits.comfort_decel_mps2 * (brake_end - x0), v1 * v1))
            trajectory.add_maneuver(SlowDown(x0, brake_end, start_speed_mps=v0, end_speed_mps=reach,
                                             max_accel_mps2=limits.max_decel_mps2, planner=self.name))
            cursor, v1 = brake_end, reach
        if end - cursor > 0.05:
            trajectory.add_maneuver(SteadySpeed(cursor, end, start_speed_mps=v1,
                                                max_accel_mps2=limits.max_decel_mps2, planner=self.name))

    def _stop(self, trajectory: Trajectory, x0: float, span_end: float, v0: float, stop_m: float,
              limits: ApproachLimits) -> None:
        v0 = max(v0, 0.0)
        if v0 <= _SPEED_EPS_MPS or x0 >= stop_m - 0.05:
            if v0 <= _SPEED_EPS_MPS:
                trajectory.add_maneuver(SteadySpeed(x0, span_end, start_speed_mps=0.0,
                                                    max_accel_mps2=limits.max_decel_mps2, planner=self.name))
                return
            stop_m = x0 + v0 * v0 / (2.0 * limits.max_decel_mps2)  # past the stop point: stand as soon as allowed
        decel = limits.comfort_decel_mps2
        brake_m = stop_m - v0 * v0 / (2.0 * decel) - v0 * limits.lag_s
        if brake_m <= x0:
            brake_m = x0
            decel = min(v0 * v0 / (2.0 * max(stop_m - x0, 1e-3)), limits.max_decel_mps2)
            stop_m = x0 + v0 * v0 / (2.0 * decel)
        else:
            decel = v0 * v0 / (2.0 * (stop_m - brake_m))
        if brake_m >= span_end - 0.05:
            trajectory.add_maneuver(SteadySpeed(x0, span_end, start_speed_mps=v0,
                                                max_accel_mps2=limits.max_decel_mps2, planner=self.name))
            return
        if brake_m > x0 + 0.05:
            trajectory.add_maneuver(SteadySpeed(x0, brake_m, start_speed_mps=v0,
                                                max_accel_mps2=limits.max_decel_mps2, planner=self.name))
        else:
            brake_m = x0
        end = min(stop_m, span_end)
        reach = math.sqrt(max(v0 * v0 - 2.0 * decel * (end - brake_m), 0.0))
        max_decel = max(limits.max_decel_mps2, decel)
        trajectory.add_maneuver(SlowDown(brake_m, end, start_speed_mps=v0,
                                         end_speed_mps=0.0 if end >= stop_m - 1e-6 else reach,
                                         max_accel_mps2=max_decel, planner=self.name))
        if end >= stop_m - 1e-6 and span_end > stop_m + 0.05:
            trajectory.add_maneuver(SteadySpeed(stop_m, span_end, start_speed_mps=0.0,
                                                max_accel_mps2=limits.max_decel_mps2, planner=self.name))


def _from_mark(seconds_of_hour: float, now: float) -> float:
    """Seconds from ``now`` to a TimeMark time (seconds in the hour), within +-30 minutes."""
    dt = (seconds_of_hour - (now % 3600.0)) % 3600.0
    return dt - 3600.0 if dt > 1800.0 else dt
