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
- ``guidance_engaged_s`` and the guidance states seen;
- what went wrong, so that a run cannot look clean when it was not: ``alerts`` (SystemAlert
  counts by level, and ``alert_messages``, the distinct ones), ``disengagements`` (leaving
  ENGAGED, with guidance's message as the reason), ``takeover_requests`` (UiInstruction
  ACTION_TAKE_CONTROL episodes), ``overrides`` (the driver took over: RobotStatus
  ``driver_override`` rising edges), ``safety_interventions`` (forward-collision guard
  interventions by level) and ``emergency_interventions`` (EMERGENCY_STOP and COLLISION,
  with their reasons), ``planning_failures``, ``unavailable_plugins`` (while engaged) and
  ``engage_blockers`` (distinct values seen in GuidanceState), ``left_route`` (LEFT_ROUTE
  events), ``capability_losses`` (a SystemCapability field that was present went away) and
  ``capabilities_unavailable`` (never present during the run).

Times in the report are seconds since ``time_origin_s`` (set by the session to the run's
start: 0 on the simulated clock, the wall time at start in real time), so real-time
reports use simulated seconds too.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any

from carma import msgs
from carma.core.node import Node
from carma.msgs import carma_msgs, topics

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


#: The SystemCapability fields, in the order the summary lists them.
CAPABILITY_FIELDS = ("position", "forward_sensing", "lon_control", "lat_control", "v2x", "cellular")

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
    alerts: dict[str, int] = field(default_factory=dict)
    alert_messages: dict[tuple[str, str, str], dict] = field(default_factory=dict)
    disengagements: list[dict] = field(default_factory=list)
    takeover_requests: list[dict] = field(default_factory=list)
    takeover_flag_raised: int = 0
    takeover_flag: bool = False
    overrides: list[dict] = field(default_factory=list)
    override_active: bool = False
    interventions: dict[str, int] = field(default_factory=dict)
    emergency: list[dict] = field(default_factory=list)
    intervention_level: int = 0
    planning_failures: int = 0
    guard_interventions_reported: int = 0
    unavailable_plugins: dict[str, float] = field(default_factory=dict)
    engage_blockers: dict[str, float] = field(default_factory=dict)
    capability_losses: dict[str, float] = field(default_factory=dict)
    capabilities_seen: set[str] = field(default_factory=set)  # ever reported present
    capabilities_down: set[str] = field(default_factory=set)  # lost after being present, not back yet
    capability_reasons: dict[str, str] = field(default_factory=dict)  # latest reason per missing capability
    left_route: list[dict] = field(default_factory=list)
    collisions: list[dict] = field(default_factory=list)


def _constant_names(msg_type: Any) -> dict[int, str]:
    """Value -> name of a message type's integer constants (e.g. SystemAlert levels)."""
    return {v: k for k, v in vars(msg_type).items() if k.isupper() and isinstance(v, int)
            and not isinstance(v, bool)}


_ALERT_NAMES = _constant_names(carma_msgs.SystemAlert)
_INTERVENTION_NAMES = _constant_names(carma_msgs.SafetyIntervention)
_EMERGENCY_LEVELS = (carma_msgs.SafetyIntervention.EMERGENCY_STOP, carma_msgs.SafetyIntervention.COLLISION)
MAX_LISTED = 50  # per list in the report: enough to read, bounded on long runs
TAKEOVER_EPISODE_GAP_S = 2.0  # take-control instructions closer than this are one request


class _MetricsNode(Node):
    """Subscribes the topics the metrics need; owned by :class:`VehicleMetrics`."""

    def on_configure(self) -> None:
        owner: VehicleMetrics = self.params["owner"]
        v = owner.vehicle_id
        for spec, callback in (
                (topics.SIM_TRUTH, owner.on_truth),
                (topics.SIM_SURROUNDINGS, owner.on_surroundings),
                (topics.ROUTE_STATE, owner.on_route_state),
                (topics.ROUTE_EVENT, owner.on_route_event),
                (topics.GUIDANCE_PLAN, owner.on_plan),
                (topics.GUIDANCE_STATE, owner.on_guidance_state),
                (topics.MOBILITY_REQUEST_OUTBOUND, owner.on_request_out),
                (topics.MOBILITY_REQUEST_INBOUND, owner.on_request_in),
                (topics.MOBILITY_RESPONSE_INBOUND, owner.on_response_in),
                (topics.MOBILITY_RESPONSE_OUTBOUND, owner.on_response_out),
                (topics.SIM_EVENTS, owner.on_sim_event),
                (topics.CONTROLLER_CMD, owner.on_command),
                (topics.SYSTEM_ALERT, owner.on_alert),
                (topics.SAFETY_INTERVENTION, owner.on_safety_intervention),
                (topics.UI_INSTRUCTIONS, owner.on_instruction),
                (topics.ROBOT_STATUS, owner.on_robot_status),
                (topics.CAPABILITIES, owner.on_capabilities)):
            self.create_subscription(spec.msg_type, spec.under(v), callback)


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
        self.time_origin_s = 0.0  # report times are relative to this (the run's start)

    def attach(self, ctx: Any) -> None:
        self._ctx = ctx
        ctx.add_node(_MetricsNode, "metrics", f"/{self.vehicle_id}/report", {"owner": self})

    def _t(self, msg: Any) -> float:
        """A message's stamp in run seconds."""
        return round(msgs.to_seconds(msg.header.stamp) - self.time_origin_s, 3)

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
        names = _constant_names(carma_msgs.RouteEvent)
        self.s.route_events.append(names.get(msg.event, str(msg.event)))
        if msg.event == carma_msgs.RouteEvent.LEFT_ROUTE and len(self.s.left_route) < MAX_LISTED:
            downtrack = msg.downtrack_m if math.isfinite(msg.downtrack_m) else None
            self.s.left_route.append({"t_s": self._t(msg), "route": msg.route_name,
                                      "downtrack_m": None if downtrack is None else round(downtrack, 1),
                                      "description": msg.description})

    def on_alert(self, msg: Any) -> None:
        s = self.s
        level = _ALERT_NAMES.get(msg.type, str(msg.type))
        s.alerts[level] = s.alerts.get(level, 0) + 1
        key = (level, msg.source, msg.description)
        entry = s.alert_messages.get(key)
        if entry is not None:
            entry["count"] += 1
        elif len(s.alert_messages) < MAX_LISTED:
            s.alert_messages[key] = {"t_s": self._t(msg), "level": level, "source": msg.source,
                                     "description": msg.description, "count": 1}

    def on_safety_intervention(self, msg: Any) -> None:
        s = self.s
        level = int(msg.level)
        # Counted when an intervention starts or escalates, not on every update or release.
        if level != carma_msgs.SafetyIntervention.NONE and level > s.intervention_level:
            name = _INTERVENTION_NAMES.get(level, str(level))
            s.interventions[name] = s.interventions.get(name, 0) + 1
            if level in _EMERGENCY_LEVELS and len(s.emergency) < MAX_LISTED:
                s.emergency.append({"t_s": self._t(msg), "level": name, "reason": msg.reason,
                                    "object_id": int(msg.object_id), "gap_m": round(msg.gap_m, 2),
                                    "host_speed_mps": round(msg.host_speed_mps, 2),
                                    "decel_mps2": round(msg.decel_mps2, 2)})
        s.intervention_level = level

    def on_instruction(self, msg: Any) -> None:
        if msg.action != carma_msgs.UiInstruction.ACTION_TAKE_CONTROL:
            return
        s, t = self.s, self._t(msg)
        last = s.takeover_requests[-1] if s.takeover_requests else None
        if last is not None and last["message"] == msg.msg and t - last["last_t_s"] <= TAKEOVER_EPISODE_GAP_S:
            last["last_t_s"] = t
            return
        s.takeover_requests.append({"t_s": t, "last_t_s": t, "source": msg.source, "message": msg.msg})

    def on_robot_status(self, msg: Any) -> None:
        s = self.s
        if msg.driver_override and not s.override_active and len(s.overrides) < MAX_LISTED:
            s.overrides.append({"t_s": self._t(msg), "guidance_state": s.states[-1] if s.states else ""})
        s.override_active = bool(msg.driver_override)

    def on_capabilities(self, msg: Any) -> None:
        """A loss is a capability that was present and went away (start-up, before the drivers
        are found, is not a loss); one never present is listed as unavailable at the end."""
        s = self.s
        for name in CAPABILITY_FIELDS:
            reason = next((r for r in msg.reasons if r.startswith(f"{name}:")), f"{name}: missing")
            if getattr(msg, name):
                s.capabilities_seen.add(name)
                s.capabilities_down.discard(name)
                s.capability_reasons.pop(name, None)
                continue
            s.capability_reasons[name] = reason
            if name in s.capabilities_seen and name not in s.capabilities_down:
                s.capabilities_down.add(name)
                if reason not in s.capability_losses and len(s.capability_losses) < MAX_LISTED:
                    s.capability_losses[reason] = self._t(msg)

    def on_command(self, msg: Any) -> None:
        if msg.acc_active:
            self.s.acc_active_until = msgs.to_seconds(msg.header.stamp) + self.acc_settle_s

    def on_request_out(self, msg: Any) -> None:
        s = self.s
        s.requests_sent += 1
        if s.first_request_s is None and self._ctx is not None:
            s.first_request_s = self._ctx.now() - self.time_origin_s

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
        if msg.kind == carma_msgs.SimEvent.COLLISION and self.vehicle_id in msg.vehicle_ids:
            if len(self.s.collisions) < MAX_LISTED:
                others = [v for v in msg.vehicle_ids if v != self.vehicle_id]
                self.s.collisions.append({"t_s": self._t(msg), "with": ", ".join(others),
                                          "relative_speed_mps": round(msg.value, 2), "detail": msg.detail})
            return
        if self.vehicle_id in msg.vehicle_ids and msg.kind_name.startswith("lane_change"):
            entry = {"t_s": self._t(msg), "event": msg.kind_name, "detail": msg.detail}
            if self.s.truth_downtrack:  # where (route downtrack of the footprint centre, latest truth)
                entry["downtrack_m"] = round(self.s.truth_downtrack[-1], 1)
            self.s.lane_changes.append(entry)

    def on_plan(self, msg: Any) -> None:
        s = self.s
        t = msgs.to_seconds(msg.header.stamp)
        for planner in {m.planner for m in msg.maneuvers if m.planner}:
            s.planners[planner] = s.planners.get(planner, 0) + 1
            s.first_plan_by.setdefault(planner, round(t - self.time_origin_s, 3))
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
        if s.engaged and not engaged and len(s.disengagements) < MAX_LISTED:
            s.disengagements.append({"t_s": self._t(msg), "to_state": msg.state_name,
                                     "reason": msg.message or msg.engage_blocker or ""})
        s.engaged = engaged
        if msg.message:
            s.last_message = msg.message
        if msg.takeover_requested and not s.takeover_flag:
            s.takeover_flag_raised += 1
        s.takeover_flag = bool(msg.takeover_requested)
        s.planning_failures = max(s.planning_failures, int(msg.planning_failures))
        s.guard_interventions_reported = max(s.guard_interventions_reported, int(msg.safety_interventions))
        # While engaged only: before a route starts and after it ends, plug-ins rightly say
        # they cannot plan, which is not a fault.
        for entry in (msg.unavailable_plugins if engaged else ()):
            if entry not in s.unavailable_plugins and len(s.unavailable_plugins) < MAX_LISTED:
                s.unavailable_plugins[entry] = self._t(msg)
        if msg.engage_blocker and msg.engage_blocker not in s.engage_blockers \
                and len(s.engage_blockers) < MAX_LISTED:
            s.engage_blockers[msg.engage_blocker] = self._t(msg)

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
            "first_engaged_s": rnd(None if s.first_engaged_s is None else s.first_engaged_s - self.time_origin_s, 3),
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
            "alerts": dict(sorted(s.alerts.items())),
            "alert_messages": list(s.alert_messages.values()),
            "disengagements": s.disengagements,
            "takeover_requests": [{k: v for k, v in r.items()} for r in s.takeover_requests[:MAX_LISTED]],
            "takeover_requested_flag_raised": s.takeover_flag_raised,
            "overrides": s.overrides,
            "safety_interventions": dict(sorted(s.interventions.items())),
            "safety_interventions_reported": s.guard_interventions_reported,
            "emergency_interventions": s.emergency,
            "planning_failures": s.planning_failures,
            "unavailable_plugins": [{"plugin": k, "first_t_s": t} for k, t in s.unavailable_plugins.items()],
            "engage_blockers": [{"blocker": k, "first_t_s": t} for k, t in s.engage_blockers.items()],
            "left_route": s.left_route,
            "collisions": s.collisions,
            "capability_losses": [{"reason": k, "first_t_s": t} for k, t in s.capability_losses.items()],
            "capabilities_unavailable": [s.capability_reasons[n] for n in CAPABILITY_FIELDS
                                         if n in s.capability_reasons and n not in s.capabilities_seen],
        }
