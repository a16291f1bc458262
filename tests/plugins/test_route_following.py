"""Route Following and lane ends: a lane that ends forces the merge, or a stop before the
end with a take-over request; lane keeping only without lateral control."""

from __future__ import annotations

import pytest

from carma.guidance.plugins import (
    AlertLevel,
    Dimension,
    InstructionAction,
    PiecewiseRoute,
    RoadwayObject,
    Trajectory,
    VehicleLimits,
    VehicleState,
)
from carma.plugins.lane_change import LaneChangePlugin
from carma.plugins.route_following import LATERAL_CONTROL_UNAVAILABLE, RouteFollowingPlugin, plan_stop

from .fakes import Alerts, services
from .test_lane_change import FakeRouter

LANE_END_M = 500.0  # lane 0 of two ends here; margin 15 m -> stop point 485 m


class Ui:
    def __init__(self) -> None:
        self.shown = []

    def instruct(self, text, kind=None, action=None) -> None:
        self.shown.append((text, kind, action))


def ending_route(required=None) -> PiecewiseRoute:
    return PiecewiseRoute(2000.0, ((0.0, 25.0),), ((0.0, 2, required),), reference_lane=0,
                          lane_ends={0: LANE_END_M})


def setup(state: VehicleState, objects=(), router=None, route=None, lag_s=None):
    route = route or ending_route()
    alerts, ui = Alerts(), Ui()
    limits = VehicleLimits(max_accel_mps2=2.0, max_decel_mps2=2.0) if lag_s is None else \
        VehicleLimits(max_accel_mps2=2.0, max_decel_mps2=2.0, actuator_lag_s=lag_s)
    lc = LaneChangePlugin(services("LaneChange", route=route, state=state, objects=objects,
                                   mobility_router=router, limits=limits))
    lc.initialize()
    lc.loop()
    rf = RouteFollowingPlugin(services("RouteFollowing", route=route, state=state, alerts=alerts, ui=ui,
                                       limits=limits, params={} if lag_s is None else {"stop_response_s": 0.0},
                                       tactical_lookup=lambda name: lc if name == "LaneChange" and lc.available
                                       else None))
    rf.loop()
    return rf, lc, alerts, ui


def test_plan_stop_brakes_at_the_latest_point() -> None:
    stop = plan_stop(0.0, 20.0, 485.0, 2.0)
    assert stop.feasible and stop.brake_start_m == pytest.approx(385.0) and stop.stop_m == 485.0
    faster = plan_stop(0.0, 20.0, 485.0, 2.0, max_accel_mps2=2.0, speed_cap_mps=25.0)
    assert faster.start_speed_mps == 25.0 and faster.brake_start_m == pytest.approx(485.0 - 625.0 / 4.0)
    uncapped = plan_stop(300.0, 20.0, 485.0, 2.0, max_accel_mps2=2.0)
    assert uncapped.start_speed_mps ** 2 == pytest.approx(400.0 + 2.0 * 2.0 * (uncapped.brake_start_m - 300.0))
    late = plan_stop(450.0, 20.0, 485.0, 2.0)
    assert not late.feasible and late.brake_start_m == 450.0 and late.stop_m == pytest.approx(550.0)


def test_a_lane_end_forces_the_merge_before_the_stop_point() -> None:
    host = VehicleState(downtrack_m=100.0, speed_mps=20.0, lane_index=0, valid=True)
    rf, _lc, alerts, ui = setup(host)
    trajectory = Trajectory(100.0, 400.0)
    rf.plan_trajectory(trajectory, 20.0)
    changes = [m for m in trajectory.lateral if m.kind == "LaneChange"]
    assert len(changes) == 1 and (changes[0].start_lane, changes[0].end_lane) == (0, 1)
    assert changes[0].end_dist_m <= LANE_END_M - 15.0
    assert trajectory.free_spans(Dimension.LATERAL) == []
    assert alerts.raised == [] and ui.shown == []


def test_while_in_the_ending_lane_the_plan_can_always_stand_before_its_end() -> None:
    # A neighbour alongside in lane 1: the change waits on a negotiation, so the host keeps
    # the lane -- and the longitudinal plan stops at 485 m: speeding up at 2 m/s^2 from 20 m/s
    # the host meets the 2 m/s^2 braking curve at 342.5 m (23.9 m/s), under the 25 m/s limit.
    host = VehicleState(downtrack_m=300.0, speed_mps=20.0, lane_index=0, valid=True)
    neighbour = RoadwayObject(id=7, downtrack_m=305.0, crosstrack_m=3.7, speed_mps=20.0, lane_index=1)
    router = FakeRouter()
    rf, lc, alerts, ui = setup(host, objects=(neighbour,), router=router, lag_s=0.0)  # no lag: exact numbers
    trajectory = Trajectory(300.0, 600.0)
    response = rf.plan_trajectory(trajectory, 20.0)
    assert [m.kind for m in trajectory.lateral] == ["LaneKeeping"] and len(router.requests) == 1
    assert response is not None and response.delayed_replan_ms is not None  # retry while approaching
    stop = [(m.kind, round(m.start_dist_m, 1), round(m.end_dist_m, 1), m.end_speed_mps)
            for m in trajectory.longitudinal]
    assert stop == [("SlowDown", 342.5, 485.0, 0.0), ("SteadySpeed", 485.0, 600.0, 0.0)]
    assert trajectory.longitudinal[0].start_speed_mps == pytest.approx(570.0 ** 0.5)
    assert trajectory.free_spans(Dimension.LONGITUDINAL) == [(300.0, 342.5)]  # Cruising plans up to it
    assert ui.shown == []  # a merge still fits


def test_no_merge_possible_before_the_end_stops_and_asks_for_a_take_over() -> None:
    host = VehicleState(downtrack_m=455.0, speed_mps=8.0, lane_index=0, valid=True)
    neighbour = RoadwayObject(id=7, downtrack_m=458.0, crosstrack_m=3.7, speed_mps=8.0, lane_index=1)
    rf, _lc, alerts, ui = setup(host, objects=(neighbour,), router=FakeRouter())
    trajectory = Trajectory(455.0, 600.0)
    rf.plan_trajectory(trajectory, 8.0)
    assert not any(m.kind == "LaneChange" for m in trajectory.lateral)
    last = trajectory.longitudinal[-1]
    assert last.end_speed_mps == 0.0 and trajectory.longitudinal[0].kind == "SlowDown"
    assert max(m.end_dist_m for m in trajectory.longitudinal if m.kind == "SlowDown") <= LANE_END_M - 15.0 + 1e-6
    assert [a for a, _ in alerts.raised] == [AlertLevel.WARNING]
    assert len(ui.shown) == 1 and ui.shown[0][2] is InstructionAction.TAKE_CONTROL
    rf.plan_trajectory(Trajectory(455.0, 600.0), 8.0)
    assert len(ui.shown) == 1  # once per lane end


def test_without_lateral_control_only_lane_keeping_and_no_endless_replans() -> None:
    host = VehicleState(downtrack_m=0.0, speed_mps=20.0, lane_index=0, valid=True, lateral_control_ok=False)
    route = PiecewiseRoute(2000.0, ((0.0, 25.0),), ((0.0, 2, None), (300.0, 2, 1)), reference_lane=0)
    rf, lc, alerts, ui = setup(host, route=route)
    assert not lc.available and "lateral control" in lc.limitation
    trajectory = Trajectory(0.0, 400.0)
    assert rf.plan_trajectory(trajectory, 20.0) is None  # no delayed replan for a change it cannot make
    assert [m.kind for m in trajectory.lateral] == ["LaneKeeping"]
    assert rf.limitation == LATERAL_CONTROL_UNAVAILABLE and rf.available


def test_without_lateral_control_a_lane_end_asks_for_a_take_over_at_once() -> None:
    host = VehicleState(downtrack_m=100.0, speed_mps=20.0, lane_index=0, valid=True, lateral_control_ok=False)
    rf, _lc, alerts, ui = setup(host)
    trajectory = Trajectory(100.0, 600.0)
    assert rf.plan_trajectory(trajectory, 20.0) is None
    assert [m.kind for m in trajectory.lateral] == ["LaneKeeping"]
    assert [m.kind for m in trajectory.longitudinal] == ["SlowDown", "SteadySpeed"]
    assert ui.shown[0][2] is InstructionAction.TAKE_CONTROL and "lateral control" in ui.shown[0][0]


def test_the_merge_target_is_the_lane_that_continues() -> None:
    # Lane 1 of three ends; lane 2 ends too: the merge goes right, to lane 0.
    route = PiecewiseRoute(2000.0, ((0.0, 25.0),), ((0.0, 3, None),), reference_lane=0,
                           lane_ends={1: LANE_END_M, 2: 800.0})
    host = VehicleState(downtrack_m=100.0, speed_mps=20.0, lane_index=1, valid=True)
    rf, _lc, _alerts, _ui = setup(host, route=route)
    trajectory = Trajectory(100.0, 400.0)
    rf.plan_trajectory(trajectory, 20.0)
    changes = [m for m in trajectory.lateral if m.kind == "LaneChange"]
    assert [(m.start_lane, m.end_lane) for m in changes] == [(1, 0)]


def onramp_route() -> PiecewiseRoute:
    """An acceleration lane: 3 lanes (0 ends at 500 m, lane 1 required), then 2 lanes where the
    same physical lane is numbered 0 (lanes count from the rightmost present)."""
    return PiecewiseRoute(2000.0, ((0.0, 25.0),), ((0.0, 3, 1), (LANE_END_M, 2, 0)), lane_ends={0: LANE_END_M})


def test_a_required_lane_past_a_lane_drop_is_read_in_that_stretch_s_numbering() -> None:
    from carma.plugins.route_following import find_required_lane_change
    route = onramp_route()
    assert find_required_lane_change(route, 1, 200.0, 900.0) is None  # lane 1 here is lane 0 there
    assert find_required_lane_change(route, 0, 200.0, 900.0) == (200.0, 1)
    assert find_required_lane_change(route, 2, 200.0, 900.0) == (200.0, 1)  # left of it: one to the right


def test_after_the_merge_the_plan_keeps_the_lane_it_merged_into() -> None:
    # no change back "right" once past the end of the acceleration lane (the renumbering)
    host = VehicleState(downtrack_m=100.0, speed_mps=20.0, lane_index=0, valid=True)
    rf, _lc, _alerts, _ui = setup(host, route=onramp_route())
    trajectory = Trajectory(100.0, 800.0)
    rf.plan_trajectory(trajectory, 20.0)
    changes = [(m.start_lane, m.end_lane) for m in trajectory.lateral if m.kind == "LaneChange"]
    assert changes == [(0, 1)]
    assert trajectory.free_spans(Dimension.LATERAL) == []


def test_plan_stop_brakes_early_enough_for_the_lag() -> None:
    plain = plan_stop(0.0, 20.0, 485.0, 2.0)
    lagged = plan_stop(0.0, 20.0, 485.0, 2.0, lag_s=1.5)
    assert lagged.feasible and lagged.stop_m == 485.0
    # braking at the limit from the brake point would stand v * lag short of the stop point
    assert lagged.brake_start_m == pytest.approx(485.0 - 20.0 * 1.5 - 100.0)
    assert lagged.brake_start_m < plain.brake_start_m and lagged.decel_mps2 < 2.0
    close = plan_stop(360.0, 20.0, 485.0, 2.0, lag_s=1.5)  # no room for the margin: brake at once
    assert close.feasible and close.brake_start_m == 360.0 and close.decel_mps2 == pytest.approx(400.0 / 250.0)
    assert plan_stop(450.0, 20.0, 485.0, 2.0, lag_s=1.5) == plan_stop(450.0, 20.0, 485.0, 2.0)  # infeasible


def test_stop_response_is_a_validated_parameter() -> None:
    host = VehicleState(downtrack_m=100.0, speed_mps=20.0, lane_index=0, valid=True)
    with pytest.raises(Exception, match="stop_response_s"):
        RouteFollowingPlugin(services("RouteFollowing", route=ending_route(), state=host,
                                      params={"stop_response_s": -1.0}))


def test_a_queued_trajectory_is_planned_from_the_lane_the_current_one_ends_in() -> None:
    # the host is still in lane 0, but the trajectory being executed ends with a change to
    # lane 1: the next one (queued after it) starts in lane 1, so its lane keeping is in lane 1
    host = VehicleState(downtrack_m=600.0, speed_mps=20.0, lane_index=0, valid=True)
    rf, _lc, _alerts, _ui = setup(host, route=PiecewiseRoute(2000.0, ((0.0, 25.0),), ((0.0, 2, None),)))
    queued = Trajectory(700.0, 900.0, entry_lane=1)
    rf.plan_trajectory(queued, 20.0)
    assert [(m.kind, m.start_lane) for m in queued.lateral] == [("LaneKeeping", 1)]
    assert queued.lane_before(800.0, host.lane_index) == 1
    here = Trajectory(600.0, 800.0)  # starting where the host is: its own lane
    rf.plan_trajectory(here, 20.0)
    assert [(m.kind, m.start_lane) for m in here.lateral] == [("LaneKeeping", 0)]


def _renumbered(route):
    """The planning cycle's renumbering rule on ``route`` (PlanningCycle.renumbered_lane)."""
    from types import SimpleNamespace

    from carma.guidance.cycle import PlanningCycle
    return lambda d, lane: PlanningCycle.renumbered_lane(SimpleNamespace(route=route), d, lane)


def test_lane_keeping_across_the_end_of_a_lane_to_its_right_continues_in_the_renumbered_lane() -> None:
    from carma.guidance.trajectory import IssueKind, verify_trajectory
    route = onramp_route()
    host = VehicleState(downtrack_m=100.0, speed_mps=20.0, lane_index=1, valid=True)
    rf, _lc, _alerts, _ui = setup(host, route=route)
    trajectory = Trajectory(100.0, 800.0)
    rf.plan_trajectory(trajectory, 20.0)
    pieces = [(m.kind, m.start_dist_m, m.end_dist_m, m.start_lane) for m in trajectory.lateral]
    assert pieces == [("LaneKeeping", 100.0, LANE_END_M, 1), ("LaneKeeping", LANE_END_M, 800.0, 0)]
    kinds = {i.kind for i in verify_trajectory(trajectory, entry_lane=1, lane_count_at=route.lane_count_at,
                                               renumbered_lane=_renumbered(route))}
    assert IssueKind.LANE_OUT_OF_RANGE not in kinds and IssueKind.LANE_DISCONTINUITY not in kinds
    # without the route's renumbering the same join is a discontinuity
    kinds = {i.kind for i in verify_trajectory(trajectory, entry_lane=1, lane_count_at=route.lane_count_at)}
    assert IssueKind.LANE_DISCONTINUITY in kinds


def test_the_renumbering_applies_only_at_a_lane_end_to_the_right() -> None:
    renumber = _renumbered(onramp_route())
    assert renumber(LANE_END_M, 1) == 0 and renumber(LANE_END_M, 2) == 1
    assert renumber(LANE_END_M, 0) == 0          # nothing to its right
    assert renumber(300.0, 1) == 1               # no lane ends there
    assert _renumbered(None)(LANE_END_M, 1) == 1  # no route: unchanged
