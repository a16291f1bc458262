"""Two hosts negotiate a lane change over real carma_msgs mobility messages.

Host A (lane 0) wants lane 1, where host B drives.  A's LaneChange broadcasts a
MobilityRequest through its MobilityRouter; B's router checks A's path against B's plan
and B's LaneChange answers.  A NACK delays A's change; silence lets it proceed.
"""

from __future__ import annotations

import numpy as np

from carma.guidance.conflict_detector import ConflictDetector, RoutePath
from carma.guidance.mobility_router import CarmaMobilityMessages, MobilityOutbox, MobilityRouter, MobilityRouterConfig
from carma.guidance.plugins import RoadwayObject, Trajectory, VehicleState
from carma.msgs import carma_msgs
from carma.plugins.lane_change import LaneChangePlugin, NegotiationState

from .fakes import Clock, FakeRoute, services

# A straight road: downtrack along ECEF +x, crosstrack (left) along +y, from a base point.
BASE = np.array([1113194.0, -4842575.0, 3985000.0])


def to_ecef(downtrack_m: float, crosstrack_m: float) -> tuple[float, float, float]:
    p = BASE + np.array([downtrack_m, crosstrack_m, 0.0])
    return (float(p[0]), float(p[1]), float(p[2]))


def to_route_space(xyz) -> tuple[float, float]:
    rel = np.asarray(xyz) - BASE
    return (float(rel[0]), float(rel[1]))


class Host:
    def __init__(self, host_id: str, clock: Clock, state: VehicleState, objects=()) -> None:
        self.inbox: list = []
        self.out_requests: list = []
        self.out_responses: list = []
        self.out_paths: list = []
        outbox = MobilityOutbox(self.out_requests.append, self.out_responses.append, self.out_paths.append)
        self.router = MobilityRouter(MobilityRouterConfig(host_static_id=host_id), outbox, CarmaMobilityMessages(),
                                     ConflictDetector(), to_route_space=to_route_space, to_ecef=to_ecef)
        svc = services("LaneChange", route=FakeRoute(lanes=3), state=state, objects=objects, clock=clock,
                       mobility_router=self.router)
        self.lane_change = LaneChangePlugin(svc)
        self.lane_change.initialize()


def deliver(src: Host, dst: Host, now: float) -> None:
    for msg in src.out_requests:
        dst.router.handle_request(msg, now)
    for msg in src.out_responses:
        dst.router.handle_response(msg, now)
    for msg in src.out_paths:
        dst.router.handle_path(msg, now)
    src.out_requests.clear()
    src.out_responses.clear()
    src.out_paths.clear()


def straight(t0: float, d0: float, speed: float, cross: float, n: int = 80) -> RoutePath:
    t = t0 + 0.1 * np.arange(n)
    return RoutePath(t, d0 + speed * (t - t0), np.full(n, cross))


def setup(b_downtrack_m: float) -> tuple[Clock, Host, Host]:
    clock = Clock(100.0)
    a_state = VehicleState(now_s=100.0, downtrack_m=0.0, crosstrack_m=0.0, speed_mps=20.0, lane_index=0, valid=True)
    b_state = VehicleState(now_s=100.0, downtrack_m=b_downtrack_m, crosstrack_m=3.7, speed_mps=20.0, lane_index=1,
                           valid=True)
    seen_b = RoadwayObject(id=2, downtrack_m=b_downtrack_m, crosstrack_m=3.7, speed_mps=20.0, lane_index=1,
                           static_id="B-2")
    a = Host("A-1", clock, a_state, objects=(seen_b,))
    b = Host("B-2", clock, b_state)
    b.router.set_host_plan(straight(100.0, b_downtrack_m, 20.0, 3.7), now=100.0)
    return clock, a, b


def test_path_round_trip_through_real_messages() -> None:
    clock, a, b = setup(b_downtrack_m=20.0)
    (path_msg,) = b.out_paths
    assert isinstance(path_msg, carma_msgs.MobilityPath)
    assert path_msg.m_header.recipient_id == carma_msgs.MobilityHeader.BROADCAST
    assert 1 + len(path_msg.trajectory) == 60
    deliver(b, a, 100.0)
    assert a.router.conflict_detector.stored_vehicle_ids(100.0) == ["B-2"]


def test_nack_delays_the_lane_change() -> None:
    clock, a, b = setup(b_downtrack_m=4.0)  # B alongside, just ahead, in the target lane
    assert a.lane_change.plan_subtrajectory(Trajectory(0.0, 300.0), 0.0, 250.0, target_lane=1) is False
    (request,) = a.out_requests
    assert isinstance(request, carma_msgs.MobilityRequest)
    assert request.strategy == "Carma/LaneChange"
    assert request.plan_type == carma_msgs.MobilityRequest.PLAN_CHANGE_LANE_LEFT
    assert request.has_trajectory and len(request.trajectory) > 0
    deliver(a, b, 100.1)
    (response,) = b.out_responses
    assert response.is_accepted is False
    assert response.reason == carma_msgs.MobilityResponse.REASON_PLAN_CONFLICT
    clock.t = 100.2
    deliver(b, a, 100.2)
    assert a.lane_change.state is NegotiationState.REJECTED
    assert a.lane_change.last_nacked_by == ("B-2",)
    clock.t = 101.0
    trajectory = Trajectory(0.0, 300.0)
    assert a.lane_change.plan_subtrajectory(trajectory, 0.0, 250.0, target_lane=1) is False  # delayed
    assert trajectory.lateral == ()


def test_silence_lets_the_lane_change_proceed() -> None:
    clock, a, b = setup(b_downtrack_m=150.0)  # B in the target lane but well ahead of A's path
    a.lane_change.min_gap_m = 200.0            # A's own check still sees a possible conflict
    assert a.lane_change.plan_subtrajectory(Trajectory(0.0, 300.0), 0.0, 250.0, target_lane=1) is False
    deliver(a, b, 100.1)
    assert b.out_responses == []  # broadcast, no conflict with B's plan: B stays silent
    clock.t = 101.6
    a.router.tick(101.6)  # the 1.5 s wait ends with no NACK
    assert a.lane_change.state is NegotiationState.CLEARED
    trajectory = Trajectory(0.0, 300.0)
    assert a.lane_change.plan_subtrajectory(trajectory, 0.0, 250.0, target_lane=1) is True
    assert trajectory.lateral[0].to_lane == 1


def test_accepted_request_reaches_b_conflict_handler() -> None:
    clock, a, b = setup(b_downtrack_m=150.0)
    notified = []
    b.router.conflict_detector.register_handler(notified.append)
    a.lane_change.min_gap_m = 200.0
    a.lane_change.plan_subtrajectory(Trajectory(0.0, 300.0), 0.0, 250.0, target_lane=1)
    deliver(a, b, 100.1)
    # B stored A's requested path (it did not refuse it), so its Yield would plan around it.
    assert "A-1" in b.router.conflict_detector.stored_vehicle_ids(100.1)
