"""Controller driver: enable/disable, driver override latch, command timeout, limits."""

from __future__ import annotations

import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.errors import DriverConfigError
from carma.drivers.sim.controller import ControlMode, ControllerConfig, LongitudinalControlLogic, SimControllerDriver
from carma.msgs import carma_msgs, header

CFG = ControllerConfig(command_timeout_s=0.5, timeout_decel_mps2=1.5, default_accel_mps2=2.0,
                       max_accel_mps2=3.0, max_speed_mps=35.0)


def armed(now: float = 0.0) -> LongitudinalControlLogic:
    logic = LongitudinalControlLogic(CFG)
    assert logic.request_enable(True, now) == (True, "robotic control enabled")
    return logic


def test_disabled_releases_the_actuators() -> None:
    logic = LongitudinalControlLogic(CFG)
    logic.on_command(20.0, 1.0, 0.0)
    assert logic.output(0.1).mode is ControlMode.DISABLED


def test_enabled_without_command_keeps_actuators_released() -> None:
    assert armed().output(1.0).mode is ControlMode.DISABLED


def test_enabled_and_commanded_tracks_the_command() -> None:
    logic = armed()
    logic.on_command(20.0, 1.0, 1.0)
    out = logic.output(1.2)
    assert (out.mode, out.speed_mps, out.accel_mps2, out.robot_active) == (ControlMode.SPEED, 20.0, 1.0, True)


@pytest.mark.parametrize("speed,accel,expected_speed,expected_accel", [
    (20.0, 0.0, 20.0, 2.0),   # 0 = driver default
    (20.0, 9.0, 20.0, 3.0),   # clamped to the maximum
    (50.0, 1.0, 35.0, 1.0),   # speed clamped
])
def test_command_limits(speed, accel, expected_speed, expected_accel) -> None:
    logic = armed()
    logic.on_feedback(False, 0.0, speed_mps=10.0)  # speeding up: the acceleration limit applies
    logic.on_command(speed, accel, 0.0)
    out = logic.output(0.0)
    assert (out.speed_mps, out.accel_mps2) == (expected_speed, expected_accel)


@pytest.mark.parametrize("decel,expected", [
    (0.0, 2.0),   # 0 = driver default
    (6.0, 6.0),   # its own limit, not the acceleration limit
    (12.0, 8.0),  # clamped to the maximum deceleration
])
def test_slowing_down_uses_the_deceleration_limit(decel, expected) -> None:
    logic = LongitudinalControlLogic(ControllerConfig(max_accel_mps2=3.0, max_decel_mps2=8.0))
    logic.request_enable(True, 0.0)
    logic.on_feedback(False, 0.0, speed_mps=25.0)
    logic.on_command(5.0, 1.0, 0.0, max_decel_mps2=decel)
    assert logic.output(0.0).accel_mps2 == expected
    logic.on_feedback(False, 0.1, speed_mps=4.0)  # now below the target: the acceleration limit
    assert logic.output(0.1).accel_mps2 == 1.0


def test_without_feedback_the_tighter_limit_applies() -> None:
    logic = LongitudinalControlLogic(ControllerConfig(max_accel_mps2=3.0, max_decel_mps2=8.0))
    logic.request_enable(True, 0.0)
    logic.on_command(5.0, 3.0, 0.0, max_decel_mps2=6.0)
    assert logic.output(0.0).accel_mps2 == 3.0


def test_a_negative_deceleration_limit_is_rejected() -> None:
    logic = armed()
    with pytest.raises(DriverConfigError, match="max_decel_mps2"):
        logic.on_command(5.0, 1.0, 0.0, max_decel_mps2=-1.0)


@pytest.mark.parametrize("speed,accel", [(-1.0, 1.0), (float("nan"), 1.0), (10.0, -2.0), (float("inf"), 0.0)])
def test_invalid_commands_are_rejected(speed, accel) -> None:
    logic = armed()
    with pytest.raises(DriverConfigError, match="controller command"):
        logic.on_command(speed, accel, 0.0)


def test_command_timeout_decelerates_to_a_stop() -> None:
    logic = armed()
    logic.on_command(25.0, 1.0, 1.0)
    assert logic.output(1.5).robot_active
    out = logic.output(1.51)
    assert (out.mode, out.speed_mps, out.accel_mps2, out.robot_active, out.timed_out) == \
        (ControlMode.SPEED, 0.0, 1.5, False, True)


def test_commands_resume_after_timeout() -> None:
    logic = armed()
    logic.on_command(25.0, 1.0, 1.0)
    assert logic.output(3.0).timed_out
    logic.on_command(22.0, 1.0, 3.0)
    out = logic.output(3.1)
    assert out.robot_active and out.speed_mps == 22.0


def test_driver_override_disables_and_latches() -> None:
    logic = armed()
    logic.on_command(25.0, 1.0, 0.0)
    assert logic.on_feedback(True, 0.1) is True
    assert logic.output(0.1).mode is ControlMode.DISABLED
    assert logic.on_feedback(False, 0.2) is False
    logic.on_command(25.0, 1.0, 0.3)
    assert logic.output(0.3).mode is ControlMode.DISABLED and logic.override_latched


def test_enable_refused_while_override_present() -> None:
    logic = armed()
    logic.on_feedback(True, 0.1)
    ok, message = logic.request_enable(True, 0.2)
    assert not ok and "driver override" in message and not logic.enabled


def test_reenable_after_override_released() -> None:
    logic = armed()
    logic.on_feedback(True, 0.1)
    logic.on_feedback(False, 0.2)
    assert logic.request_enable(True, 0.3)[0] and not logic.override_latched
    logic.on_command(10.0, 1.0, 0.4)
    assert logic.output(0.4).robot_active


def test_disable_request_releases() -> None:
    logic = armed()
    logic.on_command(25.0, 1.0, 0.0)
    assert logic.request_enable(False, 0.1) == (True, "robotic control disabled")
    assert logic.output(0.1).mode is ControlMode.DISABLED


def test_bad_config() -> None:
    with pytest.raises(DriverConfigError, match="default_accel_mps2"):
        ControllerConfig(default_accel_mps2=5.0, max_accel_mps2=3.0)


# ------------------------------------------------------------------ the node
class Vehicle(Node):
    def on_configure(self) -> None:
        self.override = False
        self.actuator: list = []
        self.robot: list = []
        self.truth = self.create_publisher(carma_msgs.SimVehicleTruth, "/veh1/sim/truth")
        self.cmd = self.create_publisher(carma_msgs.SpeedAccel, "/veh1/drivers/controller/cmd")
        self.enable = self.create_client(carma_msgs.SetEnableRobotic, "/veh1/drivers/controller/enable_robotic")
        self.create_subscription(carma_msgs.SimActuatorCommand, "/veh1/sim/actuator_cmd", self.actuator.append)
        self.create_subscription(carma_msgs.RobotStatus, "/veh1/drivers/controller/robot_status", self.robot.append)
        self.create_timer(0.1, self.tick)
        self.commanding = False

    def tick(self) -> None:
        now = self.now()
        self.truth.publish(carma_msgs.SimVehicleTruth(header=header(now), vehicle_id="veh1", speed_mps=20.0,
                                                      driver_override=self.override))
        if self.commanding:
            self.cmd.publish(carma_msgs.SpeedAccel(header=header(now), speed_mps=24.0, max_accel_mps2=1.0))


@pytest.fixture()
def rig():
    ctx = Context.simulated(seed=1)
    veh = ctx.add_node(Vehicle, "vehicle", "/test")
    drv = ctx.add_node(SimControllerDriver, "controller", "/veh1/drivers")
    ctx.spin_for(1.0)
    return ctx, veh, drv


def enable(veh, on: bool = True):
    return veh.enable.call(carma_msgs.SetEnableRobotic.Request(enable=on))


def test_node_enable_service_and_actuator_commands(rig) -> None:
    ctx, veh, _ = rig
    reply = enable(veh)
    assert reply.success
    veh.commanding = True
    ctx.spin_for(1.0)
    last = veh.actuator[-1]
    assert (last.mode, last.speed_mps, last.accel_mps2, last.vehicle_id) == (1, 24.0, 1.0, "veh1")
    status = veh.robot[-1]
    assert (status.robot_enabled, status.robot_active, status.driver_override) == (True, True, False)


def test_node_timeout_stops_the_vehicle(rig) -> None:
    ctx, veh, _ = rig
    enable(veh)
    veh.commanding = True
    ctx.spin_for(1.0)
    veh.commanding = False
    ctx.spin_for(0.7)
    last = veh.actuator[-1]
    assert (last.mode, last.speed_mps, last.accel_mps2) == (1, 0.0, 1.5)
    assert veh.robot[-1].robot_active is False and veh.robot[-1].robot_enabled is True


def test_node_override_disables_until_reenabled(rig) -> None:
    ctx, veh, _ = rig
    enable(veh)
    veh.commanding = True
    ctx.spin_for(1.0)
    veh.override = True
    ctx.spin_for(0.3)
    assert veh.actuator[-1].mode == 0 and veh.robot[-1].driver_override
    refused = enable(veh)
    assert not refused.success and "override" in refused.message
    veh.override = False
    ctx.spin_for(0.5)
    assert veh.actuator[-1].mode == 0  # latched: commands alone do not re-engage
    assert enable(veh).success
    ctx.spin_for(0.5)
    assert veh.actuator[-1].mode == 1


def test_node_disable_releases(rig) -> None:
    ctx, veh, _ = rig
    enable(veh)
    veh.commanding = True
    ctx.spin_for(1.0)
    assert enable(veh, False).success
    ctx.spin_for(0.3)
    assert veh.actuator[-1].mode == 0 and veh.robot[-1].robot_enabled is False
