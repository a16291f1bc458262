"""Lane Change and Route Following: clear lanes change at once; a NACK delays the change."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pytest

from carma.guidance.plugins import (
    AlertLevel,
    Dimension,
    LaneKeeping,
    PiecewiseRoute,
    PluginError,
    RoadwayObject,
    Trajectory,
    VehicleState,
)
from carma.plugins.lane_change import (
    LANE_CHANGE_STRATEGY,
    PLAN_TYPE_CHANGE_LANE_LEFT,
    LaneChangePlugin,
    NegotiationState,
    target_lane_conflicts,
)
from carma.plugins.route_following import RouteFollowingPlugin, find_required_lane_change

from .fakes import Alerts, Clock, FakeRoute, services


@dataclass
class Outcome:
    plan_id: str
    accepted: bool
    nacked_by: tuple[str, ...] = ()


@dataclass
class FakeRouter:
    """Records requests; the test resolves them as the real router would."""

    requests: list[dict[str, Any]] = field(default_factory=list)
    handlers: dict[str, list[Any]] = field(default_factory=dict)
    cancelled: list[str] = field(default_factory=list)

    def request(self, strategy, plan_type, now, path=None, recipient_id=None, params="", urgency=0,
                on_outcome=None, timeout_s=None) -> str:
        plan_id = f"plan-{len(self.requests)}"
        self.requests.append(dict(strategy=strategy, plan_type=plan_type, now=now, path=path, plan_id=plan_id,
                                  on_outcome=on_outcome, timeout_s=timeout_s, recipient_id=recipient_id))
        return plan_id

    def resolve(self, accepted: bool, nacked_by: tuple[str, ...] = ()) -> None:
        last = self.requests[-1]
        last["on_outcome"](Outcome(last["plan_id"], accepted, nacked_by))

    def register_request_handler(self, strategy, handler) -> None:
        self.handlers.setdefault(strategy, []).append(handler)

    def unregister(self, handler) -> None:
        for hs in self.handlers.values():
            while handler in hs:
                hs.remove(handler)

    def cancel_request(self, plan_id) -> bool:
        self.cancelled.append(plan_id)
        return True

    def is_broadcast_message(self, msg) -> bool:
        return msg == "broadcast"


HOST = VehicleState(downtrack_m=0.0, speed_mps=20.0, lane_index=0, valid=True)
NEIGHBOUR = RoadwayObject(id=7, downtrack_m=5.0, crosstrack_m=3.7, speed_mps=20.0, lane_index=1, static_id="N-7")


def make(objects=(), router: FakeRouter | None = None, clock: Clock | None = None, alerts: Alerts | None = None,
         params=None) -> LaneChangePlugin:
    svc = services("LaneChange", route=FakeRoute(lanes=3), state=HOST, objects=objects, clock=clock or Clock(),
                   alerts=alerts or Alerts(), mobility_router=router, params=params or {})
    plugin = LaneChangePlugin(svc)
    plugin.initialize()
    return plugin


def test_clear_target_lane_changes_at_once() -> None:
    router = FakeRouter()
    plugin = make(objects=(), router=router)
    trajectory = Trajectory(0.0, 300.0)
    assert plugin.plan_subtrajectory(trajectory, 10.0, 250.0, target_lane=1) is True
    (change,) = trajectory.lateral
    assert (change.kind, change.from_lane, change.to_lane, change.start_dist_m) == ("LaneChange", 0, 1, 10.0)
    assert router.requests == []


def test_possible_conflict_broadcasts_request_and_waits() -> None:
    router = FakeRouter()
    plugin = make(objects=(NEIGHBOUR,), router=router)
    trajectory = Trajectory(0.0, 300.0)
    assert plugin.plan_subtrajectory(trajectory, 10.0, 250.0, target_lane=1) is False
    assert trajectory.lateral == ()
    (req,) = router.requests
    assert req["strategy"] == LANE_CHANGE_STRATEGY and req["plan_type"] == PLAN_TYPE_CHANGE_LANE_LEFT
    assert req["recipient_id"] is None  # broadcast
    assert 1.0 <= req["timeout_s"] <= 2.0
    assert req["path"][-1][2] == pytest.approx(3.7)  # ends in the next lane to the left
    assert plugin.state is NegotiationState.WAITING
    assert plugin.pending_delay_ms() is not None
    # Asked again while waiting: still no change and no second request.
    assert plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1) is False
    assert len(router.requests) == 1


def test_no_nack_lets_the_change_proceed() -> None:
    router = FakeRouter()
    plugin = make(objects=(NEIGHBOUR,), router=router)
    plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1)
    router.resolve(accepted=True)  # the wait ended with no NACK
    trajectory = Trajectory(0.0, 300.0)
    assert plugin.plan_subtrajectory(trajectory, 10.0, 250.0, target_lane=1) is True
    assert trajectory.lateral[0].to_lane == 1


def test_nack_delays_the_change_until_retry() -> None:
    clock = Clock(0.0)
    router = FakeRouter()
    plugin = make(objects=(NEIGHBOUR,), router=router, clock=clock, params={"retry_delay_s": 3.0})
    plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1)
    clock.t = 0.5
    router.resolve(accepted=False, nacked_by=("N-7",))
    assert plugin.state is NegotiationState.REJECTED and plugin.last_nacked_by == ("N-7",)
    clock.t = 2.0
    assert plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1) is False
    assert len(router.requests) == 1  # no new request before the retry delay
    clock.t = 3.6
    assert plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1) is False
    assert len(router.requests) == 2  # retried: asked again


def test_gives_up_after_max_attempts_with_operator_alert() -> None:
    clock, alerts, router = Clock(0.0), Alerts(), FakeRouter()
    plugin = make(objects=(NEIGHBOUR,), router=router, clock=clock, alerts=alerts,
                  params={"max_attempts": 2, "retry_delay_s": 1.0})
    for k in range(2):
        clock.t = 10.0 * k
        plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1)
        router.resolve(accepted=False, nacked_by=("N-7",))
    assert plugin.state is NegotiationState.GAVE_UP
    assert [level for level, _ in alerts.raised] == [AlertLevel.CAUTION]
    clock.t = 100.0
    assert plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1) is False
    assert len(router.requests) == 2


def test_without_router_a_possible_conflict_is_a_refusal() -> None:
    plugin = make(objects=(NEIGHBOUR,), router=None)
    assert plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1) is False
    assert plugin.state is NegotiationState.REJECTED


def test_change_that_does_not_fit_the_window_is_refused() -> None:
    plugin = make(router=FakeRouter())
    assert plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 40.0, target_lane=1) is False  # needs 100 m at 20 m/s


@pytest.mark.parametrize(
    ("obj_downtrack", "obj_speed", "expected"),
    [(5.0, 20.0, True), (200.0, 20.0, False), (-150.0, 20.0, False), (-60.0, 35.0, True), (60.0, 5.0, True)],
    ids=["alongside", "far-ahead", "far-behind", "fast-from-behind", "slow-ahead"],
)
def test_target_lane_conflict_check(obj_downtrack, obj_speed, expected) -> None:
    obj = RoadwayObject(id=1, downtrack_m=obj_downtrack, crosstrack_m=3.7, speed_mps=obj_speed, lane_index=1)
    hits = target_lane_conflicts([obj], 1, 0.0, 20.0, 0.0, 5.0, min_gap_m=5.0, time_gap_s=1.0)
    assert bool(hits) is expected


def test_objects_in_other_lanes_are_ignored() -> None:
    obj = RoadwayObject(id=1, downtrack_m=5.0, crosstrack_m=0.0, speed_mps=20.0, lane_index=0)
    assert target_lane_conflicts([obj], 1, 0.0, 20.0, 0.0, 5.0, 5.0, 1.0) == []


# -- the response side -----------------------------------------------------------
@pytest.mark.parametrize(
    ("conflicts", "message", "expected"),
    [(["conflict"], "broadcast", False), ([], "broadcast", None), ([], "unicast", True),
     (["conflict"], "unicast", False)],
    ids=["conflict-nack", "clear-broadcast-silent", "clear-unicast-ack", "conflict-unicast-nack"],
)
def test_responds_to_lane_change_requests(conflicts, message, expected) -> None:
    router = FakeRouter()
    plugin = make(router=router)
    (handler,) = router.handlers[LANE_CHANGE_STRATEGY]
    assert handler == plugin.on_lane_change_request
    assert handler(message, conflicts) is expected


def test_terminate_unregisters_and_cancels() -> None:
    router = FakeRouter()
    plugin = make(objects=(NEIGHBOUR,), router=router)
    plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1)
    plugin.terminate()
    assert router.handlers[LANE_CHANGE_STRATEGY] == [] and router.cancelled == ["plan-0"]


@pytest.mark.parametrize("params", [{"max_attempts": 0}, {"negotiation_wait_s": 0.0}, {"bogus": 1}],
                         ids=["zero-attempts", "zero-wait", "unknown"])
def test_bad_params_are_rejected(params) -> None:
    with pytest.raises(PluginError):
        LaneChangePlugin(services("LaneChange", params=params))


# -- route following ---------------------------------------------------------------
def route_following(route: FakeRoute, lane_change: LaneChangePlugin | None, state: VehicleState = HOST):
    svc = services("RouteFollowing", route=route, state=state,
                   tactical_lookup=lambda name: lane_change if name == "LaneChange" else None)
    return RouteFollowingPlugin(svc)


def lane_change_for(route: FakeRoute, objects=(), router=None) -> LaneChangePlugin:
    svc = services("LaneChange", route=route, state=HOST, objects=objects, mobility_router=router)
    plugin = LaneChangePlugin(svc)
    plugin.initialize()
    return plugin


def test_route_following_keeps_lane_without_requirement() -> None:
    route = FakeRoute()
    rf = route_following(route, lane_change_for(route))
    trajectory = Trajectory(0.0, 200.0)
    assert rf.plan_trajectory(trajectory, 20.0) is None
    assert [(m.kind, m.lane_index) for m in trajectory.lateral] == [("LaneKeeping", 0)]


def test_route_following_changes_lane_where_route_requires() -> None:
    route = FakeRoute(required=((400.0, 1000.0, 1),))
    rf = route_following(route, lane_change_for(route))
    rf.lead_m = 350.0
    trajectory = Trajectory(0.0, 300.0)
    rf.plan_trajectory(trajectory, 20.0)
    kinds = [(m.kind, m.start_lane, m.end_lane) for m in trajectory.lateral]
    assert kinds == [("LaneKeeping", 0, 0), ("LaneChange", 0, 1), ("LaneKeeping", 1, 1)]
    assert trajectory.lateral[1].start_dist_m == pytest.approx(50.0)
    assert trajectory.free_spans(Dimension.LATERAL) == []


def test_route_following_waits_while_lane_change_negotiates() -> None:
    route = FakeRoute(required=((400.0, 1000.0, 1),))
    router = FakeRouter()
    rf = route_following(route, lane_change_for(route, objects=(NEIGHBOUR,), router=router))
    trajectory = Trajectory(0.0, 300.0)
    response = rf.plan_trajectory(trajectory, 20.0)
    assert response is not None and response.delayed_replan_ms is not None
    assert [m.kind for m in trajectory.lateral] == ["LaneKeeping"]
    assert len(router.requests) == 1


def test_route_following_without_lane_change_plugin_alerts_and_keeps_lane() -> None:
    route = FakeRoute(required=((100.0, 1000.0, 1),))
    alerts = Alerts()
    svc = services("RouteFollowing", route=route, state=HOST, alerts=alerts)
    rf = RouteFollowingPlugin(svc)
    trajectory = Trajectory(0.0, 200.0)
    rf.plan_trajectory(trajectory, 20.0)
    assert [m.kind for m in trajectory.lateral] == ["LaneKeeping"]
    assert len(alerts.raised) == 1


def test_find_required_lane_change_is_exact() -> None:
    route = FakeRoute(required=((123.4, 500.0, 2),))
    assert find_required_lane_change(route, 0, 0.0, 600.0) == (123.4, 2)


@pytest.mark.parametrize(
    ("lane", "start", "end", "expected"),
    [(0, 0.0, 100.0, None), (2, 0.0, 600.0, None), (0, 200.0, 600.0, (200.0, 2)), (0, 600.0, 500.0, None)],
    ids=["before-the-stretch", "already-in-the-lane", "inside-the-stretch", "empty-window"],
)
def test_find_required_lane_change_cases(lane, start, end, expected) -> None:
    route = FakeRoute(required=((123.4, 500.0, 2),))
    assert find_required_lane_change(route, lane, start, end) == expected


def test_route_following_passes_the_target_lane_to_the_tactical_plugin() -> None:
    route = FakeRoute(required=((400.0, 1000.0, 2),))

    class Recorder(LaneChangePlugin):
        def plan_subtrajectory(self, trajectory, start_dist_m, end_dist_m, target_lane=None):
            self.asked = target_lane
            return False

    svc = services("LaneChange", route=route, state=HOST)
    recorder = Recorder(svc)
    rf = route_following(route, recorder)
    rf.plan_trajectory(Trajectory(0.0, 300.0), 20.0)
    assert recorder.asked == 2


def test_route_following_survives_a_raising_tactical_plugin() -> None:
    route = FakeRoute(required=((100.0, 1000.0, 1),))
    alerts = Alerts()

    class Broken(LaneChangePlugin):
        def plan_subtrajectory(self, trajectory, start_dist_m, end_dist_m, target_lane=None):
            trajectory.add_maneuver(LaneKeeping(start_dist_m, start_dist_m + 1.0, lane_index=0, planner="x"))
            raise RuntimeError("broken")

    broken = Broken(services("LaneChange", route=route, state=HOST))
    rf = RouteFollowingPlugin(services("RouteFollowing", route=route, state=HOST, alerts=alerts,
                                       tactical_lookup=lambda name: broken))
    trajectory = Trajectory(0.0, 200.0)
    rf.plan_trajectory(trajectory, 20.0)
    assert [(m.kind, m.planner) for m in trajectory.lateral] == [("LaneKeeping", "RouteFollowing")]
    assert any("broken" in text for _, text in alerts.raised)


@pytest.mark.parametrize("target", [-1, 1.5, True], ids=["negative", "float", "bool"])
def test_bad_target_lane_is_refused(target) -> None:
    plugin = make(router=FakeRouter())
    with pytest.raises(PluginError, match="target_lane"):
        plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=target)


def test_requested_path_ends_on_the_route_lane_centre() -> None:
    route = PiecewiseRoute(lanes=((0.0, 3, None),), lane_width_m=3.5)  # roadbed centre: lane 1 at 0 m
    router = FakeRouter()
    state = VehicleState(downtrack_m=0.0, crosstrack_m=-3.5, speed_mps=20.0, lane_index=0, valid=True)
    neighbour = RoadwayObject(id=7, downtrack_m=5.0, crosstrack_m=0.0, speed_mps=20.0, lane_index=1)
    plugin = LaneChangePlugin(services("LaneChange", route=route, state=state, objects=(neighbour,),
                                       mobility_router=router))
    plugin.initialize()
    plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1)
    (req,) = router.requests
    assert req["path"][0][2] == pytest.approx(-3.5) and req["path"][-1][2] == pytest.approx(0.0)


def test_cleared_negotiation_asks_for_an_immediate_replan() -> None:
    asked: list[str] = []
    router = FakeRouter()
    svc = services("LaneChange", route=FakeRoute(lanes=3), state=HOST, objects=(NEIGHBOUR,),
                   mobility_router=router, replan_requester=asked.append)
    plugin = LaneChangePlugin(svc)
    plugin.initialize()
    plugin.plan_subtrajectory(Trajectory(0.0, 300.0), 10.0, 250.0, target_lane=1)
    assert asked == []
    router.resolve(accepted=True)
    assert len(asked) == 1 and "cleared" in asked[0]
