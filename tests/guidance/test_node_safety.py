"""The guidance node's safety wiring: the guard between executor and controller, its alerts,
take-over requests and disengagement, capability-aware engagement, vehicle limits."""

from __future__ import annotations

import math

import pytest

import guidance_fakes as fakes
from carma import msgs
from carma.core import Context, Node
from carma.core.errors import ConfigError
from carma.core.vehicle import VehicleCharacteristics
from carma.guidance.executor import ExecutorOutput
from carma.guidance.node import GuidanceNode
from carma.guidance.safety import InterventionLevel
from carma.guidance.state_machine import GuidanceState
from carma.msgs import carma_msgs
from test_node import BASE_PARAMS, VEH, FakeVehicle


class BrakingVehicle(FakeVehicle):
    """The fake vehicle, but slowing down with the command's deceleration limit."""

    def on_cmd(self, msg) -> None:
        self.commands += 1
        self.last_cmd = msg
        if self.enabled:
            self.cmd_speed = msg.speed_mps
            self.cmd_accel = msg.max_accel_mps2 if msg.speed_mps > self.v else (msg.max_decel_mps2 or
                                                                                 msg.max_accel_mps2)


@pytest.fixture
def rig():
    ctx = Context.simulated(seed=1)
    vehicle = ctx.add_node(BrakingVehicle, "vehicle", namespace=f"{VEH}/sim")
    seen: dict[str, list] = {"alerts": [], "states": [], "ui": [], "interventions": []}

    class Recorder(Node):
        def on_configure(self) -> None:
            self.create_subscription(carma_msgs.SystemAlert, f"{VEH}/system_alert", seen["alerts"].append)
            self.create_subscription(carma_msgs.GuidanceState, f"{VEH}/guidance/state", seen["states"].append)
            self.create_subscription(carma_msgs.UiInstruction, f"{VEH}/ui/instructions", seen["ui"].append)
            self.create_subscription(carma_msgs.SafetyIntervention, f"{VEH}/guidance/safety_intervention",
                                     seen["interventions"].append)
            self.engage = self.create_client(carma_msgs.SetGuidanceEngaged, f"{VEH}/guidance/engage")
            self.obstacles = self.create_publisher(carma_msgs.RoadwayObstacleList,
                                                   f"{VEH}/environment/roadway_obstacles")
            self.caps = self.create_publisher(carma_msgs.SystemCapability, f"{VEH}/interface_manager/capabilities")
            self.alert_pub = self.create_publisher(carma_msgs.SystemAlert, f"{VEH}/system_alert")
            self.obstacle_at_m: float | None = None
            self.obstacle_speed_mps = 0.0
            self.create_timer(0.1, self._publish_obstacle)

        def _publish_obstacle(self) -> None:
            obstacles = []
            if self.obstacle_at_m is not None:
                self.obstacle_at_m += self.obstacle_speed_mps * 0.1
                gap = self.obstacle_at_m - vehicle.x
                obstacles.append(carma_msgs.RoadwayObstacle(
                    id=7, downtrack_m=self.obstacle_at_m + 2.4, crosstrack_m=0.0, lane_index=0, length_m=4.8,
                    width_m=1.8, speed_mps=self.obstacle_speed_mps, gap_m=gap))
            self.obstacles.publish(carma_msgs.RoadwayObstacleList(header=msgs.header(self.now()), host_valid=True,
                                                                  host_downtrack_m=vehicle.x, obstacles=obstacles))

        def capabilities(self, **missing: bool) -> None:
            fields = {k: True for k in ("position", "forward_sensing", "lon_control", "lat_control", "v2x",
                                        "cellular")}
            fields.update(missing)
            reasons = [f"{k}: test says no" for k, ok in fields.items() if not ok]
            self.caps.publish(carma_msgs.SystemCapability(header=msgs.header(self.now()), reasons=reasons, **fields))

    recorder = ctx.add_node(Recorder, "recorder", namespace=f"{VEH}/test")

    def start(params=None, vehicle_characteristics=None):
        merged = dict(BASE_PARAMS)
        merged.update(params or {})
        return ctx.add_node(GuidanceNode, "guidance", namespace=f"{VEH}/guidance", params=merged,
                            routes={"test": fakes.FlatRoute(2000.0, 20.0)}, vehicle=vehicle_characteristics)

    yield ctx, vehicle, recorder, start, seen
    ctx.shutdown()


def engage(ctx, recorder, on: bool = True):
    ctx.spin_for(0.2)
    return recorder.engage.call(carma_msgs.SetGuidanceEngaged.Request(engage=on))


def test_commands_carry_separate_limits_from_the_vehicle(rig) -> None:
    ctx, vehicle, recorder, start, _ = rig
    guidance = start(vehicle_characteristics=VehicleCharacteristics(max_accel_mps2=2.0, comfort_decel_mps2=2.5))
    assert engage(ctx, recorder).success
    ctx.spin_for(3.0)
    cmd = vehicle.last_cmd
    assert (cmd.max_accel_mps2, cmd.max_decel_mps2) == pytest.approx((0.8 * 2.0, 0.8 * 2.5))
    assert not cmd.safety_override
    assert guidance.executor.acc.params.max_decel_mps2 == 2.5  # ACC: the comfort deceleration


def test_a_limit_above_the_vehicle_is_refused_naming_key_and_vehicle_value(rig) -> None:
    *_, start, _ = rig
    with pytest.raises(ConfigError, match=r"max_decel_mps2.*9 m/s\^2 exceeds the vehicle's comfort_decel_mps2 3"):
        start({"max_decel_mps2": 9.0})


def test_stationary_obstacle_brakes_alerts_requests_takeover_then_disengages(rig) -> None:
    ctx, vehicle, recorder, start, seen = rig
    guidance = start()
    assert engage(ctx, recorder).success
    ctx.spin_for(15.0)
    assert vehicle.v == pytest.approx(20.0, abs=0.5)
    recorder.obstacle_at_m = vehicle.x + 45.0  # stopped car, too close for comfort braking
    ctx.spin_for(8.0)
    assert vehicle.v < 0.15 and recorder.obstacle_at_m - vehicle.x > 2.0
    levels = [m.level for m in seen["interventions"]]
    assert max(levels) >= InterventionLevel.BRAKE
    assert any(a.type == carma_msgs.SystemAlert.WARNING and "forward-collision" in a.description
               for a in seen["alerts"])
    assert not [a for a in seen["alerts"] if a.type == carma_msgs.SystemAlert.FATAL]
    takeover = [u for u in seen["ui"] if u.action == carma_msgs.UiInstruction.ACTION_TAKE_CONTROL]
    assert takeover and takeover[0].type == carma_msgs.UiInstruction.ACK_REQUIRED
    state = seen["states"][-1]
    assert state.safety_interventions >= 1 and state.takeover_requested
    if max(levels) >= InterventionLevel.EMERGENCY_STOP:
        assert guidance.state_machine.state is GuidanceState.DRIVERS_READY
        assert "emergency stop" in guidance.message


def test_moderate_braking_above_comfort_does_not_ask_for_a_take_over(rig) -> None:
    """BRAKE at a need under takeover_decel_fraction x max_decel (0.5 x 8 = 4 m/s^2): the guard
    brakes harder than comfort on its own; the operator is only warned (alert), not asked."""
    ctx, vehicle, recorder, start, seen = rig
    guidance = start()
    assert engage(ctx, recorder).success
    ctx.spin_for(15.0)
    # 20 m/s toward a stopped car: v^2 / 2 / (gap - v * rho - s0) = 3.5 m/s^2 with rho 0.8 s
    recorder.obstacle_at_m = vehicle.x + 20.0 ** 2 / 7.0 + 20.0 * 0.8 + 2.0
    ctx.spin_for(16.0)
    assert vehicle.v < 0.15 and recorder.obstacle_at_m - vehicle.x > 1.0
    decisions = [m for m in seen["interventions"] if m.level >= InterventionLevel.BRAKE]
    assert decisions and max(m.level for m in decisions) == InterventionLevel.BRAKE
    assert not [u for u in seen["ui"] if u.action == carma_msgs.UiInstruction.ACTION_TAKE_CONTROL]
    assert not guidance.takeover_requested


def test_the_guard_acts_when_the_executor_has_no_command(rig) -> None:
    ctx, vehicle, recorder, start, _ = rig
    guidance = start()
    assert engage(ctx, recorder).success
    ctx.spin_for(10.0)
    recorder.obstacle_at_m = vehicle.x + 30.0
    ctx.spin_for(0.3)
    decision = guidance.safety.guarded(guidance.now(), ExecutorOutput(None, None), guidance.vehicle,
                                      guidance.host.objects)
    assert decision.command is not None and decision.command.speed_mps < vehicle.v
    assert decision.level >= InterventionLevel.BRAKE


def test_contact_disengages_and_blocks_engagement(rig) -> None:
    ctx, vehicle, recorder, start, seen = rig
    guidance = start()
    assert engage(ctx, recorder).success
    ctx.spin_for(5.0)
    recorder.obstacle_at_m = vehicle.x - 0.2  # overlapping: contact
    ctx.spin_for(0.5)
    assert guidance.state_machine.state is GuidanceState.DRIVERS_READY
    assert "collision" in guidance.message
    response = engage(ctx, recorder)
    assert not response.success and "collision" in response.message
    assert "collision" in seen["states"][-1].engage_blocker
    assert seen["interventions"][-1].level == InterventionLevel.COLLISION or any(
        m.level == InterventionLevel.COLLISION for m in seen["interventions"])


def test_no_capability_report_blocks_engagement_unless_drivers_ready_at_start(rig) -> None:
    ctx, vehicle, recorder, start, seen = rig
    guidance = start({"drivers_ready_at_start": False})
    recorder.alert_pub.publish(carma_msgs.SystemAlert(type=carma_msgs.SystemAlert.DRIVERS_READY, source="/veh1/im"))
    ctx.spin_for(0.3)
    assert guidance.state_machine.state is GuidanceState.DRIVERS_READY
    response = engage(ctx, recorder)
    assert not response.success and "no capability report" in response.message
    assert "no capability report" in seen["states"][-1].engage_blocker
    recorder.capabilities()
    ctx.spin_for(0.2)
    assert engage(ctx, recorder).success


def test_without_forward_sensing_guidance_does_not_engage(rig) -> None:
    ctx, vehicle, recorder, start, seen = rig
    guidance = start()
    recorder.capabilities(forward_sensing=False)
    response = engage(ctx, recorder)
    assert not response.success and "forward_sensing" in response.message
    assert "forward_sensing" in seen["states"][-1].engage_blocker
    assert guidance.vehicle.forward_sensing_ok is False


def test_losing_forward_sensing_slows_requests_takeover_disengages_and_recovers(rig) -> None:
    ctx, vehicle, recorder, start, seen = rig
    guidance = start({"capability_fault_disengage_s": 3.0})
    recorder.capabilities()
    assert engage(ctx, recorder).success
    ctx.spin_for(15.0)
    speed = vehicle.v
    recorder.capabilities(forward_sensing=False)
    ctx.spin_for(2.0)
    assert guidance.state_machine.state is GuidanceState.ENGAGED and vehicle.v < speed - 2.0
    assert any(u.action == carma_msgs.UiInstruction.ACTION_TAKE_CONTROL for u in seen["ui"])
    ctx.spin_for(1.5)
    assert guidance.state_machine.state is GuidanceState.DRIVERS_READY  # not SHUTDOWN: it is transient
    assert "forward_sensing" in guidance.message
    assert not engage(ctx, recorder).success
    recorder.capabilities()
    ctx.spin_for(0.2)
    assert engage(ctx, recorder).success
    ctx.spin_for(0.5)
    assert guidance.state_machine.state is GuidanceState.ENGAGED


def test_losing_lateral_control_requests_takeover_once_and_tells_plugins(rig) -> None:
    ctx, vehicle, recorder, start, seen = rig
    guidance = start()
    recorder.capabilities()
    assert engage(ctx, recorder).success
    ctx.spin_for(3.0)
    for _ in range(3):
        recorder.capabilities(lat_control=False)
        ctx.spin_for(1.0)
    takeovers = [u for u in seen["ui"] if u.action == carma_msgs.UiInstruction.ACTION_TAKE_CONTROL]
    assert len(takeovers) == 1 and "Lateral control" in takeovers[0].msg
    assert guidance.vehicle.lateral_control_ok is False
    assert guidance.state_machine.state is GuidanceState.ENGAGED  # keeps the lane, still driving


def test_state_reports_planning_failures_and_unavailable_plugins(rig) -> None:
    ctx, vehicle, recorder, start, seen = rig
    guidance = start()
    ctx.spin_for(1.0)
    state = seen["states"][-1]
    assert state.planning_failures == 0 and state.safety_interventions == 0 and not state.takeover_requested
    assert state.unavailable_plugins == [] and math.isfinite(state.horizon_m)
    guidance.plugin_manager._handles["KeepLane"].plugin.set_available(False)  # nothing to do: not listed
    guidance.publish_state()
    ctx.spin_for(0.01)
    assert seen["states"][-1].unavailable_plugins == []
    guidance.plugin_manager._handles["KeepLane"].plugin.set_available(False, "no lane to keep")
    guidance.publish_state()
    ctx.spin_for(0.01)
    assert seen["states"][-1].unavailable_plugins == ["KeepLane: no lane to keep"]


def test_without_lateral_control_a_lane_change_command_becomes_keep_lane(rig) -> None:
    from carma.guidance.maneuvers import LateralAction, LateralCommand

    ctx, vehicle, recorder, start, seen = rig
    guidance = start()
    recorder.capabilities(lat_control=False)
    assert engage(ctx, recorder).success
    ctx.spin_for(2.0)
    real_step = guidance.executor.step

    def changing_lanes(inputs):
        out = real_step(inputs)
        return ExecutorOutput(out.longitudinal, LateralCommand(LateralAction.CHANGE_LANE_LEFT, 1, 500.0))

    guidance.executor.step = changing_lanes
    vehicle.lateral.clear()
    ctx.spin_for(1.0)
    assert vehicle.lateral and set(vehicle.lateral) == {carma_msgs.LateralControl.KEEP_LANE}


def test_a_take_over_request_is_acknowledged_once_through_its_service(rig) -> None:
    """An ACK_REQUIRED instruction carries an id and the service that answers it; the operator's
    answer is accepted once, a repeated or unknown id is refused with the reason."""
    ctx, vehicle, recorder, start, seen = rig
    guidance = start()
    assert engage(ctx, recorder).success
    ctx.spin_for(15.0)
    recorder.obstacle_at_m = vehicle.x + 45.0  # stopped car, too close for comfort braking
    ctx.spin_for(8.0)
    takeover = [u for u in seen["ui"] if u.action == carma_msgs.UiInstruction.ACTION_TAKE_CONTROL]
    assert takeover and takeover[0].id > 0
    assert takeover[0].response_service == f"{VEH}/guidance/acknowledge_instruction"
    ack = recorder.create_client(carma_msgs.AcknowledgeInstruction, takeover[0].response_service)
    first = ack.call(carma_msgs.AcknowledgeInstruction.Request(id=takeover[0].id, accepted=True))
    assert first.success and "acknowledged" in first.message
    again = ack.call(carma_msgs.AcknowledgeInstruction.Request(id=takeover[0].id, accepted=True))
    assert not again.success and "awaits" in again.message
    assert guidance.instructions.acknowledged == 1 and guidance.instructions.response_times_s[0] > 0.0
    assert all(u.id == 0 and u.response_service == "" for u in seen["ui"]
               if u.type != carma_msgs.UiInstruction.ACK_REQUIRED)
