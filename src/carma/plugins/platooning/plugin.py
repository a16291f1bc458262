"""Platooning: the guidance plug-in that joins, leads, follows and leaves platoons (CARMA v2).

It binds the pure pieces of this package to guidance:

* :class:`~carma.plugins.platooning.negotiation.PlatoonNegotiator` -- states, roster and the
  join-at-rear negotiation -- gets every ``Carma/Platooning`` message and the clock; what it
  returns is sent through the mobility router (requests, answers, operations whose header
  plan id is the platoon id);
* :class:`~carma.plugins.platooning.following.MemberFollowing` -- whom to follow, the radar
  check, the :class:`~carma.plugins.platooning.follower.FollowerController` (CACC, closing,
  ACC fallback) and the guard's cooperative envelope -- runs every loop (10 Hz) while the host
  is a candidate or a follower, and the plug-in plans a
  :class:`~carma.plugins.platooning.following.PlatoonFollowing` complex maneuver that hands its
  command to the executor in the same period (so the acceleration sent in STATUS is the one
  commanded).

Every period the host broadcasts ``STATUS`` (with ``ACCEL``: the commanded acceleration) under
its platoon id; a leader also broadcasts ``INFO`` every 200 ms.  The plug-in publishes its view
(:data:`~carma.msgs.topics.PLATOONING_INFO`) every period and each negotiation, join, departure,
loss and fallback as an event (:data:`~carma.msgs.topics.PLATOONING_EVENTS`, names in
:data:`EVENTS`), which the report reads.

Leaving: when the operator deactivates the plug-in, guidance disengages, the route disables
PLATOONING at the host's position, or a fault takes the forward sensing away, the host
announces its departure (``DEPART``) and plans as a lone vehicle again: the platform's ACC
opens the gap.  A leader leaving names the next member as leader, or dissolves a platoon of two.

The plug-in never avoids collisions with V2X data: the forward-collision guard runs under
every command, and a stale or inconsistent platoon stream puts the follower on the radar ACC.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from carma.guidance.plugins import (
    AlertLevel,
    LongitudinalCommand,
    ManeuverInputs,
    PlanResponse,
    PluginServices,
    RequestDecision,
    ResponseReason,
    StrategicPlugin,
    Trajectory,
)
from carma.msgs import carma_msgs
from carma.plugins.platooning.control import (
    CaccParams,
    GapPolicy,
    LeaderMode,
    LeaderSelector,
)
from carma.plugins.platooning.follower import FollowerConfig, FollowerController
from carma.plugins.platooning.following import Heard, MemberFollowing, PlatoonFollowing
from carma.plugins.platooning.negotiation import (
    NegotiationConfig,
    OutcomeKind,
    PlatoonNegotiator,
    PlatoonState,
)
from carma.plugins.platooning.operations import (
    INFO_PERIOD_S,
    PLATOONING_STRATEGY,
    STATUS_PERIOD_S,
    PlatoonParamsError,
    format_info,
    format_status,
    parse_info,
    parse_status,
)
from carma.plugins.platooning.params import PlatooningParams
from carma.plugins.platooning.reporting import EVENTS, PlatoonReporter

__all__ = ["EVENTS", "PLATOONING_ALGORITHM", "SELF_REAR", "PlatoonFollowing", "PlatooningPlugin"]

#: INFO's REAR from a lone leader: the rear is the sender, whose BSM id is in the header.
SELF_REAR = "SELF"

#: The route's name for this algorithm (``disabled_guidance_algorithms`` in route files).
PLATOONING_ALGORITHM = "PLATOONING"
_OUTCOME_EVENTS = {OutcomeKind.ACCEPTED: "join_accepted", OutcomeKind.REJECTED: "join_rejected",
                   OutcomeKind.TIMED_OUT: "join_timed_out"}
#: An unanswered join request is sent again this often until its 5 s timeout [s].
REQUEST_RESEND_S = 1.0
_POSITIVE = 1e-9


class PlatooningPlugin(StrategicPlugin):
    """CARMA v2's platooning strategy (module docstring); parameters in :class:`Params`."""

    name = "Platooning"
    version = "1.0.0"
    description = "Joins platoons at the rear, follows with a string-stable CACC, leads, and leaves."
    loop_period_s = 0.1
    #: Platooning changes how the vehicle drives with others: the operator turns it on.
    active_by_default = False

    Params = PlatooningParams

    def __init__(self, services: PluginServices) -> None:
        super().__init__(services)
        p = self.params
        self.policy = GapPolicy(p.time_gap_s, p.standstill_m)
        cacc = CaccParams(kp_per_s2=p.kp_per_s2, kd_per_s=p.kd_per_s, ff_lead_s=p.ff_lead_s, ff_lag_s=p.ff_lag_s,
                          max_accel_mps2=p.max_accel_mps2, max_decel_mps2=p.max_decel_mps2,
                          max_data_age_s=p.max_data_age_s, predict_after_s=p.predict_after_s,
                          speed_gain_per_s=p.speed_gain_per_s)
        self.follower = FollowerController(FollowerConfig(self.policy, cacc, closing_speed_mps=p.closing_speed_mps,
                                                          closing_accel_mps2=p.closing_accel_mps2,
                                                          rejoin_fresh_s=p.rejoin_fresh_s))
        self.selector = LeaderSelector(LeaderMode(p.leader_mode))
        self._negotiation_config = NegotiationConfig(
            max_size=p.max_platoon_size, max_join_gap_m=p.max_join_gap_m, max_join_time_gap_s=p.max_join_time_gap_s,
            negotiation_timeout_s=p.negotiation_timeout_s, join_completion_timeout_s=p.join_completion_timeout_s,
            join_gap_m=p.join_gap_m, member_timeout_periods=max(int(round(p.member_timeout_s / STATUS_PERIOD_S)), 1))
        self.negotiator: PlatoonNegotiator | None = None
        self._heard: dict[str, Heard] = {}
        self._target: tuple[str, str] | None = None   # candidate: (platoon id, rear BSM id)
        self.following = MemberFollowing(services, p, self.policy, self.follower, self.selector, self._event)
        self._following = False  # following as of the last loop (a change asks for a replan)
        self._last_info_s = -math.inf
        self._behind_platoon_s = -math.inf  # last INFO of a platoon whose rear is just ahead
        self._request_sent_s = -math.inf  # when the pending join request was last sent
        self.reporter = PlatoonReporter(None, p.max_platoon_size, p.time_gap_s)
        #: Malformed platooning messages dropped (one log line each).
        self.malformed = 0

    # -- lifecycle ---------------------------------------------------------------------
    def initialize(self) -> None:
        router = self.services.mobility_router
        if router is not None:
            router.register_request_handler(PLATOONING_STRATEGY, self.on_request)
            router.register_operation_handler(PLATOONING_STRATEGY, self.on_operation)
        self.reporter = PlatoonReporter(self.services.pubsub, self.params.max_platoon_size, self.params.time_gap_s)

    def suspend(self) -> None:
        self._stop("the plug-in was deactivated")

    def terminate(self) -> None:
        self._stop("guidance shut down")
        router = self.services.mobility_router
        if router is not None:
            router.unregister(self.on_request)
            router.unregister(self.on_operation)

    def _stop(self, why: str) -> None:
        negotiator = self.negotiator
        if negotiator is None:
            return
        now = self.services.now()
        self._leave(now, why)
        negotiator.deactivate(now)
        self._sync_events(now)
        self._publish_info(now)
        self.negotiator = None
        self._reset_following()
        if self._following:
            self._following = False
            self.services.request_replan("platooning: stopped")

    def _reset_following(self) -> None:
        self.following.reset()
        self._target = None

    # -- the loop ----------------------------------------------------------------------
    def _why_unavailable(self) -> str:
        vehicle = self.services.vehicle
        route = self.services.route
        if route is None:
            return "no active route"
        if not vehicle.valid:
            return "the host is not located on the route"
        if not self.services.guidance_engaged:
            return "guidance is not engaged"
        if route.is_algorithm_disabled_at(vehicle.downtrack_m, PLATOONING_ALGORITHM):
            return "the route disables PLATOONING here"
        required = route.required_lane_at(vehicle.downtrack_m)
        if required is not None and vehicle.lane_index != required:
            # a platoon member holds its lane: reach the lane the route requires first
            return f"the route requires lane {required} here (the host is in lane {vehicle.lane_index})"
        if not vehicle.forward_sensing_ok:
            return "no forward sensing (radar): platooning needs it under the CACC"
        if self.services.mobility_router is None:
            return "no mobility router (V2X)"
        return ""

    def loop(self) -> None:
        now = self.services.now()
        reason = self._why_unavailable()
        self.set_available(not reason, reason)
        if reason:
            negotiator = self.negotiator
            if negotiator is not None:
                if negotiator.roster.size > 1 or negotiator.state is PlatoonState.CANDIDATE_FOLLOWER:
                    self.services.alert(AlertLevel.CAUTION, f"Platooning: leaving the platoon: {reason}")
                self._stop(reason)
            return
        negotiator = self.negotiator
        if negotiator is None:
            router = self.services.mobility_router
            negotiator = self.negotiator = PlatoonNegotiator(router.config.host_static_id, router.config.host_bsm_id,
                                                             self._negotiation_config, router.new_plan_id)
            negotiator.activate(now)
            self.reporter.start(negotiator)
        vehicle = self.services.vehicle
        was_following = self._following
        for outcome in negotiator.tick(now):
            self._event(now, _OUTCOME_EVENTS[outcome.kind], outcome.leader_id, f"plan {outcome.plan_id}")
        pending = negotiator.pending_request
        if pending is not None and now - self._request_sent_s >= REQUEST_RESEND_S - 1e-6:
            # no answer yet: the request or the answer may have been lost (7 % at 200 m on the
            # default DSRC model, 36 % at 20 % loss): send it again within the 5 s negotiation
            if self.services.mobility_router.resend(pending):
                self._request_sent_s = now
        if negotiator.state is PlatoonState.CANDIDATE_FOLLOWER and self._target is not None:
            rear = self._target_rear()
            if rear is not None:
                gap = rear.downtrack_m + rear.speed_mps * (now - rear.sent_s) - vehicle.downtrack_m \
                    - self.params.vehicle_length_m
                negotiator.candidate_progress(gap, now)
        self._sync_events(now)
        following = negotiator.state in (PlatoonState.FOLLOWER, PlatoonState.CANDIDATE_FOLLOWER)
        if following:
            self._follow(now)
        elif was_following:
            self._reset_following()
        if following != was_following:
            self.services.request_replan("platooning: " + ("following" if following else "leading"))
        self._following = following
        cmd_speed, accel = self.following.sent_command(vehicle.speed_mps)
        negotiator.update_host(vehicle.downtrack_m, vehicle.speed_mps, cmd_speed, now, accel)
        self._broadcast(now, cmd_speed, accel)
        self._publish_info(now)

    def _broadcast(self, now: float, cmd_speed: float, accel: float | None) -> None:
        negotiator = self.negotiator
        router = self.services.mobility_router
        state = negotiator.state
        vehicle = self.services.vehicle
        if state in (PlatoonState.LEADER, PlatoonState.LEADER_WAITING, PlatoonState.FOLLOWER):
            router.operation(PLATOONING_STRATEGY, negotiator.platoon_id,
                             format_status(cmd_speed, vehicle.downtrack_m, max(vehicle.speed_mps, 0.0), accel), now)
        if state in (PlatoonState.LEADER, PlatoonState.LEADER_WAITING) \
                and now - self._last_info_s >= INFO_PERIOD_S - 1e-6:
            self._last_info_s = now
            roster = negotiator.roster
            rear = roster.rear
            # A lone leader is its own rear; guidance does not know the BSM id the Message node
            # uses, so it writes SELF_REAR and a joiner reads the INFO's header (sender_bsm_id).
            rear_bsm = rear.bsm_id if roster.size > 1 and rear is not None and rear.bsm_id else SELF_REAR
            router.operation(PLATOONING_STRATEGY, negotiator.platoon_id,
                             format_info(rear_bsm, roster.length_m(self.params.vehicle_length_m),
                                         max(vehicle.speed_mps, 0.0), roster.size, vehicle.downtrack_m), now)

    # -- following ---------------------------------------------------------------------
    def _target_rear(self) -> Heard | None:
        if self._target is None:
            return None
        platoon_id, rear_bsm = self._target
        host = self.services.vehicle.downtrack_m
        ahead = [h for h in self._heard.values() if h.platoon_id == platoon_id and h.downtrack_m > host]
        by_bsm = [h for h in ahead if h.bsm_id == rear_bsm]
        pool = by_bsm or ahead
        return min(pool, key=lambda h: h.downtrack_m, default=None)

    def _is_ahead_follower(self, sender_id: str) -> bool:
        """True when ``sender_id`` is a follower (not the leader) ahead of the host."""
        negotiator = self.negotiator
        roster = negotiator.roster
        mine, theirs = roster.position(negotiator.host_static_id), roster.position(sender_id)
        return mine is not None and theirs is not None and 0 < theirs < mine

    def _follow(self, now: float) -> None:
        """This period's following: the members ahead in roster order, else the vehicle the
        radar sees directly ahead (a candidate, or a follower whose roster has not filled yet)."""
        negotiator = self.negotiator
        heard: list[tuple[str, Heard]] = []
        if negotiator.state is PlatoonState.FOLLOWER:
            host = negotiator.host_static_id
            downtrack = self.services.vehicle.downtrack_m
            ahead_ids = [m.static_id for m in negotiator.roster.members if m.static_id != host
                         and m.downtrack_m > downtrack]
            heard = [(sid, h) for sid in ahead_ids if (h := self._heard.get(sid)) is not None]
        if not heard:
            # the vehicle directly ahead is the one to follow, whatever platoon id it sends under
            front = self._front_heard()
            heard = [] if front is None else [front]
        self.following.follow(now, heard)

    @property
    def follower_uses_acc(self) -> bool:
        """The follower's command needs the platform's ACC (fallback, or no fresh command)."""
        return self.following.uses_acc

    def follower_command(self, inputs: ManeuverInputs) -> LongitudinalCommand:
        """The command :class:`PlatoonFollowing` sends (the loop's, or the cruise speed under ACC)."""
        return self.following.maneuver_command(inputs)

    def _front_heard(self) -> tuple[str, Heard] | None:
        """The newest STATUS of the vehicle the radar sees directly ahead (matched by BSM id),
        else of the platoon rear the host asked to join behind."""
        radar = self.services.leader()
        if radar is not None and radar.bsm_id:
            bsm = radar.bsm_id.upper()
            for sid, h in self._heard.items():
                if h.bsm_id.upper() == bsm:
                    return sid, h
        rear = self._target_rear()
        if rear is None:
            return None
        return next(((sid, h) for sid, h in self._heard.items() if h is rear), None)

    # -- planning ----------------------------------------------------------------------
    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        negotiator = self.negotiator
        if negotiator is None or negotiator.state not in (PlatoonState.FOLLOWER, PlatoonState.CANDIDATE_FOLLOWER):
            return None  # leading or alone: the other plug-ins plan
        if trajectory.complex_maneuver is not None or trajectory.longitudinal or trajectory.lateral:
            return None
        limits = self.services.maneuver_planner.limits
        vehicle = self.services.vehicle
        start = trajectory.start_dist_m
        end = trajectory.end_dist_m
        route = self.services.route
        top = limits.speed_cap_mps
        if route is not None:
            top = min(top, max(span.speed_limit_mps for span in route.speed_limit_spans(start, end,
                                                                                       self.services.now())))
        lane = trajectory.lane_before(start, vehicle.lane_index)
        trajectory.set_complex_maneuver(PlatoonFollowing(
            self, start, end, max(min(expected_entry_speed_mps, top), 0.0), max(top, _POSITIVE),
            max(lane, 0), max(self.params.max_accel_mps2, limits.max_accel_mps2)))
        return None

    # -- messages ----------------------------------------------------------------------
    def on_operation(self, msg: Any) -> None:
        """A ``Carma/Platooning`` MobilityOperation (STATUS, INFO or DEPART)."""
        negotiator = self.negotiator
        if negotiator is None:
            return
        now = self.services.now()
        header = msg.m_header
        params = msg.operation_params
        try:
            if params.startswith("STATUS|"):
                status = parse_status(params)
                self._heard[header.sender_id] = Heard(header.sender_bsm_id, header.plan_id, status.downtrack_m,
                                                       status.speed_mps, status.cmd_speed_mps, status.accel_mps2,
                                                       min(header.timestamp_ms / 1000.0, now), now)
                negotiator.on_status(header.sender_id, header.sender_bsm_id, header.plan_id, params, now)
            elif params.startswith("INFO|"):
                info = parse_info(params)
                if info.size == 1 and header.sender_bsm_id:
                    info = dataclasses.replace(info, rear_bsm_id=header.sender_bsm_id)  # the leader is the rear
                self._on_info(header.sender_id, header.plan_id, info, now)
            elif params.startswith("DEPART|"):
                ours = header.plan_id == negotiator.platoon_id and header.sender_id in negotiator.roster
                ahead = ours and self._is_ahead_follower(header.sender_id)
                if ours:
                    self._event(now, "member_departed", header.sender_id, params)
                negotiator.on_departure(header.sender_id, header.plan_id, params, now)
                self._heard.pop(header.sender_id, None)
                if ahead and negotiator.state is PlatoonState.FOLLOWER:
                    # it stays in the lane between us and the rest: the platoon splits here, and
                    # the vehicles behind it form a new one by joining at the rear again
                    self._leave(now, f"{header.sender_id} left ahead: the platoon splits")
                    self.services.request_replan("platooning: the platoon split")
            else:
                raise PlatoonParamsError(f"unknown operation {params[:20]!r}")
        except PlatoonParamsError as exc:
            self.malformed += 1
            self.services.log.warning(f"Platooning: dropped an operation from {header.sender_id}: {exc}")
        self._sync_events(now)

    def _on_info(self, sender_id: str, plan_id: str, info: Any, now: float) -> None:
        negotiator = self.negotiator
        radar = self.services.leader()
        # BSM ids are hex: fusion and the mobility header may differ in case
        front_bsm = radar.bsm_id.upper() if radar is not None and radar.bsm_id else None
        info = dataclasses.replace(info, rear_bsm_id=info.rear_bsm_id.upper())
        roster = negotiator.roster
        behind_platoon = (plan_id != negotiator.platoon_id and front_bsm is not None
                          and info.rear_bsm_id == front_bsm and info.size + roster.size <= self.params.max_platoon_size)
        if behind_platoon and negotiator.state is PlatoonState.LEADER:
            self._behind_platoon_s = now  # we mean to join it: refuse joiners meanwhile (on_request)
        if behind_platoon and negotiator.state is PlatoonState.LEADER and roster.size > 1:
            # a platoon is directly ahead with room for all of us: a platoon joins at the rear
            # one vehicle at a time, so this one dissolves and each member joins behind the other
            self._leave(now, f"merging behind platoon {plan_id[:8]} of {info.size}", dissolve=True)
            return
        request = negotiator.on_info(sender_id, plan_id, info, front_bsm, now)
        if request is None:
            return
        router = self.services.mobility_router
        plan = router.request(request.strategy, request.plan_type, now, recipient_id=request.recipient_id,
                              params=request.params, urgency=request.urgency, on_outcome=self._on_outcome,
                              timeout_s=request.timeout_s)
        negotiator.request_sent(plan, now)
        self._request_sent_s = now
        self._target = (plan_id, info.rear_bsm_id)
        self._event(now, "join_requested", sender_id, f"platoon {plan_id} of {info.size}, plan {plan}")

    def _on_outcome(self, outcome: Any) -> None:
        negotiator = self.negotiator
        if negotiator is None or outcome.timed_out or not outcome.responses:
            return  # a timeout is the negotiator's (its own 5 s deadline, in tick)
        now = self.services.now()
        response = outcome.responses[-1]
        result = negotiator.on_response(response.m_header.sender_id, response.m_header.plan_id,
                                        bool(response.is_accepted), int(response.reason), now)
        if result is not None:
            self._event(now, _OUTCOME_EVENTS[result.kind], result.leader_id, f"reason {result.reason}")
            if result.kind is not OutcomeKind.ACCEPTED:
                self._target = None
        self._sync_events(now)

    def on_request(self, request: Any, conflicts: Any) -> RequestDecision | None:
        """A ``Carma/Platooning`` request: a joinPlatoonAtRear is answered by CARMA v2's rules."""
        negotiator = self.negotiator
        if negotiator is None:
            return RequestDecision.nack(ResponseReason.OTHERWISE_ENGAGED)
        if int(request.plan_type) != carma_msgs.MobilityRequest.PLAN_JOIN_PLATOON_AT_REAR:
            return RequestDecision.nack(ResponseReason.PLAN_UNCLEAR)
        now = self.services.now()
        header = request.m_header
        if (negotiator.state is PlatoonState.LEADER and negotiator.roster.size == 1
                and now - self._behind_platoon_s <= 2.0 * INFO_PERIOD_S + 1e-6):
            # about to join the platoon ahead ourselves: a joiner now would only have to leave again
            self._event(now, "joiner_rejected", header.sender_id, "busy: joining the platoon ahead")
            return RequestDecision.nack(ResponseReason.OTHERWISE_ENGAGED, 50)
        answer = negotiator.on_join_request(header.sender_id, header.plan_id, request.strategy_params, now)
        self._sync_events(now)
        if answer.accepted:
            return RequestDecision.ack(answer.urgency)
        self._event(now, "joiner_rejected", header.sender_id, answer.detail)
        return RequestDecision.nack(ResponseReason(answer.reason), answer.urgency)

    # -- leaving -----------------------------------------------------------------------
    def _leave(self, now: float, why: str, dissolve: bool = False) -> None:
        negotiator = self.negotiator
        notice = negotiator.leave(now, dissolve)
        if notice is not None:
            self.services.mobility_router.operation(notice.strategy, notice.plan_id, notice.params, now)
            self.services.log.info(f"Platooning: left platoon {notice.plan_id}: {why}")
        self._reset_following()

    def leave(self) -> None:
        """Leave the platoon now (announced), staying available to join another."""
        if self.negotiator is not None:
            now = self.services.now()
            self._leave(now, "asked to leave")
            self._sync_events(now)
            self.services.request_replan("platooning: left the platoon")

    # -- reporting ---------------------------------------------------------------------
    def _sync_events(self, now: float) -> None:
        if self.negotiator is not None:
            for member in self.reporter.sync(self.negotiator):
                self._heard.pop(member, None)

    def _event(self, at_s: float, event: str, other_id: str, detail: str) -> None:
        self.reporter.event(at_s, event, self.negotiator.platoon_id if self.negotiator is not None else "",
                            other_id, detail)

    def _publish_info(self, now: float) -> None:
        vehicle = self.services.vehicle
        radar = self.services.leader()
        command = self.following.command
        cmd_speed, accel = self.following.sent_command(vehicle.speed_mps)
        self.reporter.info(now, self.negotiator, radar_gap_m=radar.gap_m if radar is not None else None,
                           cmd_speed_mps=cmd_speed, accel_mps2=accel, following_id=self.following.following_id,
                           cacc_active=None if command is None else not command.uses_acc,
                           desired_gap_m=None if command is None else self.policy.desired_gap_m(vehicle.speed_mps),
                           data_age_s=None if command is None else command.data_age_s)
