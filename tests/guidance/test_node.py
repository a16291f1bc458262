"""The guidance node in a simulated context, closed loop with a small fake vehicle."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

import guidance_fakes as fakes
from carma import msgs
from carma.core import Context, Node
from carma.core.errors import ConfigError
from carma.guidance.node import GuidanceNode
from carma.guidance.state_machine import GuidanceState
from carma.msgs import carma_msgs

VEH = "/veh1"


class FakeVehicle(Node):
    """Point mass with a first-order speed lag and the commanded acceleration limit (the
    controller driver, position and route in one), publishing what guidance listens to."""

    @dataclass
    class Params:
        tau_s: float = 0.5
        step_s: float = 0.05
        route_length_m: float = 2000.0

    def on_configure(self) -> None:
        self.x = 0.0
        self.v = 0.0
        self.cmd_speed = 0.0
        self.cmd_accel = 0.0
        self.enabled = False
        self.override = False
        self.max_abs_accel = 0.0
        self.enable_calls: list[bool] = []
        self.commands = 0
        self.lateral: list[int] = []
        self.create_subscription(carma_msgs.SpeedAccel, f"{VEH}/drivers/controller/cmd", self.on_cmd)
        self.create_subscription(carma_msgs.LateralControl, f"{VEH}/drivers/steering/cmd",
                                 lambda m: self.lateral.append(m.maneuver))
        self.create_service(carma_msgs.SetEnableRobotic, f"{VEH}/drivers/controller/enable_robotic", self.on_enable)
        self.host_pub = self.create_publisher(carma_msgs.HostState, f"{VEH}/environment/host_state")
        self.route_pub = self.create_publisher(carma_msgs.RouteState, f"{VEH}/environment/route_state")
        self.robot_pub = self.create_publisher(carma_msgs.RobotStatus, f"{VEH}/drivers/controller/robot_status")
        self.create_timer(self.params.step_s, self.step)

    def on_cmd(self, msg) -> None:
        self.commands += 1
        if self.enabled:
            self.cmd_speed, self.cmd_accel = msg.speed_mps, msg.max_accel_mps2

    def on_enable(self, request):
        self.enable_calls.append(bool(request.enable))
        self.enabled = bool(request.enable)
        if not self.enabled:
            self.cmd_speed = self.v
        return carma_msgs.SetEnableRobotic.Response(success=True, message="ok")

    def step(self) -> None:
        dt = self.params.step_s
        if self.enabled and not self.override:
            a = (self.cmd_speed - self.v) / self.params.tau_s
            limit = self.cmd_accel if self.cmd_accel > 0 else 3.0
            a = max(-limit, min(limit, a))
        else:
            a = 0.0
        self.max_abs_accel = max(self.max_abs_accel, abs(a))
        self.v = max(self.v + a * dt, 0.0)
        self.x += self.v * dt
        now = self.now()
        self.host_pub.publish(carma_msgs.HostState(header=msgs.header(now), speed_mps=self.v, accel_mps2=a,
                                                   position_valid=True, speed_valid=True))
        self.route_pub.publish(carma_msgs.RouteState(
            header=msgs.header(now), state=carma_msgs.RouteState.FOLLOWING_ROUTE, route_name="test",
            position_valid=True, route_length_m=self.params.route_length_m, downtrack_m=self.x, lane_index=0,
            lane_count=2, in_bounds=True, speed_limit_mps=20.0))
        self.robot_pub.publish(carma_msgs.RobotStatus(header=msgs.header(now), robot_enabled=self.enabled,
                                                      robot_active=self.enabled and not self.override,
                                                      driver_override=self.override))


BASE_PARAMS = {
    "plugins": ["FillSpeed", "KeepLane"],
    "required_plugins": [],
    "extra_plugins": {"FillSpeed": "guidance_fakes:FillSpeedPlugin", "KeepLane": "guidance_fakes:KeepLanePlugin",
                      "Raising": "guidance_fakes:RaisingPlugin"},
    "priority": ["Raising", "FillSpeed", "KeepLane"],
    "drivers_ready_at_start": True,
}


@pytest.fixture
def world():
    ctx = Context.simulated(seed=1)
    vehicle = ctx.add_node(FakeVehicle, "vehicle", namespace=f"{VEH}/sim")
    alerts: list = []
    plans: list = []
    states: list = []

    class Recorder(Node):
        def on_configure(self) -> None:
            self.create_subscription(carma_msgs.SystemAlert, f"{VEH}/system_alert", alerts.append)
            self.create_subscription(carma_msgs.TrajectoryPlan, f"{VEH}/guidance/plan", plans.append)
            self.create_subscription(carma_msgs.GuidanceState, f"{VEH}/guidance/state", states.append)
            self.engage = self.create_client(carma_msgs.SetGuidanceEngaged, f"{VEH}/guidance/engage")
            self.activation = self.create_client(carma_msgs.SetPluginActivation,
                                                 f"{VEH}/guidance/set_plugin_activation")
            self.plugins = self.create_client(carma_msgs.GetPlugins, f"{VEH}/guidance/get_plugins")
            self.alert_pub = self.create_publisher(carma_msgs.SystemAlert, f"{VEH}/system_alert")
            self.event_pub = self.create_publisher(carma_msgs.RouteEvent, f"{VEH}/environment/route_event")

    recorder = ctx.add_node(Recorder, "recorder", namespace=f"{VEH}/test")

    def start(params=None):
        merged = dict(BASE_PARAMS)
        merged.update(params or {})
        return ctx.add_node(GuidanceNode, "guidance", namespace=f"{VEH}/guidance", params=merged,
                            routes={"test": fakes.FlatRoute(2000.0, 20.0)})

    yield ctx, vehicle, recorder, start, alerts, plans, states
    ctx.shutdown()


def _engage(ctx, recorder, engage: bool = True):
    ctx.spin_for(0.2)  # let route and host state arrive
    response = recorder.engage.call(carma_msgs.SetGuidanceEngaged.Request(engage=engage))
    return response


def test_engage_refused_before_route(world) -> None:
    ctx, vehicle, recorder, start, *_ = world
    vehicle.deactivate()  # no route state at all
    guidance = start()
    response = recorder.engage.call(carma_msgs.SetGuidanceEngaged.Request(engage=True))
    assert not response.success and "no active route" in response.message
    assert guidance.state_machine.state is GuidanceState.DRIVERS_READY


def test_engage_cruise_tracks_plan_within_limits(world) -> None:
    ctx, vehicle, recorder, start, alerts, plans, states = world
    guidance = start()
    ctx.spin_for(0.5)
    response = _engage(ctx, recorder)
    assert response.success, response.message
    ctx.spin_for(1.0)
    assert guidance.state_machine.state is GuidanceState.ENGAGED
    assert vehicle.enable_calls == [True]
    ctx.spin_for(60.0)
    assert vehicle.v == pytest.approx(20.0, abs=0.3)
    assert len(plans) >= 3  # initial plan plus replans at 75 %
    assert plans[0].reason == "INITIAL_PLANNING" and not plans[0].queued
    assert any(p.reason == "NORMAL_REPLANNING" and p.queued for p in plans)
    assert guidance.cycle.tracker.rms_speed_error_mps < 0.5
    assert vehicle.max_abs_accel <= 2.0 + 1e-9
    assert set(vehicle.lateral) == {carma_msgs.LateralControl.KEEP_LANE}
    assert states[-1].state_name == "ENGAGED" and states[-1].usable_plugins == ["FillSpeed", "KeepLane"]
    assert not [a for a in alerts if a.type == carma_msgs.SystemAlert.WARNING]


def test_driver_override_goes_inactive_and_stops_commands(world) -> None:
    ctx, vehicle, recorder, start, *_ = world
    guidance = start()
    _engage(ctx, recorder)
    ctx.spin_for(5.0)
    vehicle.override = True
    ctx.spin_for(0.5)
    assert guidance.state_machine.state is GuidanceState.INACTIVE
    sent = vehicle.commands
    ctx.spin_for(2.0)
    assert vehicle.commands == sent
    vehicle.override = False
    response = _engage(ctx, recorder)
    assert response.success
    ctx.spin_for(0.5)
    assert guidance.state_machine.state is GuidanceState.ENGAGED


def test_disengage_service_releases_controller(world) -> None:
    ctx, vehicle, recorder, start, *_ = world
    guidance = start()
    _engage(ctx, recorder)
    ctx.spin_for(3.0)
    assert _engage(ctx, recorder, False).success
    ctx.spin_for(0.5)
    assert guidance.state_machine.state is GuidanceState.DRIVERS_READY
    assert vehicle.enable_calls == [True, False]


def test_fatal_alert_panics(world) -> None:
    ctx, vehicle, recorder, start, *_ = world
    guidance = start()
    _engage(ctx, recorder)
    ctx.spin_for(2.0)
    recorder.alert_pub.publish(carma_msgs.SystemAlert(type=carma_msgs.SystemAlert.FATAL, source="/veh1/im",
                                                      description="controller lost"))
    ctx.spin_for(0.5)
    assert guidance.state_machine.state is GuidanceState.SHUTDOWN
    assert vehicle.enable_calls[-1] is False
    assert all(h.state.value == "DESTROYED" for h in guidance.plugin_manager.handles())


def test_route_completed_finishes(world) -> None:
    ctx, vehicle, recorder, start, *_ = world
    guidance = start()
    _engage(ctx, recorder)
    ctx.spin_for(2.0)
    recorder.event_pub.publish(carma_msgs.RouteEvent(event=carma_msgs.RouteEvent.ROUTE_COMPLETED, route_name="test"))
    ctx.spin_for(0.5)
    assert guidance.state_machine.state is GuidanceState.DRIVERS_READY


def test_drivers_ready_alert_initializes_plugins(world) -> None:
    ctx, vehicle, recorder, start, *_ = world
    guidance = start({"drivers_ready_at_start": False})
    ctx.spin_for(0.3)
    assert guidance.state_machine.state is GuidanceState.STARTUP
    assert all(h.state.value == "UNINITIALIZED" for h in guidance.plugin_manager.handles())
    recorder.alert_pub.publish(carma_msgs.SystemAlert(type=carma_msgs.SystemAlert.DRIVERS_READY, source="/veh1/im"))
    ctx.spin_for(0.3)
    assert guidance.state_machine.state is GuidanceState.DRIVERS_READY
    assert all(h.state.value in ("RESUMED", "LOOPING") for h in guidance.plugin_manager.handles())


def test_raising_plugin_alerts_and_plan_still_filled(world) -> None:
    ctx, vehicle, recorder, start, alerts, plans, _ = world
    guidance = start({"plugins": ["Raising", "FillSpeed", "KeepLane"]})
    _engage(ctx, recorder)
    ctx.spin_for(3.0)
    assert guidance.state_machine.state is GuidanceState.ENGAGED
    assert plans and all(m.planner != "Raising" for m in plans[0].maneuvers)
    warnings = [a.description for a in alerts if a.type == carma_msgs.SystemAlert.WARNING]
    assert any("Raising" in text and "unavailable" in text for text in warnings)
    info = {p.name: p for p in recorder.plugins.call(carma_msgs.GetPlugins.Request()).plugins}
    assert not info["Raising"].available and "boom" in info["Raising"].fault
    assert info["FillSpeed"].available and info["FillSpeed"].strategic


def test_plugin_activation_service(world) -> None:
    ctx, vehicle, recorder, start, *_ = world
    guidance = start()
    off = recorder.activation.call(carma_msgs.SetPluginActivation.Request(name="KeepLane", activated=False))
    assert off.success
    assert guidance.plugin_manager.handle("KeepLane").state.value == "SUSPENDED"
    unknown = recorder.activation.call(carma_msgs.SetPluginActivation.Request(name="Nope", activated=True))
    assert not unknown.success and "Nope" in unknown.message


def test_unknown_parameter_is_refused(world) -> None:
    ctx, vehicle, recorder, start, *_ = world
    with pytest.raises(ConfigError, match="horizon_m"):
        start({"horizon_m": 10.0})


def test_builtin_plugins_cruise(world) -> None:
    """The shipped plug-ins (Cruising, RouteFollowing, LaneChange, Yield; Platooning loads
    deactivated until the operator turns it on) drive the same loop."""
    ctx, vehicle, recorder, start, alerts, plans, _ = world
    guidance = start({"plugins": [], "required_plugins": ["Cruising", "RouteFollowing", "LaneChange"],
                      "extra_plugins": {}, "priority": ["Yield", "RouteFollowing", "Cruising"]})
    assert sorted(guidance.plugin_manager.names()) == ["CooperativeMerge", "Cruising", "LaneChange", "Platooning",
                                                       "RouteFollowing", "SpeedHarmonization", "TrafficSignal",
                                                       "Yield"]
    assert guidance.plugin_manager.handle("Platooning").state.value not in ("RESUMED", "LOOPING")
    assert _engage(ctx, recorder).success
    ctx.spin_for(60.0)
    assert guidance.state_machine.state is GuidanceState.ENGAGED
    assert vehicle.v == pytest.approx(20.0, abs=0.3)
    assert guidance.cycle.tracker.rms_speed_error_mps < 0.5
    assert vehicle.max_abs_accel <= 2.0 + 1e-9
    assert {m.planner for p in plans for m in p.maneuvers} >= {"Cruising", "RouteFollowing"}
