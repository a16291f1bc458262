"""Longitudinal controller and exterior lights over CAN, frames defined in a DBC.

:class:`CanControllerDriver` (registry ``hw_controller_can``, capability ``lon_controller``)
offers the API of ``sim_controller`` -- ``carma_msgs/SpeedAccel`` on ``controller/cmd``,
``controller/enable_robotic`` (SetEnableRobotic), ``carma_msgs/RobotStatus`` on
``controller/robot_status`` -- and drives a low-level controller (or an OEM ACC interface)
through one command message sent at its DBC cycle time: commanded speed, the separate
acceleration and deceleration limits, and an enable flag (plus an optional rolling
counter).  Arming, the driver-override latch and the limits are
:class:`~carma.drivers.sim.controller.LongitudinalControlLogic`, the same policy as the
simulated controller, with the vehicle's limits (the platform passes them in ``control``).

Watchdog: the command frame keeps going out (a heartbeat the controller checks), but its
enable flag is set only while guidance commands: ``control.command_timeout_s`` after the
last SpeedAccel the flag drops and the pedals are released to the controller's own
fallback; it comes back with the next command.  Stopping the driver sends one last frame
with Enable 0.  Robot status (enabled, active, override,
fault, measured speed) is read from the controller's status message: ``robot_enabled`` is
the controller's readiness (arming is refused while it reports 0), ``robot_active`` whether
it applies the commands; an override latches robotic control off until re-enabled, a
reported fault is FAULT.

:class:`CanLightsDriver` (registry ``hw_lights_can``, capability ``lightbar``) drives the
ancillary devices the seed names -- the CACC light bar and the exterior (hazard) lights --
from guidance state: ``modes`` maps each condition (``inactive``, ``available``, ``engaged``,
``platoon_leader``, ``platoon_follower``, ``takeover``) to the signal values of the lights
command message; a condition without an entry falls back to the next more general one
(platoon_* and takeover -> engaged -> available -> inactive).  (Not ``off``: YAML reads an
unquoted ``off`` as false.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from carma.drivers.errors import DeviceError, DriverConfigError
from carma.drivers.hardware.can_bus import CanDeviceDriver, CanDeviceParams
from carma.drivers.hardware.common import DbcSignalMap, SignalRef
from carma.drivers.sim.controller import ControllerConfig, ControlMode, LongitudinalControlLogic
from carma.msgs import carma_msgs, header, std_msgs

__all__ = ["ControllerCommandSignals", "ControllerStatusSignals", "CanControllerParams", "CanControllerDriver",
           "LIGHT_CONDITIONS", "CanLightsParams", "CanLightsDriver", "bus_value"]


def bus_value(ref: SignalRef, value: float) -> float:
    """The DBC physical value that :meth:`SignalRef.value` reads back as ``value``."""
    return (value - ref.offset) / ref.scale


def _frame_values(message: Any, values: dict[str, float]) -> dict[str, float]:
    """Every signal of ``message``: the given values, the others at 0 clipped to their range."""
    out: dict[str, float] = {}
    for signal in message.signals:
        if signal.name in values:
            value = values[signal.name]
        else:
            value = 0.0
        lo, hi = signal.minimum, signal.maximum
        if lo is not None:
            value = max(value, lo)
        if hi is not None:
            value = min(value, hi)
        out[signal.name] = value
    return out


class _RollingCounter:
    def __init__(self, bits: int) -> None:
        self.modulo = 1 << bits
        self.value = 0

    def next(self) -> int:
        self.value = (self.value + 1) % self.modulo
        return self.value


# ------------------------------------------------------------------ controller

@dataclass
class ControllerCommandSignals:
    """The command message's signals (all in one DBC message); SI through scale/offset."""

    speed_mps: SignalRef
    enable: SignalRef
    max_accel_mps2: SignalRef | None = None
    max_decel_mps2: SignalRef | None = None
    counter: SignalRef | None = None


@dataclass
class ControllerStatusSignals:
    """The controller's status message(s); each optional, at least one must be mapped."""

    robot_enabled: SignalRef | None = None
    robot_active: SignalRef | None = None
    driver_override: SignalRef | None = None
    fault: SignalRef | None = None
    speed_mps: SignalRef | None = None


@dataclass
class CanControllerParams(CanDeviceParams):
    control: ControllerConfig = field(default_factory=ControllerConfig)
    command: ControllerCommandSignals | None = None
    status: ControllerStatusSignals | None = None
    robot_status_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "max": 100.0, "unit": "Hz"})
    cmd_topic: str = "controller/cmd"
    enable_service: str = "controller/enable_robotic"
    robot_status_topic: str = "controller/robot_status"


class CanControllerDriver(CanDeviceDriver):
    """Longitudinal controller on CAN (capability ``lon_controller``) with a command watchdog."""

    Params = CanControllerParams
    capabilities = ("lon_controller",)

    @property
    def logic(self) -> LongitudinalControlLogic:
        return self._logic

    def configure_signals(self, db: Any) -> list[tuple[Any, bool]]:
        p = self.params
        owner = f"driver {self.name}"
        if p.command is None:
            raise DriverConfigError(f"{owner}: key 'command': the command message's signals are required")
        if p.status is None:
            raise DriverConfigError(f"{owner}: key 'status': the controller's status signals are required")
        command = DbcSignalMap(db, {k: getattr(p.command, k) for k in ControllerCommandSignals.__dataclass_fields__},
                               owner, "command")
        if len(command.messages) != 1:
            raise DriverConfigError(f"{owner}: key 'command': every command signal must be in one message, got "
                                    f"{', '.join(sorted(command.messages))}")
        self._command_refs = command.refs
        (self._command_message,) = command.messages.values()
        status = DbcSignalMap(db, {k: getattr(p.status, k) for k in ControllerStatusSignals.__dataclass_fields__},
                              owner, "status")
        if not status.refs:
            raise DriverConfigError(f"{owner}: key 'status': map at least one signal (robot_enabled, ...)")
        self._status_by_message = status.by_message()
        counter = self._command_refs.get("counter")
        self._counter = None if counter is None else _RollingCounter(
            self._command_message.get_signal_by_name(counter.signal).length)
        cycle_ms = self._command_message.cycle_time
        self._command_period_s = cycle_ms / 1000.0 if cycle_ms else 0.02
        return [(m, True) for m in status.messages.values()]

    def setup_device(self) -> None:
        super().setup_device()
        p = self.params
        self._logic = LongitudinalControlLogic(p.control)
        self._accel_limit = p.control.default_accel_mps2
        self._decel_limit = p.control.default_decel_mps2
        self._bus_enabled: bool | None = None
        self._bus_active: bool | None = None
        self._was_enabled_on_bus = False
        self._controller_fault = False
        self.commands_sent = 0
        self._robot_status_pub = self.create_api_publisher(carma_msgs.RobotStatus, p.robot_status_topic)
        self.create_api_subscription(carma_msgs.SpeedAccel, p.cmd_topic, self._on_command)
        self.create_api_service(carma_msgs.SetEnableRobotic, p.enable_service, self._on_enable)
        send = self._guarded(lambda _m: self._send_command(), f"CAN {self._command_message.name}")
        self.create_timer(self._command_period_s, lambda: send(None))
        self.create_timer(1.0 / p.robot_status_rate_hz, self._publish_robot_status)

    # ----------------------------------------------------------------- inputs
    def _on_command(self, msg: Any) -> None:
        now = self.now()
        try:
            self._logic.on_command(float(msg.speed_mps), float(msg.max_accel_mps2), now, float(msg.max_decel_mps2))
        except DriverConfigError as exc:
            self.log.warn(f"rejected command: {exc}")
            return
        c = self.params.control  # the two limits go to the bus separately, clamped as the logic clamps
        self._accel_limit = min(c.default_accel_mps2 if msg.max_accel_mps2 == 0.0 else float(msg.max_accel_mps2),
                                c.max_accel_mps2)
        self._decel_limit = min(c.default_decel_mps2 if msg.max_decel_mps2 == 0.0 else float(msg.max_decel_mps2),
                                c.max_decel_mps2)

    def _on_enable(self, request: Any) -> Any:
        if request.enable and self._bus_enabled is False:
            success, message = False, "the controller reports it is not ready (robot_enabled 0 on the bus)"
        else:
            success, message = self._logic.request_enable(bool(request.enable), self.now())
        (self.log.info if success else self.log.warn)(message)
        try:
            self._send_command()
        except DeviceError as exc:
            self.log.error(str(exc))
        self._publish_robot_status()
        return carma_msgs.SetEnableRobotic.Response(success=success, message=message)

    def on_frame(self, message: Any, decoded: dict[str, Any], now: float) -> None:
        refs = dict(self._status_by_message.get(message.name, ()))
        if "robot_enabled" in refs:
            self._bus_enabled = refs["robot_enabled"].flag(decoded)
        if "robot_active" in refs:
            self._bus_active = refs["robot_active"].flag(decoded)
        if "fault" in refs:
            fault = refs["fault"].flag(decoded)
            if fault != self._controller_fault:
                self._controller_fault = fault
                if fault:
                    self.report_fault("the controller reports a fault", source="controller")
                else:
                    self.clear_fault(source="controller")
        override = refs["driver_override"].flag(decoded) if "driver_override" in refs else None
        speed = refs["speed_mps"].value(decoded) if "speed_mps" in refs else None
        if override is not None or speed is not None:
            was = self._logic.override_present
            newly = self._logic.on_feedback(bool(override) if override is not None else was, now, speed)
            if newly:
                self.log.warn("driver override: robotic control disabled until re-enabled")
                self._send_command()
                self._publish_robot_status()

    # ------------------------------------------------------------- stopping
    def on_deactivate(self) -> None:
        self._release("driver stopped")
        super().on_deactivate()

    def teardown_device(self) -> None:
        self._release("driver shut down")
        super().teardown_device()

    def _release(self, why: str) -> None:
        """Disarm and send one last frame with Enable 0, so the pedals are released now rather
        than when the controller's own heartbeat check notices that the frames stopped."""
        logic = getattr(self, "_logic", None)
        if logic is None or self.bus is None:
            return
        if logic.enabled:
            self.log.warn(f"{why}: robotic control released")
        logic.request_enable(False, self.now())
        try:
            self._send_command()
        except Exception as exc:  # noqa: BLE001 - stopping must not raise
            self.log.error(f"{why}: the releasing frame could not be sent: {exc}")

    # ---------------------------------------------------------------- outputs
    def _send_command(self) -> None:
        now = self.now()
        out = self._logic.output(now)
        enable = out.mode is not ControlMode.DISABLED and not out.timed_out
        if self._was_enabled_on_bus and not enable and out.timed_out:
            self.log.warn(f"no command for {self.params.control.command_timeout_s:g} s: enable dropped")
        self._was_enabled_on_bus = enable
        r = self._command_refs
        enable_ref = r["enable"]
        values = {
            r["speed_mps"].signal: bus_value(r["speed_mps"], out.speed_mps if enable else 0.0),
            enable_ref.signal: (enable_ref.true_values[0] if enable_ref.true_values else 1.0) if enable else 0.0,
        }
        if "max_accel_mps2" in r:
            values[r["max_accel_mps2"].signal] = bus_value(r["max_accel_mps2"], self._accel_limit)
        if "max_decel_mps2" in r:
            values[r["max_decel_mps2"].signal] = bus_value(r["max_decel_mps2"], self._decel_limit)
        if self._counter is not None:
            values[r["counter"].signal] = self._counter.next()
        if self.send_frame(self._command_message, _frame_values(self._command_message, values)):
            self.commands_sent += 1  # only what reached the bus

    def _publish_robot_status(self) -> None:
        out = self._logic.output(self.now())
        active = out.robot_active and self._bus_active is not False
        self._robot_status_pub.publish(carma_msgs.RobotStatus(
            header=header(self.now()), robot_enabled=self._logic.enabled and self._bus_enabled is not False,
            robot_active=active, driver_override=self._logic.override_present,
        ))


# ---------------------------------------------------------------------- lights

#: Guidance conditions the lights show, most specific first.
LIGHT_CONDITIONS = ("takeover", "platoon_leader", "platoon_follower", "engaged", "available", "inactive")
_FALLBACK = {"takeover": "engaged", "platoon_leader": "engaged", "platoon_follower": "engaged",
             "engaged": "available", "available": "inactive"}


@dataclass
class CanLightsParams(CanDeviceParams):
    command_message: str = field(default="", metadata={"help": "the DBC message that sets the lights"})
    modes: dict[str, dict[str, float]] = field(default_factory=dict, metadata={
        "help": "condition (inactive, available, engaged, platoon_leader, platoon_follower, takeover) -> "
                "signal values of command_message; 'inactive' is required"})
    counter_signal: str = ""
    status: SignalRef | None = field(default=None, metadata={
        "help": "a signal of the light bar's status message (a health stream); none: no feedback"})
    fault: SignalRef | None = None
    platooning_timeout_s: float = field(default=1.0, metadata={"min": 0.05, "unit": "s"})
    guidance_state_topic: str = field(default="", metadata={"help": "default: /<vehicle>/guidance/state"})
    platooning_info_topic: str = field(default="", metadata={
        "help": "default: /<vehicle>/guidance/platooning/info"})


class CanLightsDriver(CanDeviceDriver):
    """CACC light bar and exterior lights on CAN (capability ``lightbar``)."""

    Params = CanLightsParams
    capabilities = ("lightbar",)

    def configure_signals(self, db: Any) -> list[tuple[Any, bool]]:
        p = self.params
        owner = f"driver {self.name}"
        try:
            self._command_message = db.get_message_by_name(p.command_message)
        except KeyError:
            raise DriverConfigError(f"{owner}: key 'command_message': no message {p.command_message!r} "
                                    f"in the DBC") from None
        names = {s.name for s in self._command_message.signals}
        if "inactive" not in p.modes:
            raise DriverConfigError(f"{owner}: key 'modes.inactive': required (what the lights show when "
                                    f"guidance is not active)")
        for condition, values in p.modes.items():
            if condition not in LIGHT_CONDITIONS:
                raise DriverConfigError(f"{owner}: key 'modes.{condition}': unknown condition "
                                        f"(known: {', '.join(LIGHT_CONDITIONS)})")
            for signal in values:
                if signal not in names:
                    raise DriverConfigError(f"{owner}: key 'modes.{condition}.{signal}': {p.command_message} has "
                                            f"no such signal (signals: {', '.join(sorted(names))})")
        if p.counter_signal and p.counter_signal not in names:
            raise DriverConfigError(f"{owner}: key 'counter_signal': {p.command_message} has no signal "
                                    f"{p.counter_signal!r}")
        self._counter = (_RollingCounter(self._command_message.get_signal_by_name(p.counter_signal).length)
                         if p.counter_signal else None)
        status = DbcSignalMap(db, {"status": p.status, "fault": p.fault}, owner, "")
        if p.fault is not None and p.status is None:
            raise DriverConfigError(f"{owner}: key 'status': needed with 'fault' (the message it arrives in)")
        self._status_refs = status.refs
        cycle_ms = self._command_message.cycle_time
        self._period_s = cycle_ms / 1000.0 if cycle_ms else 0.1
        return [(m, True) for m in status.messages.values()]

    def setup_device(self) -> None:
        super().setup_device()
        p = self.params
        self._guidance: Any = None
        self._platoon: Any = None
        self._platoon_s = -math.inf
        self.condition = "inactive"
        self.create_subscription(carma_msgs.GuidanceState, p.guidance_state_topic or
                                 f"/{self.vehicle_id}/guidance/state", self._on_guidance)
        self.create_subscription(carma_msgs.PlatooningInfo, p.platooning_info_topic or
                                 f"/{self.vehicle_id}/guidance/platooning/info", self._on_platoon)
        self._lights_fault = False
        # the lights' API: the condition they are told to show (off, engaged, platoon_follower, ...)
        self._mode_pub = self.create_api_publisher(std_msgs.String, f"{self.name}/mode")
        send = self._guarded(lambda _m: self._send(), f"CAN {self._command_message.name}")
        self.create_timer(self._period_s, lambda: send(None))

    def _on_guidance(self, msg: Any) -> None:
        self._guidance = msg

    def _on_platoon(self, msg: Any) -> None:
        self._platoon = msg
        self._platoon_s = self.now()

    def current_condition(self, now: float) -> str:
        g = self._guidance
        if g is None:
            return "inactive"
        if g.takeover_requested:
            return "takeover"
        if g.state == carma_msgs.GuidanceState.ENGAGED:
            pl = self._platoon
            if pl is not None and now - self._platoon_s <= self.params.platooning_timeout_s and pl.size > 1:
                if pl.state == carma_msgs.PlatooningInfo.FOLLOWER:
                    return "platoon_follower"
                if pl.state in (carma_msgs.PlatooningInfo.LEADER, carma_msgs.PlatooningInfo.LEADER_WAITING):
                    return "platoon_leader"
            return "engaged"
        if g.state in (carma_msgs.GuidanceState.ACTIVE, carma_msgs.GuidanceState.DRIVERS_READY):
            return "available"
        return "inactive"

    def _mode_values(self, condition: str) -> dict[str, float]:
        while condition not in self.params.modes:
            condition = _FALLBACK[condition]
        return dict(self.params.modes[condition])

    def _send(self) -> None:
        now = self.now()
        condition = self.current_condition(now)
        if condition != self.condition:
            self.log.info(f"lights: {self.condition} -> {condition}")
            self.condition = condition
            self._mode_pub.publish(std_msgs.String(data=condition))
        values = self._mode_values(condition)
        if self._counter is not None:
            values[self.params.counter_signal] = self._counter.next()
        self.send_frame(self._command_message, _frame_values(self._command_message, values))

    def on_frame(self, message: Any, decoded: dict[str, Any], now: float) -> None:
        fault = self._status_refs.get("fault")
        if fault is not None and fault.message == message.name and fault.flag(decoded) != self._lights_fault:
            self._lights_fault = not self._lights_fault
            self.report_degraded("the light bar reports a fault" if self._lights_fault else None, source="lights")
