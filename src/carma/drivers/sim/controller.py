"""Simulated longitudinal controller driver (the TORC low-level controller's role).

* Commands: ``carma_msgs/SpeedAccel`` on ``/<vehicle>/drivers/controller/cmd``.
* Arming: service ``/<vehicle>/drivers/controller/enable_robotic`` (SetEnableRobotic).
* Report: ``carma_msgs/RobotStatus`` on ``/<vehicle>/drivers/controller/robot_status``.
* Device: ``carma_msgs/SimActuatorCommand`` on ``/<vehicle>/sim/actuator_cmd``, and the
  truth topic for feedback (driver override, speed).

Safety behaviour (:class:`LongitudinalControlLogic`):

* disabled: the actuators are released (``MODE_DISABLED``); the human drives;
* enabled, no command yet: still released (the operator armed it, guidance has not
  started commanding);
* enabled and commanded: ``MODE_SPEED`` toward the commanded speed; speeding up with
  the command's acceleration limit, slowing down with its deceleration limit, each
  clamped to the driver's own (the vehicle's) limit (``max_accel_mps2``,
  ``max_decel_mps2``; the platform sets them from the vehicle characteristics);
* command timeout (no command for ``command_timeout_s``, 0.5 s): decelerate at
  ``timeout_decel_mps2`` to a stop and hold there, reporting ``robot_active`` false,
  until commands resume;
* driver override (brake touched, from truth): robotic control is disabled and stays
  disabled until re-enabled through the service; re-enabling is refused while the
  override is still present.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

from carma.drivers.errors import DriverConfigError
from carma.drivers.health import StreamSpec
from carma.drivers.sim.base import SimDriver, SimDriverParams
from carma.msgs import carma_msgs, header

__all__ = ["ControllerConfig", "ControlMode", "ActuatorOutput", "LongitudinalControlLogic",
           "SimControllerDriver", "SimControllerParams"]


@dataclass(frozen=True)
class ControllerConfig:
    command_timeout_s: float = field(default=0.5, metadata={"min": 0.01, "unit": "s"})
    timeout_decel_mps2: float = field(default=1.5, metadata={"min": 0.1, "unit": "m/s^2",
                                      "help": "deceleration used to stop after a command timeout"})
    default_accel_mps2: float = field(default=2.0, metadata={"min": 0.01, "unit": "m/s^2",
                                      "help": "limit when a command gives max_accel_mps2 = 0"})
    default_decel_mps2: float = field(default=2.0, metadata={"min": 0.01, "unit": "m/s^2",
                                      "help": "limit when a command gives max_decel_mps2 = 0"})
    max_accel_mps2: float = field(default=2.5, metadata={"min": 0.01, "unit": "m/s^2",
                                  "help": "no command may ask for more (the platform: the vehicle's max_accel_mps2)"})
    max_decel_mps2: float = field(default=8.0, metadata={"min": 0.01, "unit": "m/s^2",
                                  "help": "no command may brake harder (the platform: the vehicle's max_decel_mps2)"})
    max_speed_mps: float = field(default=40.0, metadata={"min": 0.0, "unit": "m/s"})

    def __post_init__(self) -> None:
        for name in ("command_timeout_s", "timeout_decel_mps2", "default_accel_mps2", "default_decel_mps2",
                     "max_accel_mps2", "max_decel_mps2", "max_speed_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise DriverConfigError(f"controller: {name} must be >= 0, got {value!r}")
        for default, limit in (("default_accel_mps2", "max_accel_mps2"), ("default_decel_mps2", "max_decel_mps2"),
                               ("timeout_decel_mps2", "max_decel_mps2")):
            if getattr(self, default) > getattr(self, limit):
                raise DriverConfigError(
                    f"controller: {default} {getattr(self, default)} exceeds {limit} {getattr(self, limit)}")


class ControlMode(enum.IntEnum):
    """Actuator modes (SimActuatorCommand.MODE_*)."""

    DISABLED = 0
    SPEED = 1
    ACCEL = 2


@dataclass(frozen=True, slots=True)
class ActuatorOutput:
    """What the controller sends to the actuators now."""

    mode: ControlMode
    speed_mps: float = 0.0
    accel_mps2: float = 0.0
    robot_active: bool = False
    timed_out: bool = False


class LongitudinalControlLogic:
    """Arming, override latch and command timeout (pure; time passed in)."""

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self.enabled = False
        self.override_latched = False
        self.override_present = False
        self._cmd_speed_mps = 0.0
        self._cmd_accel_mps2 = 0.0
        self._cmd_decel_mps2 = 0.0
        self._cmd_s: float | None = None
        self.speed_mps: float | None = None  # the vehicle's speed, from feedback

    def request_enable(self, enable: bool, now: float) -> tuple[bool, str]:
        """The operator arms (``True``) or disarms robotic control; returns (success, message)."""
        if not enable:
            self.enabled = False
            self._cmd_s = None
            return True, "robotic control disabled"
        if self.override_present:
            return False, "driver override is active: release the pedals before enabling"
        self.enabled = True
        self.override_latched = False
        self._cmd_s = None  # wait for a fresh command before touching the pedals
        return True, "robotic control enabled"

    def on_command(self, speed_mps: float, max_accel_mps2: float, now: float, max_decel_mps2: float = 0.0) -> None:
        """A SpeedAccel command arrived; raises DriverConfigError if it is not a valid command.
        Each limit is clamped to the driver's own; 0 means the driver's default."""
        if not (math.isfinite(speed_mps) and speed_mps >= 0.0):
            raise DriverConfigError(f"controller command: speed_mps must be finite and >= 0, got {speed_mps!r}")
        for name, value in (("max_accel_mps2", max_accel_mps2), ("max_decel_mps2", max_decel_mps2)):
            if not (math.isfinite(value) and value >= 0.0):
                raise DriverConfigError(f"controller command: {name} must be finite and >= 0, got {value!r}")
        c = self.config
        self._cmd_speed_mps = min(speed_mps, c.max_speed_mps)
        self._cmd_accel_mps2 = min(c.default_accel_mps2 if max_accel_mps2 == 0.0 else max_accel_mps2,
                                   c.max_accel_mps2)
        self._cmd_decel_mps2 = min(c.default_decel_mps2 if max_decel_mps2 == 0.0 else max_decel_mps2,
                                   c.max_decel_mps2)
        self._cmd_s = now

    def on_feedback(self, driver_override: bool, now: float, speed_mps: float | None = None) -> bool:
        """Truth feedback; returns True when this report newly disabled robotic control."""
        if speed_mps is not None and math.isfinite(speed_mps):
            self.speed_mps = max(float(speed_mps), 0.0)
        self.override_present = bool(driver_override)
        if self.override_present and self.enabled:
            self.enabled = False
            self.override_latched = True
            self._cmd_s = None
            return True
        return False

    def output(self, now: float) -> ActuatorOutput:
        """The actuator command at ``now``."""
        if not self.enabled or self._cmd_s is None:
            return ActuatorOutput(ControlMode.DISABLED)
        if now - self._cmd_s > self.config.command_timeout_s:
            return ActuatorOutput(ControlMode.SPEED, 0.0, self.config.timeout_decel_mps2,
                                  robot_active=False, timed_out=True)
        # one limit goes to the actuators: the acceleration limit when speeding up, the
        # deceleration limit when slowing down (no feedback yet: the tighter of the two)
        if self.speed_mps is None:
            limit = min(self._cmd_accel_mps2, self._cmd_decel_mps2)
        elif self._cmd_speed_mps > self.speed_mps:
            limit = self._cmd_accel_mps2
        else:
            limit = self._cmd_decel_mps2
        return ActuatorOutput(ControlMode.SPEED, self._cmd_speed_mps, limit, robot_active=True)


@dataclass
class SimControllerParams(SimDriverParams):
    control_rate_hz: float = field(default=20.0, metadata={"min": 1.0, "max": 200.0, "unit": "Hz"})
    status_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "max": 100.0, "unit": "Hz"})
    truth_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "unit": "Hz"})
    control: ControllerConfig = field(default_factory=ControllerConfig)
    cmd_topic: str = "controller/cmd"
    enable_service: str = "controller/enable_robotic"
    robot_status_topic: str = "controller/robot_status"


class SimControllerDriver(SimDriver):
    """Longitudinal controller driver (capability ``lon_controller``)."""

    Params = SimControllerParams
    capabilities = ("lon_controller",)
    default_device_name = "controller"

    def declared_streams(self) -> tuple[StreamSpec, ...]:
        return (StreamSpec("truth", self.params.truth_rate_hz),)

    @property
    def logic(self) -> LongitudinalControlLogic:
        return self._logic

    def setup_device(self) -> None:
        p = self.params
        self._logic = LongitudinalControlLogic(p.control)
        self._was_timed_out = False
        self._actuator_pub = self.create_publisher(carma_msgs.SimActuatorCommand, self.sim_topic("actuator_cmd"))
        self._robot_status_pub = self.create_api_publisher(carma_msgs.RobotStatus, p.robot_status_topic)
        self.create_api_subscription(carma_msgs.SpeedAccel, p.cmd_topic, self._on_command)
        self.create_api_service(carma_msgs.SetEnableRobotic, p.enable_service, self._on_enable)
        self.create_device_subscription(carma_msgs.SimVehicleTruth, self.sim_topic("truth"),
                                        self._on_truth, stream="truth")
        self.create_timer(1.0 / p.control_rate_hz, self._control)
        self.create_timer(1.0 / p.status_rate_hz, self._publish_robot_status)

    def post_device(self) -> str:
        return f"actuators on {self.sim_topic('actuator_cmd')}"

    # ----------------------------------------------------------------- inputs
    def _on_command(self, msg: Any) -> None:
        try:
            self._logic.on_command(float(msg.speed_mps), float(msg.max_accel_mps2), self.now(),
                                   float(msg.max_decel_mps2))
        except DriverConfigError as exc:
            self.log.warn(f"rejected command: {exc}")

    def _on_enable(self, request: Any) -> Any:
        success, message = self._logic.request_enable(bool(request.enable), self.now())
        (self.log.info if success else self.log.warn)(message)
        self._control()
        self._publish_robot_status()
        return carma_msgs.SetEnableRobotic.Response(success=success, message=message)

    def _on_truth(self, truth: Any) -> None:
        if self._logic.on_feedback(bool(truth.driver_override), self.now(), float(truth.speed_mps)):
            self.log.warn("driver override: robotic control disabled until re-enabled")
            self._control()
            self._publish_robot_status()

    # ---------------------------------------------------------------- outputs
    def _control(self) -> None:
        now = self.now()
        out = self._logic.output(now)
        if out.timed_out and not self._was_timed_out:
            self.log.warn(f"no command for {self.params.control.command_timeout_s:g} s: "
                          f"decelerating at {self.params.control.timeout_decel_mps2:g} m/s^2 to a stop")
        elif self._was_timed_out and not out.timed_out and out.robot_active:
            self.log.info("commands resumed")
        self._was_timed_out = out.timed_out
        if not self.device_delivers:
            return  # the actuator bus is silent (injected fault): nothing reaches the pedals
        self._actuator_pub.publish(carma_msgs.SimActuatorCommand(
            header=header(now), vehicle_id=self.vehicle_id, mode=int(out.mode),
            speed_mps=out.speed_mps, accel_mps2=out.accel_mps2,
        ))

    def _publish_robot_status(self) -> None:
        out = self._logic.output(self.now())
        self._robot_status_pub.publish(carma_msgs.RobotStatus(
            header=header(self.now()), robot_enabled=self._logic.enabled,
            robot_active=out.robot_active, driver_override=self._logic.override_present,
        ))
