"""CooperativeMerge: merge from an on-ramp under an RSU ramp meter's commands.

CARMA v2 (REFERENCE.md, "Cooperative ramp merge in CARMA v2"; the seed's Integrated Highway
Prototype).  The RSU broadcasts an INFO MobilityRequest (strategy ``Carma/CooperativeMerge``,
location = the meter).  This plug-in, in the vehicle, goes through

``STANDBY``
    listening.  An INFO is answered when the route has the merge ahead and the host is in
    the ramp / acceleration lane (lane 0, a lane the route says ends) within
    ``accept_range_m`` of the meter: a unicast MobilityRequest to the RSU,
    ``MERGE|MAX_ACCEL:..,LAG:..,DIST:..`` (the vehicle's usable acceleration, its driver's
    lateral lag, its distance to the meter);
``REQUESTED``
    waiting for the RSU's MobilityResponse (``response_timeout_s``), sending the same
    request again every ``request_repeat_s`` (the RSU answers a repeat as the first);
``COMMANDED``
    accepted: the plug-in reports ``STATUS|METER_DIST:..,MERGE_DIST:..,SPEED:..,LANE:..`` to
    the RSU every ``status_period_s`` and plans a complex maneuver
    (:class:`RampMeterManeuver`) from the host to the merge point whose command, each
    executor period, is the RSU's latest ``COMMAND|SPEED:..,ACCEL:..,STEERING_ANGLE:..``,
    capped by the route's speed limit and by the **lane-end envelope** (always able to stop
    ``lane_end_margin_m`` before the acceleration lane ends at ``envelope_decel_mps2``); the
    ACC override and the forward-collision guard stay under it;
``MERGING``
    at the merge point: the plug-in plans the lane change into the mainline (a LaneChange
    over the planner's lane-change length, speeding on toward the commanded speed) and keeps
    reporting; if the driver has not started it within ``lane_change_start_s`` (no gap after
    all), it falls back;
``MERGED``
    out of the ramp lane: STATUS for ``final_status_s`` more tells the RSU; the plug-in is done (Cruising,
    RouteFollowing and, in a platoon scenario, Platooning take over);
``FALLBACK``
    a NACK, no answer, stale commands (none for ``stale_command_s``) or a lane change not
    made within ``max_merge_s``: the plug-in stops planning and the vehicle merges **on its
    own within the safety envelope**: RouteFollowing keeps it able to stop before the lane
    end (waiting there if it must) and LaneChange judges the gap from the fused objects
    (its own gap judgement), negotiating when a neighbour is close.

It is available (asked to plan) only in COMMANDED and MERGING.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

from carma.guidance.plugins import (
    ComplexManeuver,
    Dimension,
    LaneChange,
    LongitudinalCommand,
    ManeuverInputs,
    PlanResponse,
    PluginServices,
    StrategicPlugin,
    Trajectory,
)
from carma.msgs import carma_msgs
from carma.msgs.cooperative_merge import (
    STRATEGY,
    Command,
    Info,
    MergeProtocolError,
    format_merge,
    format_status,
    parse_command,
    parse_info,
)

__all__ = ["CooperativeMergeParams", "CooperativeMergePlugin", "MergeState", "RampMeterManeuver"]

_POSITIVE = 1e-9


class MergeState(enum.Enum):
    STANDBY = "standby"
    REQUESTED = "requested"
    COMMANDED = "commanded"
    MERGING = "merging"
    MERGED = "merged"
    FALLBACK = "fallback"


@dataclass(frozen=True)
class CooperativeMergeParams:
    """CooperativeMerge's parameters (``guidance.plugin_params.CooperativeMerge``)."""

    #: The ramp / acceleration lane (route lane index).
    ramp_lane: int = field(default=0, metadata={"min": 0})
    #: INFO is answered from this far before the meter [m].
    accept_range_m: float = field(default=150.0, metadata={"min": 1.0, "unit": "m"})
    #: Acceleration the vehicle offers the RSU [m/s^2] (at most the vehicle's limit).
    max_accel_mps2: float = field(default=1.5, metadata={"min": 0.1, "unit": "m/s^2"})
    #: The driver's lag in starting a prompted lane change [s] (the MERGE request's LAG).
    driver_lag_s: float = field(default=1.3, metadata={"min": 0.0, "unit": "s"})
    #: How long to wait for the RSU's answer to MERGE [s].
    response_timeout_s: float = field(default=3.0, metadata={"min": 0.1, "unit": "s"})
    #: While waiting, the same request is sent again this often (a lost frame is not a refusal) [s].
    request_repeat_s: float = field(default=0.5, metadata={"min": 0.05, "unit": "s"})
    #: STATUS period [s].
    status_period_s: float = field(default=0.1, metadata={"min": 0.02, "max": 2.0, "unit": "s"})
    #: With no COMMAND for this long the plug-in falls back to merging on its own [s].
    stale_command_s: float = field(default=1.0, metadata={"min": 0.1, "unit": "s"})
    #: Keep able to stop this far before the acceleration lane ends [m].
    lane_end_margin_m: float = field(default=10.0, metadata={"min": 0.0, "unit": "m"})
    #: Deceleration of the lane-end envelope [m/s^2] (at most the vehicle's limit).
    envelope_decel_mps2: float = field(default=2.0, metadata={"min": 0.1, "unit": "m/s^2"})
    #: Speed held when commanded without a COMMAND yet: the entry speed, then this decel [m/s^2].
    default_accel_mps2: float = field(default=1.0, metadata={"min": 0.1, "unit": "m/s^2"})
    #: A lane change not started this long after the merge point: fall back [s] (the driver's
    #: lag and a margin: later, stopping before the lane end may no longer be gentle).
    lane_change_start_s: float = field(default=4.0, metadata={"min": 0.5, "unit": "s"})
    #: A lane change not made this long after the merge point: fall back [s].
    max_merge_s: float = field(default=8.0, metadata={"min": 1.0, "unit": "s"})
    #: The host has started its lane change once this far toward the target lane [m].
    lane_change_started_m: float = field(default=0.3, metadata={"min": 0.05, "unit": "m"})
    #: Time before the merge point at which MERGING starts (covers the replan latency) [s].
    merge_lead_s: float = field(default=0.2, metadata={"min": 0.0, "max": 2.0, "unit": "s"})
    #: After the merge, STATUS (with the new lane) goes on this long, so the RSU hears it [s].
    final_status_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s"})
    #: After a NACK or a timeout, ignore the same RSU's INFO for this long [s].
    retry_after_s: float = field(default=30.0, metadata={"min": 0.0, "unit": "s"})


class RampMeterManeuver(ComplexManeuver):
    """The host's reservation up to the merge point; each executor period the plug-in turns the
    RSU's latest COMMAND into the controller's command (see the module docstring)."""

    def __init__(self, plugin: CooperativeMergePlugin, start_dist_m: float, end_dist_m: float,
                 start_speed_mps: float, max_expected_speed_mps: float, lane_index: int,
                 max_accel_mps2: float) -> None:
        super().__init__(start_dist_m, end_dist_m, start_speed_mps, 0.0, max_expected_speed_mps, lane_index,
                         planner=plugin.plugin_name(), max_accel_mps2=max_accel_mps2)
        self._plugin = plugin

    def compute_command(self, inputs: ManeuverInputs) -> LongitudinalCommand:
        return self._plugin.maneuver_command(inputs)

    def command_at(self, inputs: ManeuverInputs, acc: Any = None) -> LongitudinalCommand:
        command = self.compute_command(inputs)
        speed = min(max(command.speed_mps, 0.0), self.max_expected_speed_mps)
        command = LongitudinalCommand(speed, min(command.max_accel_mps2, self.max_accel_mps2),
                                      max_decel_mps2=command.max_decel_mps2)
        if acc is not None and self.uses_acc:
            return acc.apply(command, inputs)
        return command


@dataclass
class _Meter:
    """The RSU this vehicle is dealing with, placed on the host's route."""

    rsu_id: str
    info: Info
    meter_m: float
    merge_m: float
    zone_end_m: float
    heard_s: float


class CooperativeMergePlugin(StrategicPlugin):
    """Follows an RSU ramp meter's commands onto the freeway (see the module docstring)."""

    name = "CooperativeMerge"
    version = "1.0.0"
    description = "Merges from an on-ramp under an RSU ramp meter's speed commands (CARMA v2 cooperative merge)."
    loop_period_s = 0.1
    Params = CooperativeMergeParams
    #: Off until the operator turns it on (scenarios with a ramp meter list it in plugins_on).
    active_by_default = False

    def __init__(self, services: PluginServices) -> None:
        super().__init__(services)
        self.state = MergeState.STANDBY
        self.meter: _Meter | None = None
        self.plan_id: str | None = None
        self.command: Command | None = None
        self.command_s = -math.inf
        self.accepted_s = -math.inf
        self.merging_since_s = -math.inf
        self.merged_s: float | None = None
        self._next_status_s = -math.inf
        self._next_repeat_s = math.inf
        self._retry_rsu: dict[str, float] = {}
        #: Why the plug-in fell back (empty when it did not).
        self.fallback_reason = ""
        #: ``(t_s, state, detail)`` of every transition (tests, logs).
        self.history: list[tuple[float, str, str]] = []
        self.counts = {"info_heard": 0, "requests": 0, "accepted": 0, "refused": 0, "commands": 0, "status_sent": 0,
                       "bad_messages": 0}

    # ---------------------------------------------------------------- lifecycle
    def initialize(self) -> None:
        router = self.services.mobility_router
        if router is not None:
            router.register_request_handler(STRATEGY, self.on_request)
            router.register_operation_handler(STRATEGY, self.on_operation)

    def terminate(self) -> None:
        router = self.services.mobility_router
        if router is not None:
            router.unregister(self.on_request)
            router.unregister(self.on_operation)

    def suspend(self) -> None:
        if self.state in (MergeState.REQUESTED, MergeState.COMMANDED, MergeState.MERGING):
            self._fall_back("suspended by the operator")
        self.set_available(False, "suspended")

    def _to(self, state: MergeState, detail: str = "") -> None:
        self.state = state
        self.history.append((self.services.now(), state.value, detail))
        log = self.services.log
        if log is not None:
            log.info(f"CooperativeMerge: {state.value}{': ' + detail if detail else ''}")

    def _fall_back(self, reason: str) -> None:
        router = self.services.mobility_router
        if self.state is MergeState.REQUESTED and self.plan_id is not None and router is not None:
            router.cancel_request(self.plan_id)
        self.fallback_reason = reason
        if self.meter is not None:
            self._retry_rsu[self.meter.rsu_id] = self.services.now() + self.params.retry_after_s
        self._to(MergeState.FALLBACK, reason)
        self.services.request_replan(f"cooperative merge: {reason}; merging on its own")

    # ---------------------------------------------------------------- messages
    def on_request(self, request: Any, conflicts: Any) -> None:
        """A ``Carma/CooperativeMerge`` request: the RSU's INFO broadcast.  Never answered itself
        (a broadcast needs no answer); the MERGE request goes out on its own."""
        params = getattr(request, "strategy_params", "")
        if not params.startswith("INFO|"):
            return
        try:
            info = parse_info(params)
        except MergeProtocolError as exc:
            self.counts["bad_messages"] += 1
            self.services.log.debug(f"CooperativeMerge: {exc}")
            return
        self.counts["info_heard"] += 1
        self._on_info(request.m_header.sender_id, info, request.location)
        return

    def _on_info(self, rsu_id: str, info: Info, location: Any) -> None:
        now = self.services.now()
        route = self.services.route
        if route is None or not getattr(location, "known", False):
            return
        if self.meter is not None and self.meter.rsu_id == rsu_id:
            self.meter.heard_s = now
        else:
            placed = route.locate_ecef(location.ecef_x_m, location.ecef_y_m, location.ecef_z_m)
            if placed is None:
                return  # the meter is not on our route
            meter_m = float(placed[0])
            merge_m = meter_m + info.merge_dist_m
            self.meter = _Meter(rsu_id, info, meter_m, merge_m, merge_m + info.merge_length_m, now)
        if self.state is MergeState.STANDBY and self._eligible(now):
            self._send_merge_request(now)

    def _eligible(self, now: float) -> bool:
        """In the ramp lane, the merge ahead, within range of the meter, not refused lately."""
        m, p = self.meter, self.params
        vehicle, route = self.services.vehicle, self.services.route
        if m is None or route is None or not vehicle.valid or now < self._retry_rsu.get(m.rsu_id, -math.inf):
            return False
        if vehicle.lane_index != p.ramp_lane or route.lane_end_m(vehicle.downtrack_m, p.ramp_lane) is None:
            return False
        to_meter = m.meter_m - vehicle.downtrack_m
        return -m.info.radius_m <= to_meter <= p.accept_range_m

    def _send_merge_request(self, now: float) -> None:
        router = self.services.mobility_router
        m = self.meter
        if router is None or m is None:
            return
        vehicle = self.services.vehicle
        accel = min(self.params.max_accel_mps2, self.services.maneuver_planner.limits.max_accel_mps2)
        self.counts["requests"] += 1
        self._to(MergeState.REQUESTED, f"asked {m.rsu_id} at {m.meter_m - vehicle.downtrack_m:.1f} m from the meter")
        self.plan_id = router.request(
            STRATEGY, carma_msgs.MobilityRequest.PLAN_UNKNOWN, now, recipient_id=m.rsu_id,
            params=format_merge(accel, self.params.driver_lag_s, m.meter_m - vehicle.downtrack_m),
            on_outcome=self._on_outcome, timeout_s=self.params.response_timeout_s)
        self._next_repeat_s = now + self.params.request_repeat_s

    def _on_outcome(self, outcome: Any) -> None:
        if outcome.plan_id != self.plan_id or self.state is not MergeState.REQUESTED:
            return
        if outcome.accepted:
            self.counts["accepted"] += 1
            self.accepted_s = self.services.now()
            self.command = None
            self._next_status_s = -math.inf
            self._to(MergeState.COMMANDED, f"metered by {self.meter.rsu_id if self.meter else '?'}")
            self._send_status(self.services.now())
            self.services.request_replan("cooperative merge: metered by the RSU")
        else:
            self.counts["refused"] += 1
            self._fall_back("the RSU refused (NACK)" if outcome.nacked_by else
                            f"no answer from the RSU in {self.params.response_timeout_s:.1f} s")

    def on_operation(self, msg: Any) -> None:
        """A ``Carma/CooperativeMerge`` operation: the RSU's COMMAND."""
        m = self.meter
        if (m is None or msg.m_header.sender_id != m.rsu_id or msg.m_header.plan_id != self.plan_id
                or self.state not in (MergeState.COMMANDED, MergeState.MERGING)):
            return
        try:
            command = parse_command(msg.operation_params)
        except MergeProtocolError as exc:
            self.counts["bad_messages"] += 1
            self.services.log.debug(f"CooperativeMerge: {exc}")
            return
        self.counts["commands"] += 1
        self.command = command
        self.command_s = self.services.now()

    def _send_status(self, now: float) -> None:
        router, m = self.services.mobility_router, self.meter
        if router is None or m is None or self.plan_id is None:
            return
        vehicle = self.services.vehicle
        router.operation(STRATEGY, self.plan_id,
                         format_status(m.meter_m - vehicle.downtrack_m, m.merge_m - vehicle.downtrack_m,
                                       max(vehicle.speed_mps, 0.0), int(vehicle.lane_index)),
                         now, recipient_id=m.rsu_id)
        self.counts["status_sent"] += 1
        self._next_status_s = now + self.params.status_period_s

    # ---------------------------------------------------------------- the loop
    def _merged(self) -> bool:
        vehicle, m = self.services.vehicle, self.meter
        return vehicle.valid and (vehicle.lane_index != self.params.ramp_lane
                                  or (m is not None and vehicle.downtrack_m > m.zone_end_m))

    def _lane_change_started(self) -> bool:
        """The host has moved ``lane_change_started_m`` from the ramp lane's centre toward the mainline."""
        vehicle, route = self.services.vehicle, self.services.route
        if route is None:
            return False
        try:
            centre = float(route.lane_center_crosstrack_m(vehicle.downtrack_m, self.params.ramp_lane))
        except Exception:  # noqa: BLE001 - the lane is not there (the route's own error type)
            return True
        return vehicle.crosstrack_m - centre >= self.params.lane_change_started_m

    def loop(self) -> None:
        now = self.services.now()
        state = self.state
        if state is MergeState.REQUESTED and now >= self._next_repeat_s and self.plan_id is not None:
            router = self.services.mobility_router
            if router is not None and router.resend(self.plan_id):
                self._next_repeat_s = now + self.params.request_repeat_s
        if state in (MergeState.COMMANDED, MergeState.MERGING):
            if self._merged():
                self._to(MergeState.MERGED, f"in lane {self.services.vehicle.lane_index}")
                self.merged_s = now
                self._send_status(now)
                self.services.request_replan("cooperative merge: merged")
            elif now - max(self.command_s, self.accepted_s) > self.params.stale_command_s:
                self._fall_back(f"no COMMAND for {now - max(self.command_s, self.accepted_s):.1f} s")
            else:
                if now >= self._next_status_s:
                    self._send_status(now)
                vehicle = self.services.vehicle
                lead = self.params.merge_lead_s * max(vehicle.speed_mps, 0.0)
                if state is MergeState.COMMANDED and self.meter is not None and \
                        vehicle.downtrack_m >= self.meter.merge_m - lead:
                    self.merging_since_s = now
                    self._to(MergeState.MERGING, f"at the merge point ({vehicle.downtrack_m:.1f} m)")
                    self.services.request_replan("cooperative merge: at the merge point")
                elif state is MergeState.MERGING:
                    waited = now - self.merging_since_s
                    if waited > self.params.max_merge_s:
                        self._fall_back(f"no lane change {self.params.max_merge_s:.0f} s after the merge point")
                    elif waited > self.params.lane_change_start_s and not self._lane_change_started():
                        self._fall_back(f"the lane change did not start within {self.params.lane_change_start_s:.1f} s")
        elif state is MergeState.MERGED and self.merged_s is not None and \
                now < self.merged_s + self.params.final_status_s and now >= self._next_status_s:
            self._send_status(now)  # a few more, so the RSU hears the merge even if one is lost
        elif state is MergeState.FALLBACK and self._merged():
            self._to(MergeState.MERGED, f"on its own ({self.fallback_reason})")
        if self.state in (MergeState.COMMANDED, MergeState.MERGING):
            self.set_available(True)
        else:
            self.set_available(False, {MergeState.STANDBY: "no ramp meter session",
                                       MergeState.REQUESTED: "waiting for the ramp meter's answer",
                                       MergeState.MERGED: "merged",
                                       MergeState.FALLBACK: f"merging on its own: {self.fallback_reason}"
                                       }[self.state])

    # ---------------------------------------------------------------- commands
    def maneuver_command(self, inputs: ManeuverInputs) -> LongitudinalCommand:
        """The RSU's COMMAND within the route's limit and the lane-end envelope."""
        p = self.params
        limits = self.services.maneuver_planner.limits
        cmd = self.command
        if cmd is None:  # accepted, first COMMAND not here yet: hold the speed
            speed, accel = inputs.speed_mps, p.default_accel_mps2
        else:
            speed, accel = cmd.speed_mps, cmd.accel_mps2 if cmd.accel_mps2 > 0.0 else p.default_accel_mps2
        route = self.services.route
        if route is not None:
            speed = min(speed, route.speed_limit_at(inputs.downtrack_m, inputs.now_s))
        m = self.meter
        decel = min(p.envelope_decel_mps2, limits.max_decel_mps2)
        if m is not None and self.state is MergeState.COMMANDED:
            room = m.zone_end_m - p.lane_end_margin_m - inputs.downtrack_m
            speed = min(speed, math.sqrt(2.0 * decel * max(room, 0.0)))
        return LongitudinalCommand(max(speed, 0.0), min(accel, limits.max_accel_mps2),
                                   max_decel_mps2=min(max(accel, decel), limits.max_decel_mps2))

    # ---------------------------------------------------------------- planning
    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        if self.state not in (MergeState.COMMANDED, MergeState.MERGING) or self.meter is None:
            return None
        if trajectory.complex_maneuver is not None or trajectory.longitudinal or trajectory.lateral:
            return None  # a higher-priority plug-in planned here
        route = self.services.route
        vehicle = self.services.vehicle
        planner = self.services.maneuver_planner
        limits = planner.limits
        start = trajectory.start_dist_m
        lane = max(trajectory.lane_before(start, vehicle.lane_index), 0)
        entry = max(expected_entry_speed_mps, 0.0)
        now = self.services.now()
        if self.state is MergeState.COMMANDED and self.meter.merge_m > start + 1.0:
            end = self.meter.merge_m
            top = limits.speed_cap_mps
            if route is not None:
                top = min(top, max(s.speed_limit_mps for s in route.speed_limit_spans(start, end, now)))
            trajectory.set_complex_maneuver(RampMeterManeuver(
                self, start, end, min(entry, top), max(top, _POSITIVE), lane, limits.max_accel_mps2))
            return None
        # MERGING (or commanded at the merge point already): the lane change into the mainline,
        # still speeding toward the RSU's merge speed (the gap it chose moves at that speed).
        if lane != self.params.ramp_lane:
            return None
        limit = route.speed_limit_at(start, now) if route is not None else limits.speed_cap_mps
        entry = min(entry, limit)
        target = min(self.command.speed_mps, limit) if self.command is not None else entry
        length = planner.lane_change_length_m(max(entry, target))
        end = start + length
        if not trajectory.is_free(Dimension.LATERAL, start, end) or not trajectory.is_free(
                Dimension.LONGITUDINAL, start, end):
            return None
        trajectory.add_maneuver(LaneChange(start, end, from_lane=lane, to_lane=lane + 1, planner=self.name))
        at = start
        if abs(target - entry) > 0.05:
            change = planner.speed_change_within(start, end, entry, target, planner=self.name)
            trajectory.add_maneuver(change)
            at, entry = change.end_dist_m, change.end_speed_mps
        if end - at > 0.05:
            trajectory.add_maneuver(planner.steady_speed(at, end, entry, planner=self.name))
        return None
