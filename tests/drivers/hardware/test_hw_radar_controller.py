"""CAN radar, CAN controller (watchdog) and CAN lights drivers on a python-can virtual bus,
with the demo vehicle's DBC files and signal maps."""

from __future__ import annotations

import math
from typing import Any

import pytest

from carma.core import Context
from carma.core.node import Node
from carma.msgs import carma_msgs, header, std_msgs
from driver_contract import CONTRACT_CHECKS, DriverHarness
from hw_devices import DEMO_POWERTRAIN_DBC, DEMO_RADAR_DBC, CanDevice, demo_driver_params, fresh_channel, start_can_device

RADAR_CHANNEL = fresh_channel("radar_contract")
CTRL_CHANNEL = fresh_channel("ctrl_contract")
LIGHTS_CHANNEL = fresh_channel("lights_contract")
TRACK_MESSAGES = [f"RADAR_TRACK_{k:02d}" for k in range(1, 17)] + ["RADAR_STATUS"]


def radar_values(message: str, now: float) -> dict[str, Any]:
    if message == "RADAR_STATUS":
        return {"ScanIndex": int(now * 20) % 65536, "RadarFault": 0, "Blocked": 0}
    slot = int(message[-2:])
    if slot == 1:    # a lead car 35 m ahead, 2 deg to the right, closing at 1 m/s
        return {"TrackId": 7, "TrackStatus": 3, "TrackRange": 35.0, "TrackAngle": 2.0, "TrackRangeRate": -1.0,
                "TrackWidth": 1.75}
    if slot == 2:    # a coasted track: not reported
        return {"TrackId": 9, "TrackStatus": 4, "TrackRange": 60.0, "TrackAngle": -5.0, "TrackRangeRate": 0.0,
                "TrackWidth": 0.0}
    return {"TrackId": 0, "TrackStatus": 0, "TrackRange": 0.0, "TrackAngle": 0.0, "TrackRangeRate": 0.0,
            "TrackWidth": 0.0}


def start_radar(ctx: Context, vehicle: str, channel: str = RADAR_CHANNEL) -> CanDevice:
    return start_can_device(ctx, dbc=DEMO_RADAR_DBC, channel=channel, messages=TRACK_MESSAGES, values=radar_values,
                            name="radar_head")


class ControllerEcu:
    """The low-level controller: reports status at 20 Hz, follows the enable flag it receives."""

    def __init__(self) -> None:
        self.override = False
        self.fault = False
        self.device: CanDevice | None = None

    @property
    def enabled(self) -> bool:
        """The enable flag of the latest command frame."""
        commands = self.device.decoded("CONTROL_COMMAND")[-1:] if self.device is not None else []
        return bool(commands and commands[0]["Enable"])

    def values(self, message: str, now: float) -> dict[str, Any]:
        return {"RobotEnabled": int(not self.fault), "RobotActive": int(self.enabled), "OverrideActive":
                int(self.override), "ControllerFault": int(self.fault), "MeasuredSpeed": 10.0}


def start_controller_ecu(ctx: Context, vehicle: str, channel: str = CTRL_CHANNEL, ecu: ControllerEcu | None = None
                         ) -> CanDevice:
    ecu = ecu or ControllerEcu()
    device = start_can_device(ctx, dbc=DEMO_POWERTRAIN_DBC, channel=channel, messages=["CONTROL_STATUS"],
                              values=ecu.values, name="controller_ecu")
    device.ecu = ecu
    ecu.device = device
    return device


def start_lights(ctx: Context, vehicle: str, channel: str = LIGHTS_CHANNEL) -> CanDevice:
    return start_can_device(ctx, dbc=DEMO_POWERTRAIN_DBC, channel=channel, messages=["LIGHTS_STATUS"],
                            values=lambda m, now: {"LightBarModeShown": 0, "LightBarFault": 0}, name="light_bar")


HARNESSES = [
    DriverHarness("hw_radar_can", "hw_radar_can", "radar", frozenset({"sensor"}), start_radar,
                  demo_driver_params("radar", interface="virtual", channel=RADAR_CHANNEL)),
    DriverHarness("hw_controller_can", "hw_controller_can", "controller", frozenset({"lon_controller"}),
                  start_controller_ecu, demo_driver_params("controller", interface="virtual", channel=CTRL_CHANNEL)),
    DriverHarness("hw_lights_can", "hw_lights_can", "lights", frozenset({"lightbar"}), start_lights,
                  demo_driver_params("lights", interface="virtual", channel=LIGHTS_CHANNEL)),
]


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
@pytest.mark.parametrize("harness", HARNESSES, ids=lambda h: h.id)
def test_hw_can_device_contract(harness: DriverHarness, check) -> None:
    check(harness)


class _Sink(Node):
    def on_configure(self) -> None:
        self.got: list[Any] = []
        self.create_subscription(self.params["type"], self.params["topic"], self.got.append)


def _driver(ctx: Context, registry_name: str, node: str, params: dict[str, Any]) -> Any:
    from carma.drivers.registry import load_driver

    return ctx.add_node(load_driver(registry_name), node, "/veh1/drivers", {"post_timeout_s": 1.0, **params})


# ----------------------------------------------------------------------- radar

def test_radar_scan_mapped_to_sensor_frame_objects() -> None:
    channel = fresh_channel("radar")
    ctx = Context.simulated(seed=1)
    start_radar(ctx, "veh1", channel)
    radar = _driver(ctx, "hw_radar_can", "radar", demo_driver_params("radar", interface="virtual", channel=channel))
    sink = ctx.add_node(_Sink, "sink", "/test", {"type": carma_msgs.RadarObjectList,
                                                "topic": "/veh1/drivers/radar/objects"})
    try:
        ctx.spin_for(1.0)
        assert 18 <= len(sink.got) <= 21  # one list per 20 Hz scan
        scan = sink.got[-1]
        assert len(scan.objects) == 1  # the coasted and the empty slots are not reported
        o = scan.objects[0]
        assert o.id == 7 and o.range_m == pytest.approx(35.0)
        assert o.azimuth_rad == pytest.approx(-math.radians(2.0), abs=1e-3)  # right of the axis: negative
        assert o.range_rate_mps == pytest.approx(-1.0) and o.width_m == pytest.approx(1.75)
        assert o.range_variance == pytest.approx(0.25**2)
        assert scan.fov_rad == pytest.approx(math.radians(20.0)) and scan.max_range_m == 150.0
        assert radar.health.state.name == "OPERATIONAL"
    finally:
        ctx.shutdown()


def test_radar_config_errors_name_the_key() -> None:
    ctx = Context.simulated()
    try:
        params = demo_driver_params("radar", interface="virtual", channel="x")
        params["tracks"]["range_m"] = {"signal": "Distance"}
        node = _driver(ctx, "hw_radar_can", "radar", params)
        assert node.state == "unconfigured"
        assert "key 'tracks (in RADAR_TRACK_01).range_m.signal'" in ctx.failures[0][2]
    finally:
        ctx.shutdown()


# ------------------------------------------------------------------ controller

class _Guidance(Node):
    """Stands in for guidance: commands at 10 Hz while ``commanding``."""

    def on_configure(self) -> None:
        self.commanding = False
        self.speed_mps = 15.0
        self.pub = self.create_publisher(carma_msgs.SpeedAccel, "/veh1/drivers/controller/cmd")
        self.enable = self.create_client(carma_msgs.SetEnableRobotic, "/veh1/drivers/controller/enable_robotic")
        self.status: list[Any] = []
        self.create_subscription(carma_msgs.RobotStatus, "/veh1/drivers/controller/robot_status", self.status.append)
        self.create_timer(0.1, self._tick)

    def _tick(self) -> None:
        if self.commanding:
            self.pub.publish(carma_msgs.SpeedAccel(header=header(self.now()), speed_mps=self.speed_mps,
                                                   max_accel_mps2=1.5, max_decel_mps2=3.0))


def _controller_rig(**control: Any) -> tuple[Context, CanDevice, Any, _Guidance]:
    channel = fresh_channel("ctrl")
    ctx = Context.simulated(seed=1)
    ecu = start_controller_ecu(ctx, "veh1", channel)
    params = demo_driver_params("controller", interface="virtual", channel=channel)
    # the limits as the platform sets them from the vehicle characteristics
    from carma.core.vehicle import VehicleCharacteristics
    from carma.platform import controller_limits

    vehicle = VehicleCharacteristics(max_accel_mps2=control.pop("vehicle_max_accel_mps2", 2.0), max_decel_mps2=7.0)
    params["control"] = controller_limits(vehicle, {**params["control"], **control}, "test")
    driver = _driver(ctx, "hw_controller_can", "controller", params)
    guidance = ctx.add_node(_Guidance, "guidance", "/veh1/guidance")
    return ctx, ecu, driver, guidance


def _commands_after(ecu: CanDevice, t0_index: int) -> list[dict[str, Any]]:
    return ecu.decoded("CONTROL_COMMAND")[t0_index:]


def test_commands_become_frames_with_both_limits_and_the_watchdog_drops_enable() -> None:
    ctx, ecu, driver, guidance = _controller_rig(command_timeout_s=0.3)
    try:
        ctx.spin_for(1.0)
        frames = ecu.decoded("CONTROL_COMMAND")
        assert 48 <= len(frames) <= 52 and all(f["Enable"] == 0 for f in frames)  # 50 Hz heartbeat, disabled
        assert guidance.enable.call(carma_msgs.SetEnableRobotic.Request(enable=True)).success
        guidance.commanding = True
        ctx.spin_for(1.0)
        last = ecu.decoded("CONTROL_COMMAND")[-1]
        assert last["Enable"] == 1 and last["SpeedCmd"] == pytest.approx(15.0)
        assert last["MaxAccel"] == pytest.approx(1.5) and last["MaxDecel"] == pytest.approx(3.0)
        counters = [f["CmdCounter"] for f in ecu.decoded("CONTROL_COMMAND")[-5:]]
        assert all((b - a) % 16 == 1 for a, b in zip(counters, counters[1:]))
        assert guidance.status[-1].robot_enabled and guidance.status[-1].robot_active
        # guidance stops commanding: enable must drop within the timeout plus one frame period
        guidance.commanding = False
        n = len(ecu.received)
        t_stop = ctx.clock.now()
        ctx.spin_for(0.6)
        after = [(f.timestamp, ecu.db.decode_message("CONTROL_COMMAND", f.data)) for f in ecu.received[n:]
                 if f.arbitration_id == 0x300]
        enabled = [d for _t, d in after if d["Enable"] == 1]
        # frames at 50 Hz: at most (0.3 s last command age + 0.1 s guidance period + one frame) enabled
        assert len(enabled) <= int((0.3 + 0.1 + 0.02) / 0.02) + 1
        assert after[-1][1]["Enable"] == 0 and after[-1][1]["SpeedCmd"] == 0.0
        assert not guidance.status[-1].robot_active and t_stop >= 2.0
        # commands resume: enable comes back without re-arming
        guidance.commanding = True
        ctx.spin_for(0.3)
        assert ecu.decoded("CONTROL_COMMAND")[-1]["Enable"] == 1
    finally:
        ctx.shutdown()


def test_stopping_the_driver_releases_the_pedals_at_once() -> None:
    ctx, ecu, driver, guidance = _controller_rig()
    try:
        ctx.spin_for(0.5)
        guidance.enable.call(carma_msgs.SetEnableRobotic.Request(enable=True))
        guidance.commanding = True
        ctx.spin_for(0.5)
        assert ecu.decoded("CONTROL_COMMAND")[-1]["Enable"] == 1
        assert driver.deactivate()
        ecu._read()
        assert ecu.decoded("CONTROL_COMMAND")[-1]["Enable"] == 0 and not driver.logic.enabled
    finally:
        ctx.shutdown()


def test_limits_are_clamped_to_the_vehicle() -> None:
    ctx, ecu, _driver_node, guidance = _controller_rig(vehicle_max_accel_mps2=1.0)
    try:
        ctx.spin_for(0.5)
        guidance.enable.call(carma_msgs.SetEnableRobotic.Request(enable=True))
        guidance.commanding = True
        ctx.spin_for(0.5)
        assert ecu.decoded("CONTROL_COMMAND")[-1]["MaxAccel"] == pytest.approx(1.0)
    finally:
        ctx.shutdown()


def test_override_on_the_bus_latches_robotic_control_off_and_a_fault_faults() -> None:
    ctx, ecu, driver, guidance = _controller_rig()
    try:
        ctx.spin_for(0.5)
        guidance.enable.call(carma_msgs.SetEnableRobotic.Request(enable=True))
        guidance.commanding = True
        ctx.spin_for(0.5)
        ecu.ecu.override = True
        ctx.spin_for(0.2)
        assert ecu.decoded("CONTROL_COMMAND")[-1]["Enable"] == 0
        assert guidance.status[-1].driver_override and not guidance.status[-1].robot_enabled
        assert not guidance.enable.call(carma_msgs.SetEnableRobotic.Request(enable=True)).success  # still pressed
        ecu.ecu.override = False
        ctx.spin_for(0.2)
        assert ecu.decoded("CONTROL_COMMAND")[-1]["Enable"] == 0  # latched until re-armed
        assert guidance.enable.call(carma_msgs.SetEnableRobotic.Request(enable=True)).success
        ctx.spin_for(0.2)
        assert ecu.decoded("CONTROL_COMMAND")[-1]["Enable"] == 1
        ecu.ecu.fault = True
        ctx.spin_for(0.2)
        assert driver.health.state.name == "FAULT" and "controller reports a fault" in driver.health.message
        ecu.ecu.fault = False
        ctx.spin_for(0.2)
        assert driver.health.state.name == "OPERATIONAL"
    finally:
        ctx.shutdown()


# ---------------------------------------------------------------------- lights

class _GuidanceState(Node):
    def on_configure(self) -> None:
        self.guidance_state = carma_msgs.GuidanceState.DRIVERS_READY
        self.platoon: int | None = None
        self.takeover = False
        self.gpub = self.create_publisher(carma_msgs.GuidanceState, "/veh1/guidance/state")
        self.ppub = self.create_publisher(carma_msgs.PlatooningInfo, "/veh1/guidance/platooning/info")
        self.create_timer(0.1, self._tick)

    def _tick(self) -> None:
        self.gpub.publish(carma_msgs.GuidanceState(header=header(self.now()), state=self.guidance_state,
                                                   takeover_requested=self.takeover))
        if self.platoon is not None:
            self.ppub.publish(carma_msgs.PlatooningInfo(header=header(self.now()), state=self.platoon, size=2))


def test_light_bar_follows_guidance_and_platooning() -> None:
    channel = fresh_channel("lights")
    ctx = Context.simulated(seed=1)
    bar = start_lights(ctx, "veh1", channel)
    lights = _driver(ctx, "hw_lights_can", "lights", demo_driver_params("lights", interface="virtual", channel=channel))
    g = ctx.add_node(_GuidanceState, "guidance", "/veh1/guidance")
    modes = ctx.add_node(_Sink, "sink", "/test", {"type": std_msgs.String, "topic": "/veh1/drivers/lights/mode"})
    PI = carma_msgs.PlatooningInfo

    def shown() -> dict[str, Any]:
        return bar.decoded("LIGHTS_COMMAND")[-1]
    try:
        ctx.spin_for(0.5)
        assert shown()["LightBarMode"] == 1  # available
        g.guidance_state = carma_msgs.GuidanceState.ENGAGED
        ctx.spin_for(0.3)
        assert shown()["LightBarMode"] == 2
        g.platoon = PI.FOLLOWER
        ctx.spin_for(0.3)
        assert (shown()["LightBarMode"], shown()["LightBarFlash"]) == (4, 1)
        g.platoon = PI.LEADER
        ctx.spin_for(0.3)
        assert shown()["LightBarMode"] == 3
        g.platoon = None  # platooning info stops: back to engaged after the timeout
        ctx.spin_for(1.3)
        assert shown()["LightBarMode"] == 2
        g.takeover = True
        ctx.spin_for(0.3)
        assert (shown()["LightBarMode"], shown()["HazardLights"]) == (5, 1)
        g.guidance_state, g.takeover = carma_msgs.GuidanceState.INACTIVE, False
        ctx.spin_for(0.3)
        assert shown()["LightBarMode"] == 0
        assert [m.data for m in modes.got] == ["available", "engaged", "platoon_follower", "platoon_leader",
                                                "engaged", "takeover", "inactive"]
        assert lights.health.state.name == "OPERATIONAL"
    finally:
        ctx.shutdown()
