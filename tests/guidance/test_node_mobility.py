"""Guidance nodes on the inproc runtime: mobility router wiring, lane-change negotiation
between two vehicles over topics, host-path crosstrack, plug-in replan requests and
start-up after the interface manager's first DRIVERS_READY."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import guidance_fakes as fakes
from carma import msgs
from carma.core import Context, Node
from carma.environment.route.files import load_route_directory
from carma.environment.route.node import DEFAULT_ROUTE_DIRECTORY
from carma.guidance.conflict_detector import route_path_from_ecef
from carma.guidance.maneuvers import ComplexManeuver, LaneChange, LaneKeeping
from carma.guidance.mobility_router import CarmaMobilityMessages
from carma.guidance.node import MOBILITY_KINDS, GuidanceNode, planned_crosstrack_m
from carma.guidance.plugins import PiecewiseRoute, Trajectory
from carma.guidance.route_view import RouteAdapter
from carma.guidance.state_machine import GuidanceState
from carma.msgs import carma_msgs
from carma.plugins.lane_change import LANE_CHANGE_STRATEGY, NegotiationState

ROUTE_NAME = "freeway_straight"  # 3 lanes, route line on lane 1 (the required lane), 29 m/s
LANE_CENTRE_M = {0: -3.7, 1: 0.0, 2: 3.7}
SPEED_LIMIT_MPS = 29.0576  # both cars cruise at the limit: the requested path (constant speed) is their plan


@pytest.fixture(scope="module")
def shipped_route():
    routes, _ = load_route_directory(DEFAULT_ROUTE_DIRECTORY)
    return routes[ROUTE_NAME]


class Car(Node):
    """Controller, position and route for one vehicle: a point mass with a speed lag that
    holds its lane (lateral commands are for the driver in CARMA v2)."""

    @dataclass
    class Params:
        x0_m: float = 0.0
        v0_mps: float = 20.0
        lane: int = 0
        step_s: float = 0.05

    def on_configure(self) -> None:
        veh = "/" + [s for s in self.namespace.split("/") if s][0]
        self.x, self.v = self.params.x0_m, self.params.v0_mps
        self.cmd_speed, self.enabled = self.v, False
        self.create_subscription(carma_msgs.SpeedAccel, f"{veh}/drivers/controller/cmd", self.on_cmd)
        self.create_service(carma_msgs.SetEnableRobotic, f"{veh}/drivers/controller/enable_robotic", self.on_enable)
        self.host_pub = self.create_publisher(carma_msgs.HostState, f"{veh}/environment/host_state")
        self.route_pub = self.create_publisher(carma_msgs.RouteState, f"{veh}/environment/route_state")
        self.robot_pub = self.create_publisher(carma_msgs.RobotStatus, f"{veh}/drivers/controller/robot_status")
        self.create_timer(self.params.step_s, self.step)

    def on_cmd(self, msg) -> None:
        if self.enabled:
            self.cmd_speed = msg.speed_mps

    def on_enable(self, request):
        self.enabled = bool(request.enable)
        return carma_msgs.SetEnableRobotic.Response(success=True, message="ok")

    def step(self) -> None:
        dt = self.params.step_s
        a = max(-2.0, min(2.0, (self.cmd_speed - self.v) / 0.5)) if self.enabled else 0.0
        self.v = max(self.v + a * dt, 0.0)
        self.x += self.v * dt
        now = self.now()
        lane = self.params.lane
        self.host_pub.publish(carma_msgs.HostState(header=msgs.header(now), speed_mps=self.v, accel_mps2=a,
                                                   position_valid=True, speed_valid=True))
        self.route_pub.publish(carma_msgs.RouteState(
            header=msgs.header(now), state=carma_msgs.RouteState.FOLLOWING_ROUTE, route_name=ROUTE_NAME,
            position_valid=True, route_length_m=3000.0, downtrack_m=self.x, crosstrack_m=LANE_CENTRE_M[lane],
            lane_index=lane, lane_count=3, lane_width_m=3.7, required_lane=1, in_bounds=True,
            speed_limit_mps=29.0576))
        self.robot_pub.publish(carma_msgs.RobotStatus(header=msgs.header(now), robot_enabled=self.enabled,
                                                      robot_active=self.enabled, driver_override=False))


class Radio(Node):
    """Delivers each vehicle's outbound mobility topics to the other's inbound ones (the
    Message nodes and the channel, collapsed), records them, and feeds veh1's sensor fusion
    with veh2 as a roadway object."""

    def on_configure(self) -> None:
        self.sent: dict[tuple[str, str], list] = {}
        self.times: dict[tuple[str, str], list[float]] = {}
        self.cars: dict[str, Car] = {}
        for src, dst in (("veh1", "veh2"), ("veh2", "veh1")):
            for kind, msg_type in MOBILITY_KINDS:
                pub = self.create_publisher(msg_type, f"/{dst}/environment/mobility_{kind}_inbound")
                self.create_subscription(msg_type, f"/{src}/environment/mobility_{kind}_outbound",
                                         self._relay(src, kind, pub))
        self.obstacles = self.create_publisher(carma_msgs.RoadwayObstacleList, "/veh1/environment/roadway_obstacles")
        self.create_timer(0.1, self.sense)

    def _relay(self, src: str, kind: str, pub):
        def relay(msg) -> None:
            self.sent.setdefault((src, kind), []).append(msg)
            self.times.setdefault((src, kind), []).append(self.now())
            pub.publish(msg)

        return relay

    def sense(self) -> None:
        host, other = self.cars.get("veh1"), self.cars.get("veh2")
        if host is None or other is None:
            return
        gap = other.x - host.x
        self.obstacles.publish(carma_msgs.RoadwayObstacleList(header=msgs.header(self.now()), obstacles=[
            carma_msgs.RoadwayObstacle(id=2, static_id="veh2", connected=True, downtrack_m=other.x,
                                       crosstrack_m=LANE_CENTRE_M[other.params.lane], lane_index=other.params.lane,
                                       length_m=4.5, width_m=1.8, speed_mps=other.v, relative_downtrack_m=gap,
                                       gap_m=abs(gap) - 4.5)]))


GUIDANCE_PARAMS = {"drivers_ready_at_start": True, "plugin_params": {"LaneChange": {"retry_delay_s": 3.0}}}


def two_vehicles(shipped_route, veh2_ahead_m: float):
    ctx = Context.simulated(seed=3)
    radio = ctx.add_node(Radio, "radio", namespace="/channel")
    cars, guidance = {}, {}
    for veh, x0, lane in (("veh1", 100.0, 0), ("veh2", 100.0 + veh2_ahead_m, 1)):
        cars[veh] = ctx.add_node(Car, "car", namespace=f"/{veh}/sim",
                                 params={"x0_m": x0, "lane": lane, "v0_mps": SPEED_LIMIT_MPS})
        guidance[veh] = ctx.add_node(GuidanceNode, "guidance", namespace=f"/{veh}/guidance",
                                     params=GUIDANCE_PARAMS, routes={ROUTE_NAME: shipped_route})
    radio.cars = cars
    ctx.spin_for(0.3)
    for veh in ("veh2", "veh1"):  # veh2 first, so it has a plan when veh1 asks
        client = guidance[veh].create_client(carma_msgs.SetGuidanceEngaged, f"/{veh}/guidance/engage")
        assert client.call(carma_msgs.SetGuidanceEngaged.Request(engage=True)).success
        ctx.spin_for(0.3)
    return ctx, radio, cars, guidance


def lane_change_requests(radio: Radio) -> list:
    return [m for m in radio.sent.get(("veh1", "request"), []) if m.strategy == LANE_CHANGE_STRATEGY]


def test_router_is_wired_to_the_message_node_topics(shipped_route) -> None:
    ctx, radio, cars, guidance = two_vehicles(shipped_route, veh2_ahead_m=300.0)
    try:
        router = guidance["veh1"].mobility_router
        assert router is not None and router.config.host_static_id == "veh1"
        assert router.config.host_bsm_id == ""  # the Message node fills hostBSMId
        assert guidance["veh1"].plugin_manager.handle("LaneChange").plugin.services.mobility_router is router
        ctx.spin_for(1.0)
        # Each engaged vehicle announces its plan; the other stores it in its conflict detector.
        assert radio.sent[("veh1", "path")] and radio.sent[("veh2", "path")]
        assert guidance["veh2"].conflict_detector.stored_vehicle_ids(ctx.now()) == ["veh1"]
        assert guidance["veh1"].conflict_detector.stored_vehicle_ids(ctx.now()) == ["veh2"]
    finally:
        ctx.shutdown()


def test_host_path_carries_the_planned_lane_centre(shipped_route) -> None:
    ctx, radio, cars, guidance = two_vehicles(shipped_route, veh2_ahead_m=300.0)
    try:
        ctx.spin_for(0.5)
        path = radio.sent[("veh2", "path")][-1]  # veh2 keeps lane 1: the route line
        geometry = CarmaMobilityMessages().geometry(path)
        adapter = RouteAdapter(shipped_route)
        route_path = route_path_from_ecef(geometry.start_ecef_m, geometry.offsets_m, geometry.start_time_s,
                                          adapter.to_route_space)
        assert len(route_path) == 60
        assert np.allclose(route_path.crosstrack_m, LANE_CENTRE_M[1], atol=0.05)
        published_s = radio.times[("veh2", "path")][-1]
        car = cars["veh2"]
        assert route_path.downtrack_m[0] == pytest.approx(car.x - car.v * (ctx.now() - published_s), abs=2.0)
    finally:
        ctx.shutdown()


def test_lane_change_request_nacked_by_the_vehicle_alongside(shipped_route) -> None:
    ctx, radio, cars, guidance = two_vehicles(shipped_route, veh2_ahead_m=2.0)
    try:
        ctx.spin_for(1.0)
        requests = lane_change_requests(radio)
        assert len(requests) == 1 and requests[0].m_header.recipient_id == carma_msgs.MobilityHeader.BROADCAST
        assert requests[0].plan_type == carma_msgs.MobilityRequest.PLAN_CHANGE_LANE_LEFT
        (response,) = radio.sent[("veh2", "response")]
        assert not response.is_accepted and response.reason == carma_msgs.MobilityResponse.REASON_PLAN_CONFLICT
        assert response.m_header.recipient_id == "veh1"
        assert response.m_header.plan_id == requests[0].m_header.plan_id
        lane_change = guidance["veh1"].plugin_manager.handle("LaneChange").plugin
        assert lane_change.state is NegotiationState.REJECTED and lane_change.last_nacked_by == ("veh2",)
        assert not any(isinstance(m, LaneChange) for m in guidance["veh1"].executor.current.lateral)
    finally:
        ctx.shutdown()


def test_nack_delays_the_next_request_by_the_retry_delay(shipped_route) -> None:
    ctx, radio, cars, guidance = two_vehicles(shipped_route, veh2_ahead_m=2.0)
    try:
        ctx.spin_for(5.5)
        request_times = [t for t, m in zip(radio.times[("veh1", "request")], radio.sent[("veh1", "request")])
                         if m.strategy == LANE_CHANGE_STRATEGY]
        nack_times = radio.times[("veh2", "response")]
        assert len(request_times) == 2 and len(nack_times) == 2
        assert 3.0 - 1e-6 <= request_times[1] - nack_times[0] <= 3.0 + 0.3
    finally:
        ctx.shutdown()


def test_unanswered_broadcast_lets_the_lane_change_proceed(shipped_route) -> None:
    ctx, radio, cars, guidance = two_vehicles(shipped_route, veh2_ahead_m=20.0)
    try:
        ctx.spin_for(0.6)
        (request,) = lane_change_requests(radio)
        asked_at = radio.times[("veh1", "request")][0]
        ctx.spin_for(2.0)
        assert ("veh2", "response") not in radio.sent  # silence on a broadcast means yes
        plan = guidance["veh1"].executor.current
        changes = [m for m in plan.lateral if isinstance(m, LaneChange)]
        assert [(m.from_lane, m.to_lane, m.planner) for m in changes] == [(0, 1, "LaneChange")]
        # Replanned on the plug-in's request right after the wait, not at the next 75 % mark.
        assert guidance["veh1"].cycle.last_plan_time_s == pytest.approx(asked_at + 1.5, abs=0.15)
        # The host path announced after the change moves from lane 0's centre to lane 1's.
        path = radio.sent[("veh1", "path")][-1]
        geometry = CarmaMobilityMessages().geometry(path)
        route_path = route_path_from_ecef(geometry.start_ecef_m, geometry.offsets_m, geometry.start_time_s,
                                          RouteAdapter(shipped_route).to_route_space)
        assert route_path.crosstrack_m[0] == pytest.approx(LANE_CENTRE_M[0], abs=0.3)
        assert route_path.crosstrack_m[-1] > route_path.crosstrack_m[0] + 1.0
    finally:
        ctx.shutdown()


# -- planned crosstrack ---------------------------------------------------------------------
ROUTE3 = PiecewiseRoute(1000.0, lanes=((0.0, 3, None),), lane_width_m=3.5)  # lane centres -3.5, 0, 3.5


def _keep_then_change() -> Trajectory:
    return Trajectory(0.0, 300.0, lateral=[LaneKeeping(0.0, 100.0, lane_index=0),
                                           LaneChange(100.0, 200.0, from_lane=0, to_lane=1),
                                           LaneKeeping(200.0, 300.0, lane_index=1)])


@pytest.mark.parametrize(("downtrack", "expected"), [(50.0, -3.5), (150.0, -1.75), (250.0, 0.0), (300.0, 0.0),
                                                     (400.0, 9.9)],
                         ids=["keeping-lane-0", "mid-change", "keeping-lane-1", "at-the-end", "past-the-plan"])
def test_planned_crosstrack_follows_lane_centres(downtrack, expected) -> None:
    assert planned_crosstrack_m((_keep_then_change(),), downtrack, ROUTE3, 9.9) == pytest.approx(expected)


def test_planned_crosstrack_of_a_complex_maneuver_and_without_route() -> None:
    trajectory = Trajectory(0.0, 100.0, lateral=[LaneKeeping(0.0, 50.0, lane_index=0)])
    trajectory.set_complex_maneuver(fakes.HoldComplex(50.0, 400.0, 20.0, 0.0, 30.0, 2))
    assert planned_crosstrack_m((trajectory,), 200.0, ROUTE3, 9.9) == pytest.approx(3.5)
    assert planned_crosstrack_m((trajectory,), 20.0, None, 9.9) == 9.9
    assert isinstance(trajectory.complex_maneuver, ComplexManeuver)


# -- replan requests and late start ------------------------------------------------------------
FAKE_PARAMS = {
    "plugins": ["FillSpeed", "KeepLane", "ReplanAsker"],
    "required_plugins": [],
    "extra_plugins": {"FillSpeed": "guidance_fakes:FillSpeedPlugin", "KeepLane": "guidance_fakes:KeepLanePlugin",
                      "ReplanAsker": "guidance_fakes:ReplanAskerPlugin"},
    "priority": ["ReplanAsker", "FillSpeed", "KeepLane"],
    "drivers_ready_at_start": True,
}


def one_vehicle(params=None):
    ctx = Context.simulated(seed=5)
    car = ctx.add_node(Car, "car", namespace="/veh1/sim", params={"lane": 1})
    merged = dict(FAKE_PARAMS)
    merged.update(params or {})
    guidance = ctx.add_node(GuidanceNode, "guidance", namespace="/veh1/guidance", params=merged,
                            routes={ROUTE_NAME: fakes.FlatRoute(3000.0, 20.0, 3)})
    return ctx, car, guidance


def test_plugin_replan_request_replans_at_once_and_is_rate_limited() -> None:
    ctx, car, guidance = one_vehicle()
    try:
        ctx.spin_for(0.3)
        client = guidance.create_client(carma_msgs.SetGuidanceEngaged, "/veh1/guidance/engage")
        assert client.call(carma_msgs.SetGuidanceEngaged.Request(engage=True)).success
        ctx.spin_for(1.0)
        plans = guidance.plan_count
        asker = guidance.plugin_manager.handle("ReplanAsker").plugin
        asker.services.request_replan("first")
        ctx.spin_for(0.15)
        assert guidance.plan_count == plans + 1
        asker.services.request_replan("second, too soon")
        ctx.spin_for(0.15)
        assert guidance.plan_count == plans + 1  # held back by plugin_replan_min_interval_s (0.5 s)
        ctx.spin_for(0.5)
        assert guidance.plan_count == plans + 2
    finally:
        ctx.shutdown()


def test_replan_request_is_ignored_when_not_engaged() -> None:
    ctx, car, guidance = one_vehicle()
    try:
        ctx.spin_for(0.3)
        guidance.plugin_manager.handle("ReplanAsker").plugin.services.request_replan("not engaged")
        ctx.spin_for(0.3)
        assert guidance.plan_count == 0 and guidance.state_machine.state is GuidanceState.DRIVERS_READY
    finally:
        ctx.shutdown()


def test_guidance_started_after_drivers_ready_still_finds_the_drivers() -> None:
    from carma.interface_manager.node import InterfaceManagerNode

    ctx = Context.simulated(seed=6)
    try:
        ctx.add_node(InterfaceManagerNode, "interface_manager", namespace="/veh1",
                     params={"driver_wait_time_s": 0.5, "state_alert_period_s": 1.0})

        class Drivers(Node):
            def on_configure(self) -> None:
                self.pub = self.create_publisher(carma_msgs.DriverStatus, "/veh1/drivers/discovery")
                self.create_timer(0.2, self.announce)

            def announce(self) -> None:
                for name, caps in (("/veh1/drivers/controller", ["lon_controller"]),
                                   ("/veh1/drivers/gnss", ["position"])):
                    self.pub.publish(carma_msgs.DriverStatus(header=msgs.header(self.now()), name=name,
                                                             status=carma_msgs.DriverStatus.OPERATIONAL,
                                                             capabilities=caps))

        ctx.add_node(Drivers, "drivers", namespace="/veh1/sim")
        ctx.spin_for(3.0)  # the first DRIVERS_READY went out long ago
        guidance = ctx.add_node(GuidanceNode, "guidance", namespace="/veh1/guidance",
                                params={**FAKE_PARAMS, "drivers_ready_at_start": False},
                                routes={ROUTE_NAME: fakes.FlatRoute(3000.0, 20.0, 3)})
        assert guidance.state_machine.state is GuidanceState.STARTUP
        ctx.spin_for(1.1)  # one re-announcement period
        assert guidance.state_machine.state is GuidanceState.DRIVERS_READY
    finally:
        ctx.shutdown()


class Channel(Node):
    """Carries each vehicle's outbound V2X frames to the other's comms driver (a perfect radio)."""

    def on_configure(self) -> None:
        self.frames: dict[str, int] = {"veh1": 0, "veh2": 0}
        for src, dst in (("veh1", "veh2"), ("veh2", "veh1")):
            pub = self.create_publisher(carma_msgs.V2xFrame, f"/{dst}/drivers/comms/inbound")
            self.create_subscription(carma_msgs.V2xFrame, f"/{src}/drivers/comms/outbound", self._relay(src, pub))

    def _relay(self, src: str, pub):
        def relay(frame) -> None:
            self.frames[src] += 1
            pub.publish(frame)

        return relay


def test_negotiation_through_the_message_nodes_and_the_j2735_codec(shipped_route) -> None:
    from carma.environment.v2x.node import MessageNode

    ctx = Context.simulated(seed=4)
    try:
        ctx.add_node(Channel, "channel", namespace="/channel")
        seen: list = []
        cars, guidance = {}, {}
        for veh, x0, lane in (("veh1", 100.0, 0), ("veh2", 102.0, 1)):
            cars[veh] = ctx.add_node(Car, "car", namespace=f"/{veh}/sim",
                                     params={"x0_m": x0, "lane": lane, "v0_mps": SPEED_LIMIT_MPS})
            ctx.add_node(MessageNode, "message", namespace=f"/{veh}/environment")
            guidance[veh] = ctx.add_node(GuidanceNode, "guidance", namespace=f"/{veh}/guidance",
                                         params=GUIDANCE_PARAMS, routes={ROUTE_NAME: shipped_route})
        guidance["veh1"].create_subscription(carma_msgs.MobilityResponse, "/veh1/environment/mobility_response_inbound",
                                             seen.append)
        obstacles = guidance["veh1"].create_publisher(carma_msgs.RoadwayObstacleList,
                                                      "/veh1/environment/roadway_obstacles")
        ctx.spin_for(0.3)
        for veh in ("veh2", "veh1"):
            client = guidance[veh].create_client(carma_msgs.SetGuidanceEngaged, f"/{veh}/guidance/engage")
            assert client.call(carma_msgs.SetGuidanceEngaged.Request(engage=True)).success
            other = cars["veh2"]
            obstacles.publish(carma_msgs.RoadwayObstacleList(obstacles=[carma_msgs.RoadwayObstacle(
                id=2, static_id="veh2", downtrack_m=other.x, crosstrack_m=0.0, lane_index=1, length_m=4.5,
                width_m=1.8, speed_mps=other.v, gap_m=other.x - cars["veh1"].x - 4.5)]))
            ctx.spin_for(0.3)
        ctx.spin_for(1.0)
        assert len(seen) == 1 and not seen[0].is_accepted
        header = seen[0].m_header
        assert header.sender_id == "veh2" and header.recipient_id == "veh1"
        assert len(header.sender_bsm_id) == 8 and header.sender_bsm_id != "00000000"  # filled by veh2's Message node
        lane_change = guidance["veh1"].plugin_manager.handle("LaneChange").plugin
        assert lane_change.state is NegotiationState.REJECTED and lane_change.last_nacked_by == ("veh2",)
    finally:
        ctx.shutdown()
