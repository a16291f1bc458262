"""The Platooning plug-in end to end over real mobility routers and carma_msgs messages.

Several hosts, each with its own MobilityRouter and plug-in, share a clock and a "radio"
that carries every outgoing message to the others after one 0.1 s period (filling the
header's BSM id and time as the Message node does).  The vehicles move at constant speed
in one lane, which is all the negotiation needs; each sees the others as roadway objects
with their BSM ids, as fusion provides them.  Every negotiation path of issue 11 is here:
accept, NACK (full platoon), timeout, member loss, leader leaving, a follower leaving,
messages stopping (ACC fallback and rejoin), a route that disables platooning and a fault.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from carma.guidance.conflict_detector import ConflictDetector
from carma.guidance.mobility_router import (
    CarmaMobilityMessages,
    MobilityOutbox,
    MobilityRouter,
    MobilityRouterConfig,
)
from carma.guidance.plugins import (
    Dimension,
    LongitudinalCommand,
    ManeuverInputs,
    ManeuverPlanner,
    PiecewiseRoute,
    PluginServices,
    RoadwayObject,
    Trajectory,
    VehicleLimits,
    VehicleState,
)
from carma.msgs import carma_msgs
from carma.plugins.platooning.negotiation import PlatoonState
from carma.plugins.platooning.plugin import PlatoonFollowing, PlatooningPlugin

from .fakes import Alerts, Clock, deliver

LENGTH_M = 4.8


class Pub:
    def __init__(self) -> None:
        self.sent: list = []

    def publish(self, msg) -> None:
        self.sent.append(msg)


class PubSub:
    def __init__(self) -> None:
        self.pubs: dict[str, Pub] = {}

    def publisher(self, msg_type, topic):
        return self.pubs.setdefault(topic, Pub())

    def subscribe(self, msg_type, topic, callback) -> None:
        raise AssertionError("the plug-in subscribes to nothing")


class Radio:
    """Delivers what each host sent in one period to every other host at the next."""

    def __init__(self) -> None:
        self.hosts: list[Host] = []
        self.queue: list[tuple[Host, object]] = []
        self.drop = lambda src, dst, msg: False

    def step(self, now: float) -> None:
        queue, self.queue = self.queue, []
        for src, msg in queue:
            header = replace(msg.m_header, sender_bsm_id=src.bsm_id,
                             timestamp_ms=msg.m_header.timestamp_ms or int(round((now - 0.1) * 1000)))
            msg = replace(msg, m_header=header)
            for dst in self.hosts:
                if dst is not src and not self.drop(src, dst, msg):
                    deliver(dst.router, msg, now)


class Host:
    def __init__(self, name: str, downtrack_m: float, speed_mps: float, clock: Clock, radio: Radio,
                 route: PiecewiseRoute | None = None, **params) -> None:
        self.name, self.bsm_id = name, f"{abs(hash(name)) % 0xFFFFFFFF:08X}"
        self.downtrack_m, self.speed_mps = downtrack_m, speed_mps
        self.clock, self.radio = clock, radio
        self.forward_sensing_ok = True
        self.active = True  # False: the operator turned the plug-in off (the manager calls no loop)
        send = lambda msg: radio.queue.append((self, msg))  # noqa: E731
        self.router = MobilityRouter(MobilityRouterConfig(host_static_id=name), MobilityOutbox(send, send, send, send),
                                     CarmaMobilityMessages(), ConflictDetector())
        self.route = route or PiecewiseRoute(20000.0, ((0.0, 30.0),), ((0.0, 2, None),))
        self.pubsub = PubSub()
        self.alerts = Alerts()
        self.replans: list[str] = []
        # what guidance last sent: a leader reports it as its commanded speed and acceleration
        self.last_command: LongitudinalCommand | None = LongitudinalCommand(speed_mps, 2.5)
        svc = PluginServices(name="Platooning", params=params, clock=clock, route_provider=lambda: self.route,
                             vehicle_state_provider=self.state, roadway_provider=self.objects,
                             maneuver_planner=ManeuverPlanner(VehicleLimits()), mobility_router=self.router,
                             pubsub=self.pubsub, alert=self.alerts, replan_requester=self.replans.append,
                             command_provider=lambda: self.last_command)
        self.plugin = PlatooningPlugin(svc)
        self.plugin.initialize()
        radio.hosts.append(self)

    def state(self) -> VehicleState:
        return VehicleState(now_s=self.clock.t, downtrack_m=self.downtrack_m, speed_mps=self.speed_mps, lane_index=0,
                            valid=True, forward_sensing_ok=self.forward_sensing_ok)

    def objects(self) -> list[RoadwayObject]:
        out = []
        for k, other in enumerate(self.radio.hosts):
            if other is self:
                continue
            gap = other.downtrack_m - self.downtrack_m - LENGTH_M if other.downtrack_m > self.downtrack_m else None
            out.append(RoadwayObject(id=k, downtrack_m=other.downtrack_m, crosstrack_m=0.0, speed_mps=other.speed_mps,
                                     lane_index=0, length_m=LENGTH_M, bsm_id=other.bsm_id.lower(), gap_m=gap))
        return out

    @property
    def state_name(self) -> PlatoonState | None:
        return None if self.plugin.negotiator is None else self.plugin.negotiator.state

    def events(self, name: str | None = None) -> list:
        msgs = self.pubsub.pubs["platooning/events"].sent
        return [m for m in msgs if name is None or m.event == name]

    def event_names(self) -> list[str]:
        return [m.event for m in self.events()]

    def operations(self, prefix: str) -> list:
        return [m for _, m in self.radio.queue if isinstance(m, carma_msgs.MobilityOperation)
                and m.operation_params.startswith(prefix)]


class World:
    def __init__(self, *specs: tuple[str, float], speed_mps: float = 25.0, **params) -> None:
        self.clock = Clock(10.0)
        self.radio = Radio()
        self.hosts = {name: Host(name, dtd, speed_mps, self.clock, self.radio, **params) for name, dtd in specs}
        self.sent_ops: list = []

    def __getitem__(self, name: str) -> Host:
        return self.hosts[name]

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / 0.1))):
            self.clock.t = round(self.clock.t + 0.1, 6)
            for host in self.hosts.values():
                host.downtrack_m += host.speed_mps * 0.1
            self.radio.step(self.clock.t)
            for host in self.hosts.values():
                host.router.tick(self.clock.t)
                if host.active:
                    host.plugin.loop()
            self.sent_ops += [m for _, m in self.radio.queue if isinstance(m, carma_msgs.MobilityOperation)]


def test_join_at_rear_is_accepted_and_the_joiner_follows() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    w.run(1.0)
    a, b = w["A"], w["B"]
    assert b.state_name is PlatoonState.FOLLOWER and a.state_name is PlatoonState.LEADER
    assert b.plugin.negotiator.platoon_id == a.plugin.negotiator.platoon_id
    assert [m.static_id for m in a.plugin.negotiator.roster.members] == ["A", "B"]
    assert b.event_names()[:3] == ["join_requested", "join_accepted", "joined"]
    assert "joiner_accepted" in a.event_names() and "joiner_arrived" in a.event_names()
    assert "platooning: following" in b.replans
    # the platoon id rides in the header's plan id; INFO from the leader, STATUS from both
    ops = [m for m in w.sent_ops if m.m_header.plan_id == a.plugin.negotiator.platoon_id]
    assert {m.m_header.sender_id for m in ops if m.operation_params.startswith("STATUS|")} == {"A", "B"}
    infos = [m for m in ops if m.operation_params.startswith("INFO|")]
    assert infos and all(m.m_header.sender_id == "A" for m in infos)
    assert ",SIZE:2," in infos[-1].operation_params
    # the follower's STATUS carries the acceleration its law commands
    b_status = [m for m in ops if m.m_header.sender_id == "B" and m.operation_params.startswith("STATUS|")]
    assert ",ACCEL:" in b_status[-1].operation_params
    info = w["B"].pubsub.pubs["platooning/info"].sent[-1]
    assert info.state == carma_msgs.PlatooningInfo.FOLLOWER and info.leader_id == "A" and info.size == 2
    assert list(info.members) == ["A", "B"] and info.host_position == 1


def test_follower_plans_a_platoon_following_maneuver_with_the_laws_command() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    w.run(2.0)
    b = w["B"]
    trajectory = Trajectory(b.downtrack_m, b.downtrack_m + 200.0)
    b.plugin.plan_trajectory(trajectory, 25.0)
    maneuver = trajectory.complex_maneuver
    assert isinstance(maneuver, PlatoonFollowing) and maneuver.planner == "Platooning"
    assert not trajectory.free_spans(Dimension.LONGITUDINAL)
    inputs = ManeuverInputs(b.downtrack_m, b.speed_mps, w.clock.t)
    command = maneuver.command_at(inputs)
    assert command.speed_mps == pytest.approx(b.plugin.following.command.speed_mps)
    assert not b.plugin.follower_uses_acc
    # the leader plans nothing itself
    lead = Trajectory(w["A"].downtrack_m, w["A"].downtrack_m + 200.0)
    w["A"].plugin.plan_trajectory(lead, 25.0)
    assert lead.is_empty()


def test_full_platoon_is_not_asked_and_a_request_anyway_is_refused() -> None:
    w = World(("A", 200.0), ("B", 176.0), ("C", 152.0), max_platoon_size=2)
    w.run(3.0)
    a, c = w["A"], w["C"]
    assert w["B"].state_name is PlatoonState.FOLLOWER
    # C hears INFO SIZE:2 from A: a full platoon, so it does not ask
    assert c.state_name is PlatoonState.LEADER and not [e for e in c.events("join_requested") if e.other_id == "A"]
    request = carma_msgs.MobilityRequest(
        m_header=carma_msgs.MobilityHeader(sender_id="C", sender_bsm_id=c.bsm_id, recipient_id="A",
                                           plan_id="0f1e2d3c-4b5a-4978-8695-a4b3c2d1e0f9", timestamp_ms=13000),
        strategy="Carma/Platooning", plan_type=carma_msgs.MobilityRequest.PLAN_JOIN_PLATOON_AT_REAR, urgency=50,
        strategy_params=f"SIZE:1,SPEED:25.00,DTD:{c.downtrack_m:.2f}")
    decision = a.router.handle_request(request, w.clock.t)
    assert decision.answer.name == "NACK" and decision.reason == carma_msgs.MobilityResponse.REASON_PLAN_CONFLICT
    assert any("platoon full" in e.detail for e in a.events("joiner_rejected"))
    assert a.plugin.negotiator.roster.size == 2


def test_unanswered_request_times_out_after_five_seconds() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    w.radio.drop = lambda src, dst, msg: isinstance(msg, carma_msgs.MobilityResponse)
    w.run(4.5)
    assert not w["B"].events("join_timed_out")
    w.run(1.0)
    timed_out = w["B"].events("join_timed_out")
    assert len(timed_out) == 1 and timed_out[0].other_id == "A"
    assert w["B"].state_name is PlatoonState.LEADER


def test_messages_stopping_fall_back_to_acc_then_rejoin() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    w.run(3.0)
    b = w["B"]
    assert b.state_name is PlatoonState.FOLLOWER and not b.plugin.follower_uses_acc
    silent = {"on": True}
    w.radio.drop = lambda src, dst, msg: silent["on"] and src.name == "A"
    w.run(0.9)  # data older than 0.7 s, the member timeout (1 s) not yet
    assert b.plugin.follower_uses_acc and b.events("fallback_started")
    assert b.state_name is PlatoonState.FOLLOWER
    trajectory = Trajectory(b.downtrack_m, b.downtrack_m + 200.0)
    b.plugin.plan_trajectory(trajectory, 25.0)
    assert trajectory.complex_maneuver is not None  # still reserved, now under the platform's ACC
    silent["on"] = False
    w.run(0.5)
    assert b.plugin.follower_uses_acc  # data must be fresh for 1 s first
    w.run(1.0)
    assert not b.plugin.follower_uses_acc and b.events("fallback_ended")
    assert b.state_name is PlatoonState.FOLLOWER


def test_member_loss_dissolves_and_the_member_joins_again() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    w.run(2.0)
    a, b = w["A"], w["B"]
    first_id = a.plugin.negotiator.platoon_id
    silent = {"on": True}
    w.radio.drop = lambda src, dst, msg: silent["on"]
    w.run(1.5)
    assert b.events("platoon_lost") and b.state_name is PlatoonState.LEADER
    assert any(e.other_id == "B" for e in a.events("member_lost"))
    assert a.plugin.negotiator.roster.size == 1
    silent["on"] = False
    w.run(1.5)
    assert b.state_name is PlatoonState.FOLLOWER and b.plugin.negotiator.platoon_id == first_id
    assert b.event_names().count("joined") == 2


def test_leader_leaving_hands_the_platoon_to_the_next_member() -> None:
    w = World(("A", 200.0), ("B", 176.0), ("C", 152.0))
    w.run(3.0)
    assert w["C"].state_name is PlatoonState.FOLLOWER
    platoon = w["A"].plugin.negotiator.platoon_id
    w["A"].plugin.suspend()  # the operator turns platooning off on the leader
    w["A"].active = False
    departs = [m for m in w["A"].operations("DEPART|")]
    assert departs and departs[0].operation_params == "DEPART|NEXT:B" and departs[0].m_header.plan_id == platoon
    assert w["A"].state_name is None
    w.run(0.5)
    b, c = w["B"], w["C"]
    assert b.events("promoted") and b.state_name is PlatoonState.LEADER
    assert b.plugin.negotiator.platoon_id == platoon and c.plugin.negotiator.leader_id == "B"
    assert c.state_name is PlatoonState.FOLLOWER
    assert [m.static_id for m in b.plugin.negotiator.roster.members] == ["B", "C"]


def test_follower_leaving_announces_and_the_leader_drops_it() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    w.run(2.0)
    w["B"].plugin.leave()
    assert w["B"].operations("DEPART|")[0].operation_params == "DEPART|NEXT:NONE"
    assert w["B"].state_name is PlatoonState.LEADER and w["B"].events("left")
    w.radio.drop = lambda src, dst, msg: src.name == "B" and msg.operation_params.startswith("INFO|") \
        if isinstance(msg, carma_msgs.MobilityOperation) else False
    w.run(0.3)
    assert w["A"].plugin.negotiator.roster.size == 1
    assert any(e.other_id == "B" for e in w["A"].events("member_departed"))


def test_route_disabling_platooning_makes_the_member_leave() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    w.run(2.0)
    b = w["B"]
    b.route = PiecewiseRoute(20000.0, ((0.0, 30.0),), ((0.0, 2, None),),
                             disabled=[(b.downtrack_m + 10.0, b.downtrack_m + 500.0, "platooning")])
    w.run(0.3)
    assert b.state_name is PlatoonState.FOLLOWER
    w.run(0.5)
    assert b.state_name is None and not b.plugin.available
    assert "disables PLATOONING" in b.plugin.unavailable_reason
    assert any(m.operation_params == "DEPART|NEXT:NONE" for m in w.sent_ops if m.m_header.sender_id == "B")
    assert b.alerts.raised and "leaving the platoon" in b.alerts.raised[0][1]


def test_a_fault_makes_the_member_leave_with_an_announcement() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    w.run(2.0)
    w["B"].forward_sensing_ok = False
    w.run(0.2)
    assert w["B"].state_name is None and "forward sensing" in w["B"].plugin.unavailable_reason
    assert any(m.operation_params.startswith("DEPART|") for m in w.sent_ops if m.m_header.sender_id == "B")
    w.run(0.3)
    assert w["A"].plugin.negotiator.roster.size == 1


def test_malformed_operation_is_dropped_with_a_log_line() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    w.run(2.0)
    a = w["A"]
    before = [m.static_id for m in a.plugin.negotiator.roster.members]
    bad = carma_msgs.MobilityOperation(
        m_header=carma_msgs.MobilityHeader(sender_id="B", sender_bsm_id="0000ABCD", recipient_id="UNSET",
                                           plan_id=a.plugin.negotiator.platoon_id, timestamp_ms=9900),
        strategy="Carma/Platooning", operation_params="STATUS|CMDSPEED:nan,DTD:1.00,SPEED:2.00")
    a.router.handle_operation(bad, w.clock.t)
    assert a.plugin.malformed == 1
    assert [m.static_id for m in a.plugin.negotiator.roster.members] == before
    assert a.plugin.negotiator.roster.get("B").cmd_speed_mps != pytest.approx(math.nan, nan_ok=True)


def test_request_of_an_unknown_plan_type_is_nacked() -> None:
    w = World(("A", 200.0))
    w.run(0.2)
    request = carma_msgs.MobilityRequest(
        m_header=carma_msgs.MobilityHeader(sender_id="Z", recipient_id="A", plan_id="p" * 36, timestamp_ms=1),
        strategy="Carma/Platooning", plan_type=carma_msgs.MobilityRequest.PLAN_CHANGE_LANE_LEFT,
        strategy_params="SIZE:1,SPEED:1.00,DTD:1.00")
    decision = w["A"].plugin.on_request(request, [])
    assert decision.answer.name == "NACK"


def test_a_member_leaving_mid_platoon_splits_the_tail_which_forms_again() -> None:
    w = World(("A", 200.0), ("B", 176.0), ("C", 152.0), ("D", 128.0))
    w.run(4.0)
    assert [m.static_id for m in w["A"].plugin.negotiator.roster.members] == ["A", "B", "C", "D"]
    w["B"].plugin.suspend()  # B's operator turns platooning off; B stays in the lane
    w["B"].active = False
    w.run(0.3)
    c, d = w["C"], w["D"]
    assert c.events("left") and d.events("left")  # both behind B split off
    assert any(e.other_id == "B" for e in c.events("member_departed"))
    w.run(3.0)
    # C leads the tail now, D joined it again behind; A's platoon is A alone
    assert d.state_name is PlatoonState.FOLLOWER and d.plugin.negotiator.leader_id == "C"
    assert w["A"].plugin.negotiator.roster.size == 1


def test_a_host_outside_the_required_lane_does_not_platoon() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    w["B"].route = PiecewiseRoute(20000.0, ((0.0, 30.0),), ((0.0, 2, 1),))  # the route wants lane 1
    w.run(1.0)
    assert w["B"].state_name is None and "requires lane 1" in w["B"].plugin.unavailable_reason
    assert not w["B"].events() if "platooning/events" in w["B"].pubsub.pubs else True
    assert w["A"].plugin.negotiator.roster.size == 1


def test_a_lost_answer_is_recovered_by_resending_the_request() -> None:
    w = World(("A", 200.0), ("B", 176.0))
    lost = {"n": 0}

    def drop_first_answer(src, dst, msg) -> bool:
        if isinstance(msg, carma_msgs.MobilityResponse) and lost["n"] == 0:
            lost["n"] += 1
            return True
        return False

    w.radio.drop = drop_first_answer
    w.run(2.0)
    b = w["B"]
    assert lost["n"] == 1 and b.state_name is PlatoonState.FOLLOWER  # well before the 5 s timeout
    assert not b.events("join_timed_out") and len(b.events("join_requested")) == 1
    answers = [a.detail for a in w["A"].plugin.negotiator.log.answered if a.recipient_id == "B"]
    assert answers[0].startswith("accepted: gap") and answers[1] == "accepted (repeated request)"
