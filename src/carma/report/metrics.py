"""Per-vehicle scenario metrics, measured from topics only (so they work on recordings too).

:class:`VehicleMetrics` compares what the platform believes with the simulator's ground
truth and what guidance planned with what the vehicle did:

- ``downtrack_error_rms_m`` and ``lane_index_correct_fraction``: route state against the
  truth located on the same route;
- ``speed_tracking_rms_mps``: actual speed against the planned speed at the actual
  downtrack, while guidance is engaged and its car-following (ACC) override is not lowering
  the command (``acc_active_fraction`` says how often it was);
- ``max_accel_mps2`` / ``max_decel_mps2``: ground-truth acceleration while engaged;
- ``min_time_to_collision_s``: ground truth, to the nearest road user ahead in the host's
  lane that it is closing on (``null`` when it never closed on anyone);
- ``guidance_engaged_s`` and the guidance states seen.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any

from carma import msgs
from carma.core.node import Node
from carma.msgs import carma_msgs

__all__ = ["VehicleMetrics", "planned_speed_at"]


def planned_speed_at(plan: Any, downtrack_m: float) -> float | None:
    """Planned speed of a TrajectoryPlan at ``downtrack_m`` (constant-acceleration maneuvers)."""
    for maneuver in plan.maneuvers:
        if maneuver.dimension != carma_msgs.ManeuverPlan.LONGITUDINAL:
            continue
        d0, d1 = maneuver.start_dist_m, maneuver.end_dist_m
        if d0 <= downtrack_m <= d1:
            v0, v1 = maneuver.start_speed_mps, maneuver.end_speed_mps
            if not (math.isfinite(v0) and math.isfinite(v1)):
                return None
            if d1 - d0 < 1e-6:
                return v1
            fraction = (downtrack_m - d0) / (d1 - d0)
            return math.sqrt(max(0.0, v0 * v0 + (v1 * v1 - v0 * v0) * fraction))
    return None


@dataclass
class _Series:
    count: int = 0
    sum_sq: float = 0.0

    def add(self, error: float) -> None:
        self.count += 1
        self.sum_sq += error * error

    def rms(self) -> float | None:
        return math.sqrt(self.sum_sq / self.count) if self.count else None


@dataclass
class _State:
    truth_times: list[float] = field(default_factory=list)
    truth_downtrack: list[float] = field(default_factory=list)
    truth_lane: list[int] = field(default_factory=list)
    downtrack: _Series = field(default_factory=_Series)
    lane_checks: int = 0
    lane_right: int = 0
    speed: _Series = field(default_factory=_Series)
    acc_samples: int = 0
    acc_active_until: float = -math.inf
    max_accel: float = 0.0
    max_decel: float = 0.0
    min_ttc: float = math.inf
    engaged_s: float = 0.0
    engaged: bool = False
    engaged_since: float | None = None
    first_engaged_s: float | None = None
    states: list[str] = field(default_factory=list)
    plans: list[Any] = field(default_factory=list)
    last_message: str = ""
    route_events: list[str] = field(default_factory=list)
    requests_sent: int = 0
    first_request_s: float | None = None
    requests_received: int = 0
    acks_received: int = 0
    nacks_received: int = 0
    responses_sent: int = 0
    nacks_sent: int = 0
    lane_changes: list[dict] = field(default_factory=list)
    planners: dict[str, int] = field(default_factory=dict)
    first_plan_by: dict[str, float] = field(default_factory=dict)


class _MetricsNode(Node):
    """Subscribes the topics the metrics need; owned by :class:`VehicleMetrics`."""

    def on_configure(self) -> None:
        owner: VehicleMetrics = self.params["owner"]
        v = owner.vehicle_id
        self.create_subscription(carma_msgs.SimVehicleTruth, f"/{v}/sim/truth", owner.on_truth)
        self.create_subscription(carma_msgs.SimObjectList, f"/{v}/sim/surroundings", owner.on_surroundings)
        self.create_subscription(carma_msgs.RouteState, f"/{v}/environment/route_state", owner.on_route_state)
        self.create_subscription(carma_msgs.RouteEvent, f"/{v}/environment/route_event", owner.on_route_event)
        self.create_subscription(carma_msgs.TrajectoryPlan, f"/{v}/guidance/plan", owner.on_plan)
        self.create_subscription(carma_msgs.GuidanceState, f"/{v}/guidance/state", owner.on_guidance_state)
        env = f"/{v}/environment"
        self.create_subscription(carma_msgs.MobilityRequest, f"{env}/mobility_request_outbound", owner.on_request_out)
        self.create_subscription(carma_msgs.MobilityRequest, f"{env}/mobility_request_inbound", owner.on_request_in)
        self.create_subscription(carma_msgs.MobilityResponse, f"{env}/mobility_response_inbound", owner.on_response_in)
        self.create_subscription(carma_msgs.MobilityResponse, f"{env}/mobility_response_outbound",
                                 owner.on_response_out)
        self.create_subscription(carma_msgs.SimEvent, "/sim/events", owner.on_sim_event)
        self.create_subscription(carma_msgs.SpeedAccel, f"/{v}/drivers/controller/cmd", owner.on_command)


class VehicleMetrics:
    """A metric collector (``attach(ctx)``, ``finish() -> dict``) for one CARMA vehicle."""

    def __init__(self, vehicle_id: str, route: Any | None, *, host_length_m: float = 4.8,
                 lane_band_m: float = 1.6, truth_window: int = 600) -> None:
        self.vehicle_id = vehicle_id
        self.name = vehicle_id
        self.route = route
        self.host_length_m = host_length_m
        self.acc_settle_s = 3.0  # after the last ACC-lowered command, samples are still ACC's
        self.lane_band_m = lane_band_m
        self.truth_window = truth_window
        self.s = _State()
        self._pending: list[tuple[float, float, int]] = []
        self._ctx = None

    def attach(self, ctx: Any) -> None:
        self._ctx = ctx
        ctx.add_node(_MetricsNode, "metrics", f"/{self.vehicle_id}/report", {"owner": self})

    # ------------------------------------------------------------------ inputs
    def on_truth(self, msg: Any) -> None:
        s, t = self.s, msgs.to_seconds(msg.header.stamp)
        if self.route is not None:
            position = self.route.locate(msg.latitude_deg, msg.longitude_deg)
            s.truth_times.append(t)
            s.truth_downtrack.append(position.downtrack_m)
            s.truth_lane.append(int(msg.lane_index))
            if self._pending:
                self._score_pending()
            if len(s.truth_times) > self.truth_window:
                del s.truth_times[: self.truth_window // 2]
                del s.truth_downtrack[: self.truth_window // 2]
                del s.truth_lane[: self.truth_window // 2]
            if s.engaged:
                plan_speed = self._planned_speed(position.downtrack_m)
                if plan_speed is not None:
                    # ACC lowering the command (plus the vehicle's lag after it) is not a
                    # tracking error: the plan did not know the leader.
                    if msgs.to_seconds(msg.header.stamp) <= s.acc_active_until:
                        s.acc_samples += 1
                    else:
                        s.speed.add(msg.speed_mps - plan_speed)
        if s.engaged:
            s.max_accel = max(s.max_accel, msg.accel_mps2)
            s.max_decel = max(s.max_decel, -msg.accel_mps2)

    def _truth_at(self, t: float) -> tuple[float, int] | None:
        """Ground-truth downtrack (interpolated) and lane at time ``t``, if truth brackets it."""
        s = self.s
        times = s.truth_times
        i = bisect.bisect_right(times, t + 1e-9) - 1
        if i < 0:
            return None
        if abs(t - times[i]) <= 1e-6:
            return s.truth_downtrack[i], s.truth_lane[i]
        if i + 1 >= len(times) or times[i + 1] - times[i] > 0.25:
            return None  # not bracketed (yet), or a gap in the truth
        w = (t - times[i]) / (times[i + 1] - times[i])
        downtrack = s.truth_downtrack[i] + w * (s.truth_downtrack[i + 1] - s.truth_downtrack[i])
        return downtrack, s.truth_lane[i if w < 0.5 else i + 1]

    def on_route_state(self, msg: Any) -> None:
        if not msg.position_valid:
            return
        t = msgs.to_seconds(msg.header.stamp)
        truth = self._truth_at(t)
        if truth is None:
            self._pending.append((t, msg.downtrack_m, msg.lane_index))
            return
        self._score(msg.downtrack_m, msg.lane_index, truth)

    def _score(self, downtrack_m: float, lane_index: int, truth: tuple[float, int]) -> None:
        s = self.s
        s.downtrack.add(downtrack_m - truth[0])
        s.lane_checks += 1
        s.lane_right += int(lane_index == truth[1])

    def _score_pending(self) -> None:
        """Route states stamped after the newest truth are scored once truth brackets them."""
        keep = []
        for t, downtrack_m, lane_index in self._pending:
            truth = self._truth_at(t)
            if truth is not None:
                self._score(downtrack_m, lane_index, truth)
            elif self.s.truth_times and t >= self.s.truth_times[-1]:
                keep.append((t, downtrack_m, lane_index))
        self._pending = keep[-50:]

    def on_surroundings(self, msg: Any) -> None:
        s = self.s
        for obj in msg.objects:
            if obj.x_m <= 0 or abs(obj.y_m) > self.lane_band_m:
                continue
            closing = -obj.vx_mps
            if closing <= 0.05:
                continue
            gap = obj.x_m - obj.length_m / 2 - self.host_length_m / 2
            s.min_ttc = min(s.min_ttc, max(gap, 0.0) / closing)

    def on_route_event(self, msg: Any) -> None:
        names = {v: k for k, v in vars(carma_msgs.RouteEvent).items() if k.isupper() and isinstance(v, int)}
        self.s.route_events.append(names.get(msg.event, str(msg.event)))

    def on_command(self, msg: Any) -> None:
        if msg.acc_active:
            self.s.acc_active_until = msgs.to_seconds(msg.header.stamp) + self.acc_settle_s

    def on_request_out(self, msg: Any) -> None:
        s = self.s
        s.requests_sent += 1
        if s.first_request_s is None and self._ctx is not None:
            s.first_request_s = self._ctx.now()

    def on_request_in(self, msg: Any) -> None:
        self.s.requests_received += 1

    def on_response_in(self, msg: Any) -> None:
        if msg.is_accepted:
            self.s.acks_received += 1
        else:
            self.s.nacks_received += 1

    def on_response_out(self, msg: Any) -> None:
        self.s.responses_sent += 1
        self.s.nacks_sent += int(not msg.is_accepted)

    def on_sim_event(self, msg: Any) -> None:
        if self.vehicle_id in msg.vehicle_ids and msg.kind_name.startswith("lane_change"):
            self.s.lane_changes.append({"t_s": round(msgs.to_seconds(msg.header.stamp), 3),
                                        "event": msg.kind_name, "detail": msg.detail})

    def on_plan(self, msg: Any) -> None:
        s = self.s
        t = msgs.to_seconds(msg.header.stamp)
        for planner in {m.planner for m in msg.maneuvers if m.planner}:
            s.planners[planner] = s.planners.get(planner, 0) + 1
            s.first_plan_by.setdefault(planner, round(t, 3))
        plans = self.s.plans
        plans.append(msg)
        if len(plans) > 8:
            del plans[0]

    def _planned_speed(self, downtrack_m: float) -> float | None:
        for plan in reversed(self.s.plans):
            if plan.start_dist_m <= downtrack_m <= plan.end_dist_m:
                return planned_speed_at(plan, downtrack_m)
        return None

    def on_guidance_state(self, msg: Any) -> None:
        s, t = self.s, msgs.to_seconds(msg.header.stamp)
        if not s.states or s.states[-1] != msg.state_name:
            s.states.append(msg.state_name)
        engaged = msg.state_name == "ENGAGED"
        if engaged and not s.engaged:
            s.engaged_since = t
            if s.first_engaged_s is None:
                s.first_engaged_s = t
        elif not engaged and s.engaged and s.engaged_since is not None:
            s.engaged_s += t - s.engaged_since
            s.engaged_since = None
        s.engaged = engaged
        if msg.message:
            s.last_message = msg.message

    # ------------------------------------------------------------------ output
    def finish(self) -> dict[str, Any]:
        s = self.s
        engaged_s = s.engaged_s
        if s.engaged and s.engaged_since is not None and self._ctx is not None:
            engaged_s += self._ctx.now() - s.engaged_since

        def rnd(value: float | None, digits: int = 4) -> float | None:
            return None if value is None or not math.isfinite(value) else round(value, digits)

        return {
            "downtrack_error_rms_m": rnd(s.downtrack.rms()),
            "downtrack_samples": s.downtrack.count,
            "lane_index_correct_fraction": rnd(s.lane_right / s.lane_checks if s.lane_checks else None),
            "speed_tracking_rms_mps": rnd(s.speed.rms()),
            "speed_tracking_samples": s.speed.count,
            "acc_active_fraction": rnd(s.acc_samples / (s.acc_samples + s.speed.count)
                                       if s.acc_samples + s.speed.count else None),
            "max_accel_mps2": rnd(s.max_accel),
            "max_decel_mps2": rnd(s.max_decel),
            "min_time_to_collision_s": rnd(s.min_ttc, 3),
            "guidance_engaged_s": rnd(engaged_s, 3),
            "first_engaged_s": rnd(s.first_engaged_s, 3),
            "guidance_states": s.states,
            "guidance_last_message": s.last_message,
            "route_events": s.route_events,
            "mobility": {
                "requests_sent": s.requests_sent, "first_request_s": rnd(s.first_request_s, 3),
                "acks_received": s.acks_received, "nacks_received": s.nacks_received,
                "requests_received": s.requests_received, "responses_sent": s.responses_sent,
                "nacks_sent": s.nacks_sent,
            },
            "lane_changes": s.lane_changes,
            "plans_by_planner": dict(sorted(s.planners.items())),
            "first_plan_by_planner_s": dict(sorted(s.first_plan_by.items())),
        }
