"""Platoon parameter strings, states, roster and the join-at-rear negotiation (issue 11).

Vehicles are pure :class:`PlatoonNegotiator` objects; the tests carry their outgoing
values to each other by hand, standing in for the mobility router and the radio.
"""

from __future__ import annotations

import itertools

import pytest

from carma.guidance.mobility_router import (
    CarmaMobilityMessages,
    MobilityOutbox,
    MobilityRouter,
    MobilityRouterConfig,
)
from carma.guidance.plugins import RequestDecision, ResponseReason
from carma.msgs import carma_msgs
from carma.plugins.platooning.negotiation import (
    JOIN_URGENCY,
    TRANSITIONS,
    NegotiationConfig,
    OutcomeKind,
    PlatoonEvent,
    PlatoonNegotiator,
    PlatoonState,
    PlatoonStateError,
    PlatoonStateMachine,
)
from carma.plugins.platooning.operations import (
    PlatoonParamsError,
    StatusParams,
    format_departure,
    format_info,
    format_join_params,
    format_status,
    parse_departure,
    parse_info,
    parse_join_params,
    parse_status,
)
from carma.plugins.platooning.roster import PlatoonRoster

from .fakes import deliver

REQ = carma_msgs.MobilityRequest
RESP = carma_msgs.MobilityResponse


_COUNTER = itertools.count(1)


def ids():
    """Distinct, readable platoon ids shared by every vehicle of a test run."""
    return lambda: f"00000000-0000-4000-8000-{next(_COUNTER):012d}"


def vehicle(name: str, downtrack_m: float, speed_mps: float = 25.0, now_s: float = 0.0,
            **config) -> PlatoonNegotiator:
    v = PlatoonNegotiator(name, f"B{name}"[:8], NegotiationConfig(**config), new_platoon_id=ids())
    v.update_host(downtrack_m, speed_mps, speed_mps, now_s)
    v.activate(now_s)
    return v


def status(v: PlatoonNegotiator) -> str:
    host = v.roster.get(v.host_static_id)
    return format_status(host.cmd_speed_mps, host.downtrack_m, host.speed_mps)


def info(leader: PlatoonNegotiator) -> str:
    return format_info(leader.roster.rear.bsm_id, leader.roster.length_m(5.0), 25.0, leader.roster.size,
                       leader.roster.leader.downtrack_m)


def join(joiner: PlatoonNegotiator, leader: PlatoonNegotiator, now_s: float, plan_id: str = "plan-1"):
    """Joiner hears leader's INFO, asks; leader answers; joiner reads the answer."""
    request = joiner.on_info(leader.host_static_id, leader.platoon_id, parse_info(info(leader)),
                             leader.roster.rear.bsm_id, now_s)
    assert request is not None
    joiner.request_sent(plan_id, now_s)
    response = leader.on_join_request(joiner.host_static_id, plan_id, request.params, now_s + 0.05)
    outcome = joiner.on_response(leader.host_static_id, plan_id, response.accepted, response.reason, now_s + 0.1)
    return request, response, outcome


def broadcast_status(sender: PlatoonNegotiator, receivers, now_s: float) -> None:
    for r in receivers:
        r.on_status(sender.host_static_id, sender.roster.host_bsm_id, sender.platoon_id, status(sender), now_s)


def form(leader: PlatoonNegotiator, joiner: PlatoonNegotiator, now_s: float, plan_id: str) -> None:
    _, response, outcome = join(joiner, leader, now_s, plan_id)
    assert response.accepted and outcome.kind is OutcomeKind.ACCEPTED
    assert joiner.candidate_progress(10.0, now_s + 0.2)
    broadcast_status(joiner, [leader], now_s + 0.2)


# -- parameter strings -------------------------------------------------------------------
def test_formats_are_carma_v2_byte_for_byte_and_round_trip():
    assert format_status(25.0, 1234.5, 24.987) == "STATUS|CMDSPEED:25.00,DTD:1234.50,SPEED:24.99"
    assert format_info("0A1B2C3D", 42.0, 25.0, 4, 900.0) == \
        "INFO|REAR:0A1B2C3D,LENGTH:42.00,SPEED:25.00,SIZE:4,DTD:900.00"
    assert format_join_params(1, 24.0, 300.0) == "SIZE:1,SPEED:24.00,DTD:300.00"
    assert parse_status("STATUS|CMDSPEED:25.00,DTD:1234.50,SPEED:24.99") == StatusParams(25.0, 1234.5, 24.99, None)
    assert parse_info("INFO|REAR:0A1B2C3D,LENGTH:42.00,SPEED:25.00,SIZE:4,DTD:900.00").size == 4
    assert parse_join_params("SIZE:2,SPEED:24.00,DTD:-3.50").downtrack_m == -3.5
    assert parse_departure(format_departure("veh2")).next_leader_id == "veh2"
    assert parse_departure(format_departure(None)).next_leader_id is None


def test_status_accel_extension_is_optional_and_exposed():
    text = format_status(25.0, 10.0, 24.0, accel_mps2=-1.234)
    assert text == "STATUS|CMDSPEED:25.00,DTD:10.00,SPEED:24.00,ACCEL:-1.23"
    assert parse_status(text).accel_mps2 == pytest.approx(-1.23)
    assert parse_status(format_status(25.0, 10.0, 24.0)).accel_mps2 is None


@pytest.mark.parametrize("parse, text, message", [
    (parse_status, "STATUS|CMDSPEED:25.00,DTD:abc,SPEED:24.00",
     "platooning STATUS: field DTD is not a number: 'abc' in 'STATUS|CMDSPEED:25.00,DTD:abc,SPEED:24.00'"),
    (parse_status, "STATUS|CMDSPEED:25.00,SPEED:24.00,DTD:1.00", "field DTD expected, found 'SPEED:24.00'"),
    (parse_status, "STATUS|CMDSPEED:25.00,DTD:1.00", "expected fields CMDSPEED,DTD,SPEED,ACCEL"),
    (parse_status, "STATUS|CMDSPEED:25.00,DTD:1.00,SPEED:2.00,ACCEL:1.00,X:1", "expected fields"),
    (parse_status, "STATUS|CMDSPEED:25.00,DTD:1.00,SPEED:nan", "field SPEED is not a number: 'nan'"),
    (parse_status, "STATUS|CMDSPEED:-1.00,DTD:1.00,SPEED:2.00", "field CMDSPEED must be >= 0.0"),
    (parse_status, "INFO|REAR:0A,LENGTH:1.00,SPEED:1.00,SIZE:1,DTD:1.00", "expected prefix 'STATUS|'"),
    (parse_info, "INFO|REAR:,LENGTH:1.00,SPEED:1.00,SIZE:1,DTD:1.00", "field REAR is not a BSM id: ''"),
    (parse_info, "INFO|REAR:0A,LENGTH:1.00,SPEED:1.00,SIZE:2.5,DTD:1.00", "field SIZE is not an integer >= 1: '2.5'"),
    (parse_info, "INFO|REAR:0A,LENGTH:1.00,SPEED:1.00,SIZE:0,DTD:1.00", "field SIZE is not an integer >= 1: '0'"),
    (parse_join_params, "SIZE:1,SPEED:24.00", "expected fields SIZE,SPEED,DTD"),
    (parse_join_params, "SIZE:1;SPEED:24.00;DTD:1", "expected fields SIZE,SPEED,DTD"),
    (parse_departure, "DEPART|NEXT:a,b", "expected fields NEXT"),
])
def test_malformed_params_raise_one_typed_error_naming_the_field(parse, text, message):
    with pytest.raises(PlatoonParamsError) as err:
        parse(text)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_parse_rejects_non_strings_and_format_rejects_non_finite_values():
    with pytest.raises(PlatoonParamsError, match="expected a string, got NoneType"):
        parse_status(None)  # type: ignore[arg-type]
    with pytest.raises(PlatoonParamsError, match="STATUS: DTD must be a finite number, got nan"):
        format_status(1.0, float("nan"), 1.0)
    with pytest.raises(PlatoonParamsError, match="INFO: SIZE must be an int >= 1, got 0"):
        format_info("0A", 1.0, 1.0, 0, 1.0)
    with pytest.raises(PlatoonParamsError, match="INFO: REAR must be 1..16 characters"):
        format_info("a,b", 1.0, 1.0, 1, 1.0)


# -- state machine -----------------------------------------------------------------------
def test_state_machine_table_guards_and_platoon_ids():
    m = PlatoonStateMachine(ids())
    assert m.state is PlatoonState.STANDBY and m.platoon_id == ""
    with pytest.raises(PlatoonStateError, match="event JOINED not allowed in STANDBY"):
        m.fire(PlatoonEvent.JOINED, 0.0, platoon_id="x")
    m.fire(PlatoonEvent.ACTIVATE, 1.0)
    first = m.platoon_id
    assert m.state is PlatoonState.LEADER and len(first) == 36
    with pytest.raises(PlatoonStateError, match="JOIN_ACKED needs a lone leader, platoon has 3 members"):
        m.fire(PlatoonEvent.JOIN_ACKED, 2.0, platoon_size=3)
    m.fire(PlatoonEvent.JOIN_ACKED, 2.0)
    assert m.platoon_id == first  # still its own id until it has joined
    with pytest.raises(PlatoonStateError, match="JOINED needs the joined platoon's id"):
        m.fire(PlatoonEvent.JOINED, 3.0)
    m.fire(PlatoonEvent.JOINED, 3.0, platoon_id="their-platoon")
    assert (m.state, m.platoon_id) == (PlatoonState.FOLLOWER, "their-platoon")
    m.fire(PlatoonEvent.LEAVE, 4.0)
    assert m.state is PlatoonState.LEADER and m.platoon_id not in (first, "their-platoon")
    assert [t.event for t in m.history] == [PlatoonEvent.ACTIVATE, PlatoonEvent.JOIN_ACKED, PlatoonEvent.JOINED,
                                            PlatoonEvent.LEAVE]
    assert all((s, PlatoonEvent.DEACTIVATE) in TRANSITIONS for s in PlatoonState)
    m.fire(PlatoonEvent.DEACTIVATE, 5.0)
    assert (m.state, m.platoon_id) == (PlatoonState.STANDBY, "")


# -- roster ------------------------------------------------------------------------------
def test_roster_orders_by_downtrack_caps_size_and_times_out_after_three_periods():
    r = PlatoonRoster("host", "H", max_size=3)
    r.update_host(50.0, 25.0, 25.0, 0.0)
    r.update_status("b", "B", StatusParams(25.0, 80.0, 25.0), 0.0)
    r.update_status("a", "A", StatusParams(25.0, 110.0, 25.0, 0.3), 0.0)
    assert [m.static_id for m in r.members] == ["a", "b", "host"]
    assert r.leader.static_id == "a" and r.rear.static_id == "host" and r.position("b") == 1
    assert r.predecessor("host").static_id == "b" and r.predecessor("a") is None
    assert r.get("a").accel_mps2 == 0.3
    assert not r.update_status("c", "C", StatusParams(25.0, 20.0, 25.0), 0.0)  # full at 3
    assert r.refused_full == 1 and "c" not in r
    r.update_status("b", "B", StatusParams(25.0, 82.5, 25.0), 0.25)
    assert r.expire(0.3) == []                      # exactly 3 periods: not yet lost
    assert [m.static_id for m in r.expire(0.31)] == ["a"]
    assert [m.static_id for m in r.members] == ["b", "host"]
    assert r.expire(100.0)[0].static_id == "b" and r.members[0].static_id == "host"  # the host never expires


# -- negotiation -------------------------------------------------------------------------
def test_join_at_rear_accepted_then_joiner_becomes_follower_and_leader_stops_waiting():
    leader, joiner = vehicle("lead", 200.0), vehicle("join", 150.0)
    request, response, outcome = join(joiner, leader, 1.0, "plan-1")
    assert (request.recipient_id, request.plan_type, request.urgency) == \
        ("lead", REQ.PLAN_JOIN_PLATOON_AT_REAR, JOIN_URGENCY) and request.urgency == 50
    assert request.params == "SIZE:1,SPEED:25.00,DTD:150.00" and request.timeout_s == 5.0
    assert response.accepted and response.reason == RESP.REASON_ACCEPTED and response.recipient_id == "join"
    assert outcome.kind is OutcomeKind.ACCEPTED and outcome.platoon_id == leader.platoon_id
    assert leader.state is PlatoonState.LEADER_WAITING and joiner.state is PlatoonState.CANDIDATE_FOLLOWER
    assert not joiner.candidate_progress(45.0, 2.0)  # still closing the gap
    assert joiner.candidate_progress(25.0, 3.0)
    assert joiner.state is PlatoonState.FOLLOWER and joiner.platoon_id == leader.platoon_id
    assert joiner.leader_id == "lead"
    broadcast_status(joiner, [leader], 3.0)
    assert leader.state is PlatoonState.LEADER and [m.static_id for m in leader.roster.members] == ["lead", "join"]
    again = leader.on_join_request("join", "plan-2", format_join_params(1, 25.0, 175.0), 3.5)  # a stale repeat
    assert again.accepted and again.detail == "already a member" and leader.state is PlatoonState.LEADER


def test_join_request_only_when_the_platoon_rear_is_just_ahead():
    leader, joiner = vehicle("lead", 200.0), vehicle("join", 150.0)
    text = parse_info(info(leader))
    assert joiner.on_info("lead", leader.platoon_id, text, "SOMEONE", 1.0) is None
    assert joiner.on_info("lead", leader.platoon_id, text, None, 1.0) is None
    behind = vehicle("ahead", 250.0)
    assert behind.on_info("lead", leader.platoon_id, text, text.rear_bsm_id, 1.0) is None  # platoon is behind
    full = parse_info(format_info(text.rear_bsm_id, 200.0, 25.0, 10, 200.0))
    assert joiner.on_info("lead", leader.platoon_id, full, text.rear_bsm_id, 1.0) is None  # cannot fit anyway
    assert joiner.on_info("lead", leader.platoon_id, text, text.rear_bsm_id, 1.0) is not None
    assert joiner.on_info("lead", leader.platoon_id, text, text.rear_bsm_id, 1.2) is None  # one at a time


def test_nack_full_platoon():
    leader = vehicle("lead", 500.0, max_size=3)
    for i, name in enumerate(("f1", "f2")):
        form(leader, vehicle(name, 470.0 - 30.0 * i), 1.0 + i, f"plan-{name}")
    assert leader.roster.size == 3
    late = vehicle("late", 400.0)
    response = leader.on_join_request("late", "plan-x", format_join_params(1, 25.0, 400.0), 5.0)
    assert not response.accepted and response.reason == RESP.REASON_PLAN_CONFLICT
    assert response.detail == "platoon full: 3 + 1 > 3"
    late.on_info("lead", leader.platoon_id, parse_info(info(leader)), leader.roster.rear.bsm_id, 5.0)
    late.request_sent("plan-x", 5.0)
    outcome = late.on_response("lead", "plan-x", response.accepted, response.reason, 5.1)
    assert outcome.kind is OutcomeKind.REJECTED and outcome.reason == RESP.REASON_PLAN_CONFLICT
    assert late.state is PlatoonState.LEADER and leader.state is PlatoonState.LEADER
    # after a NACK it does not ask the same leader again at the next INFO
    assert late.on_info("lead", leader.platoon_id, parse_info(info(leader)), leader.roster.rear.bsm_id, 5.3) is None
    assert late.on_info("lead", leader.platoon_id, parse_info(info(leader)), leader.roster.rear.bsm_id, 10.2)


@pytest.mark.parametrize("joiner_dtd_m, speed_mps, accepted", [
    (500.0 - 89.9, 1.0, True),      # under 90 m, slow
    (500.0 - 90.0, 1.0, False),     # 90 m and 90 s: too far
    (500.0 - 300.0, 25.0, True),    # 300 m but 12 s at 25 m/s
    (500.0 - 400.0, 25.0, False),   # 400 m and 16 s
    (500.0 - 100.0, 0.0, False),    # stopped 100 m back: the time rule does not apply
])
def test_leader_acceptance_rule_gap_under_90_m_or_15_s(joiner_dtd_m, speed_mps, accepted):
    leader = vehicle("lead", 500.0)
    response = leader.on_join_request("j", "p", format_join_params(1, speed_mps, joiner_dtd_m), 1.0)
    assert response.accepted is accepted
    if not accepted:
        assert response.reason == RESP.REASON_INSUFFICIENT_TIME and response.detail.startswith("gap ")
        assert leader.state is PlatoonState.LEADER


def test_nack_busy_malformed_and_not_behind():
    leader = vehicle("lead", 500.0)
    bad = leader.on_join_request("j", "p1", "SIZE:1,SPEED:fast,DTD:1.00", 1.0)
    assert not bad.accepted and bad.reason == RESP.REASON_PLAN_UNCLEAR
    assert bad.detail == "platooning join request: field SPEED is not a number: 'fast' in 'SIZE:1,SPEED:fast,DTD:1.00'"
    ahead = leader.on_join_request("j", "p2", format_join_params(1, 25.0, 520.0), 1.0)
    assert not ahead.accepted and ahead.reason == RESP.REASON_SAFETY_VIOLATION
    assert leader.on_join_request("j", "p3", format_join_params(1, 25.0, 450.0), 1.0).accepted
    busy = leader.on_join_request("k", "p4", format_join_params(1, 25.0, 440.0), 1.1)
    assert not busy.accepted and busy.reason == RESP.REASON_OTHERWISE_ENGAGED
    repeat = leader.on_join_request("j", "p3", format_join_params(1, 25.0, 450.0), 1.2)
    assert repeat.accepted  # the same request again (its answer was lost): the same answer


def test_join_request_times_out_after_5_s_and_late_or_duplicate_responses_are_ignored():
    leader, joiner = vehicle("lead", 200.0), vehicle("join", 150.0)
    joiner.on_info("lead", leader.platoon_id, parse_info(info(leader)), leader.roster.rear.bsm_id, 1.0)
    joiner.request_sent("plan-1", 1.0)
    assert joiner.tick(5.9) == []
    [outcome] = joiner.tick(6.0)
    assert outcome.kind is OutcomeKind.TIMED_OUT and outcome.plan_id == "plan-1" and outcome.leader_id == "lead"
    assert joiner.state is PlatoonState.LEADER
    assert joiner.on_response("lead", "plan-1", True, RESP.REASON_ACCEPTED, 6.1) is None  # late
    assert joiner.state is PlatoonState.LEADER and joiner.log.ignored_responses == 1
    assert joiner.tick(7.0) == []


def test_duplicate_and_foreign_responses_are_ignored():
    leader, joiner = vehicle("lead", 200.0), vehicle("join", 150.0)
    joiner.on_info("lead", leader.platoon_id, parse_info(info(leader)), leader.roster.rear.bsm_id, 1.0)
    joiner.request_sent("plan-1", 1.0)
    assert joiner.on_response("lead", "other-plan", False, RESP.REASON_OTHER, 1.1) is None
    assert joiner.on_response("intruder", "plan-1", False, RESP.REASON_OTHER, 1.1) is None
    assert joiner.on_response("lead", "plan-1", True, RESP.REASON_ACCEPTED, 1.2).kind is OutcomeKind.ACCEPTED
    assert joiner.on_response("lead", "plan-1", False, RESP.REASON_OTHER, 1.3) is None  # duplicate
    assert joiner.state is PlatoonState.CANDIDATE_FOLLOWER and joiner.log.ignored_responses == 3
    assert [o.kind for o in joiner.log.outcomes] == [OutcomeKind.ACCEPTED]


def test_candidate_that_never_arrives_gives_up_and_the_leader_stops_waiting():
    leader, joiner = vehicle("lead", 200.0), vehicle("join", 150.0)
    join(joiner, leader, 1.0)
    leader.tick(30.9), joiner.tick(30.9)
    assert leader.state is PlatoonState.LEADER_WAITING and joiner.state is PlatoonState.CANDIDATE_FOLLOWER
    leader.tick(31.1), joiner.tick(31.1)
    assert leader.state is PlatoonState.LEADER and joiner.state is PlatoonState.LEADER
    assert leader.machine.history[-1].event is PlatoonEvent.WAIT_ENDED


def test_member_lost_by_timeout_and_follower_whose_leader_goes_silent_becomes_a_lone_leader():
    leader, f1, f2 = vehicle("lead", 300.0), vehicle("f1", 270.0), vehicle("f2", 240.0)
    form(leader, f1, 1.0, "p1")
    form(leader, f2, 2.0, "p2")
    t = 2.3
    for sender, receivers in ((leader, [f1, f2]), (f1, [leader, f2]), (f2, [leader, f1])):
        broadcast_status(sender, receivers, t)
    assert [m.static_id for m in f2.roster.members] == ["lead", "f1", "f2"]
    # f1 goes silent; leader and f2 keep talking
    for step in range(1, 5):
        now = t + 0.1 * step
        broadcast_status(leader, [f2], now)
        broadcast_status(f2, [leader], now)
        for v in (leader, f2):
            v.tick(now)
    assert [m.static_id for m in leader.roster.members] == ["lead", "f2"]
    assert leader.log.lost == [(pytest.approx(2.7), "f1")]
    assert f2.state is PlatoonState.FOLLOWER
    # now the leader goes silent too
    f2.tick(3.0)  # 300 ms since its last STATUS: not yet lost
    assert f2.state is PlatoonState.FOLLOWER
    f2.tick(3.05)
    assert f2.state is PlatoonState.LEADER and f2.platoon_id != leader.platoon_id
    assert f2.machine.history[-1].detail == "leader lead silent" and f2.roster.size == 1


def test_leader_leaving_hands_over_to_the_next_member():
    leader, f1, f2 = vehicle("lead", 300.0), vehicle("f1", 270.0), vehicle("f2", 240.0)
    form(leader, f1, 1.0, "p1")
    form(leader, f2, 2.0, "p2")
    broadcast_status(f1, [f2], 2.3)
    broadcast_status(f2, [f1], 2.3)
    broadcast_status(leader, [f1, f2], 2.3)
    platoon = leader.platoon_id
    notice = leader.leave(2.4)
    assert notice.plan_id == platoon and notice.params == "DEPART|NEXT:f1"
    assert leader.state is PlatoonState.LEADER and leader.platoon_id != platoon and leader.roster.size == 1
    handover = f1.on_departure("lead", notice.plan_id, notice.params, 2.5)
    f2.on_departure("lead", notice.plan_id, notice.params, 2.5)
    assert handover.event is PlatoonEvent.PROMOTED
    assert f1.state is PlatoonState.LEADER and f1.platoon_id == platoon and f1.leader_id == "f1"
    assert f2.state is PlatoonState.FOLLOWER and f2.leader_id == "f1" and "lead" not in f2.roster
    # the new leader accepts joiners into the same platoon
    assert f1.on_join_request("x", "p9", format_join_params(1, 25.0, 200.0), 3.0).accepted


def test_leader_of_two_leaving_dissolves_and_follower_leaving_is_removed():
    leader, f1, f2 = vehicle("lead", 300.0), vehicle("f1", 270.0), vehicle("f2", 240.0)
    form(leader, f1, 1.0, "p1")
    form(leader, f2, 2.0, "p2")
    broadcast_status(f1, [f2], 2.3)
    notice = f2.leave(3.0)
    assert notice.params == "DEPART|NEXT:NONE" and f2.state is PlatoonState.LEADER
    leader.on_departure("f2", notice.plan_id, notice.params, 3.1)
    f1.on_departure("f2", notice.plan_id, notice.params, 3.1)
    assert "f2" not in leader.roster and f1.state is PlatoonState.FOLLOWER
    dissolve = leader.leave(4.0)
    assert dissolve.params == "DEPART|NEXT:NONE"
    transition = f1.on_departure("lead", dissolve.plan_id, dissolve.params, 4.1)
    assert transition.event is PlatoonEvent.PLATOON_LOST and f1.state is PlatoonState.LEADER
    assert vehicle("alone", 0.0).leave(1.0) is None  # nothing to announce


def test_messages_for_another_platoon_are_ignored():
    leader, joiner = vehicle("lead", 200.0), vehicle("join", 150.0)
    form(leader, joiner, 1.0, "p1")
    assert not leader.on_status("stranger", "S", "other-platoon", format_status(1.0, 2.0, 3.0), 2.0)
    assert leader.on_departure("join", "other-platoon", format_departure(None), 2.0) is None
    assert "join" in leader.roster and "stranger" not in leader.roster
    with pytest.raises(PlatoonParamsError, match="field DTD"):
        leader.on_status("join", "J", leader.platoon_id, "STATUS|CMDSPEED:1.00,DTD:x,SPEED:1.00", 2.0)


def test_config_and_api_misuse_raise_one_line_errors():
    with pytest.raises(PlatoonParamsError, match="negotiation config: max_join_gap_m must be > 0, got -1"):
        NegotiationConfig(max_join_gap_m=-1.0)
    with pytest.raises(PlatoonParamsError, match="max_size must be an int >= 2"):
        NegotiationConfig(max_size=1)
    with pytest.raises(PlatoonStateError, match="request_sent\\('p'\\) with no join request pending"):
        vehicle("v", 0.0).request_sent("p", 0.0)


def test_a_vehicle_asking_to_join_does_not_accept_joiners_and_a_candidate_can_give_up():
    leader, joiner = vehicle("lead", 300.0), vehicle("join", 250.0)
    assert joiner.on_info("lead", leader.platoon_id, parse_info(info(leader)), leader.roster.rear.bsm_id, 1.0)
    joiner.request_sent("p1", 1.0)
    busy = joiner.on_join_request("third", "p2", format_join_params(1, 25.0, 220.0), 1.1)
    assert not busy.accepted and busy.reason == RESP.REASON_OTHERWISE_ENGAGED
    assert busy.detail == "not a free leader (LEADER)"
    joiner.on_response("lead", "p1", True, RESP.REASON_ACCEPTED, 1.2)
    assert joiner.leave(2.0) is None
    assert joiner.state is PlatoonState.LEADER and joiner.machine.history[-1].event is PlatoonEvent.JOIN_FAILED
    assert not joiner.candidate_progress(1.0, 2.1)  # no longer a candidate
    joiner.deactivate(3.0)
    assert joiner.state is PlatoonState.STANDBY and joiner.platoon_id == ""
    assert not joiner.on_status("lead", "B", leader.platoon_id, status(leader), 3.1)


# -- driven through real mobility routers and carma_msgs (what the plug-in will do) ---------
class RouterHost:
    """A negotiator bound to a MobilityRouter the way the platooning plug-in binds it."""

    def __init__(self, name: str, downtrack_m: float, now_s: float) -> None:
        self.sent: list = []
        outbox = MobilityOutbox(self.sent.append, self.sent.append, self.sent.append, self.sent.append)
        self.router = MobilityRouter(MobilityRouterConfig(host_static_id=name, host_bsm_id=f"B{name}"[:8]), outbox,
                                     CarmaMobilityMessages())
        self.v = vehicle(name, downtrack_m, now_s=now_s)
        self.now_s = now_s
        self.front_bsm_id: str | None = None
        self.router.register_request_handler("Carma/Platooning", self._on_request)
        self.router.register_response_handler("Carma/Platooning", self._on_response)
        self.router.register_operation_handler("Carma/Platooning", self._on_operation)

    def _on_request(self, request, _conflicts):
        answer = self.v.on_join_request(request.m_header.sender_id, request.m_header.plan_id,
                                        request.strategy_params, self.now_s)
        return (RequestDecision.ack(answer.urgency) if answer.accepted
                else RequestDecision.nack(ResponseReason(answer.reason), answer.urgency))

    def _on_response(self, response) -> None:
        self.v.on_response(response.m_header.sender_id, response.m_header.plan_id, response.is_accepted,
                           response.reason, self.now_s)

    def _on_operation(self, op) -> None:
        h, text = op.m_header, op.operation_params
        if text.startswith("INFO|"):
            request = self.v.on_info(h.sender_id, h.plan_id, parse_info(text), self.front_bsm_id, self.now_s)
            if request is not None:
                plan_id = self.router.request(request.strategy, request.plan_type, self.now_s,
                                              recipient_id=request.recipient_id, params=request.params,
                                              urgency=request.urgency, timeout_s=request.timeout_s)
                self.v.request_sent(plan_id, self.now_s)
        elif text.startswith("STATUS|"):
            self.v.on_status(h.sender_id, h.sender_bsm_id, h.plan_id, text, self.now_s)

    def operation(self, params: str):
        return carma_msgs.MobilityOperation(
            m_header=carma_msgs.MobilityHeader(sender_id=self.v.host_static_id, sender_bsm_id=self.v.roster.host_bsm_id,
                                               recipient_id=carma_msgs.MobilityHeader.BROADCAST,
                                               plan_id=self.v.platoon_id),
            strategy="Carma/Platooning", operation_params=params)

    def deliver_to(self, other: RouterHost, now_s: float) -> None:
        other.now_s = now_s
        for msg in self.sent:
            deliver(other.router, msg, now_s)
        self.sent.clear()


def test_join_over_real_mobility_routers_and_messages():
    lead, join_ = RouterHost("LEAD-1", 400.0, 10.0), RouterHost("JOIN-2", 340.0, 10.0)
    join_.front_bsm_id = "BLEAD-1"
    lead.sent.append(lead.operation(info(lead.v)))
    lead.deliver_to(join_, 10.0)
    (request,) = join_.sent
    assert isinstance(request, carma_msgs.MobilityRequest) and request.m_header.recipient_id == "LEAD-1"
    assert (request.plan_type, request.urgency, request.strategy_params) == \
        (REQ.PLAN_JOIN_PLATOON_AT_REAR, 50, "SIZE:1,SPEED:25.00,DTD:340.00")
    assert len(request.m_header.plan_id) == 36 and request.m_header.plan_id != lead.v.platoon_id
    join_.deliver_to(lead, 10.05)
    (response,) = lead.sent
    assert response.is_accepted and response.m_header.plan_id == request.m_header.plan_id
    lead.deliver_to(join_, 10.1)
    assert join_.v.state is PlatoonState.CANDIDATE_FOLLOWER and lead.v.state is PlatoonState.LEADER_WAITING
    assert join_.v.candidate_progress(20.0, 12.0)
    join_.sent.append(join_.operation(status(join_.v)))
    join_.deliver_to(lead, 12.0)
    assert lead.v.state is PlatoonState.LEADER and lead.v.roster.size == 2
    assert join_.router.pending_plan_ids() == []


def test_waiting_leader_acks_the_joiner_asking_again_with_a_new_plan_id():
    """The ACK was lost and the joiner timed out and asked again: it is not "busy"."""
    leader = vehicle("lead", 300.0)
    first = leader.on_join_request("j", "p1", format_join_params(1, 25.0, 260.0), 1.0)
    assert first.accepted and leader.state is PlatoonState.LEADER_WAITING
    again = leader.on_join_request("j", "p2", format_join_params(1, 25.0, 262.0), 6.5)
    assert again.accepted and again.plan_id == "p2" and again.detail == "accepted (repeated request)"
    other = leader.on_join_request("k", "p3", format_join_params(1, 25.0, 240.0), 6.6)
    assert not other.accepted and other.reason == RESP.REASON_OTHERWISE_ENGAGED
    # the wait counts from the repeated request: still waiting past the first deadline
    leader.tick(31.5)
    assert leader.state is PlatoonState.LEADER_WAITING
