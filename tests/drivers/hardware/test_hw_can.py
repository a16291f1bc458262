"""The DBC-driven vehicle CAN driver and the J1939 reader against a python-can virtual bus."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.hardware.j1939 import pgn_of, priority_of, source_address_of
from carma.msgs import carma_msgs
from driver_contract import CONTRACT_CHECKS, DriverHarness
from hw_devices import DEMO_POWERTRAIN_DBC, CanDevice, fresh_channel, start_can_device

HERE = Path(__file__).resolve().parent
J1939_DBC = str(HERE / "j1939_truck.dbc")

SIGNALS = {
    "wheel_speed": {"message": "VEHICLE_SPEED", "signal": "WheelSpeed"},
    "accel": {"message": "VEHICLE_SPEED", "signal": "LongAccel"},
    "yaw_rate": {"message": "VEHICLE_SPEED", "signal": "YawRate"},
    "brake_position": {"message": "PEDALS", "signal": "BrakePedal", "scale": 0.01},
    "throttle_position": {"message": "PEDALS", "signal": "ThrottlePedal", "scale": 0.01},
    "acc_switch_on": {"message": "ACC_STATUS", "signal": "AccMainSwitch"},
    "driver_override": {"message": "ACC_STATUS", "signal": "DriverOverride"},
}
MESSAGES = ["VEHICLE_SPEED", "PEDALS", "ACC_STATUS"]


def ecu_values(message: str, now: float) -> dict[str, Any]:
    return {"VEHICLE_SPEED": {"WheelSpeed": 90.0, "LongAccel": -0.5, "YawRate": 1.5, "SpeedCounter": 0},
            "PEDALS": {"BrakePedal": 20.0, "ThrottlePedal": 0.0},
            "ACC_STATUS": {"AccMainSwitch": 1, "DriverOverride": 0, "AccState": 2}}[message]


def can_params(channel: str, **extra: Any) -> dict[str, Any]:
    return {"bus": {"interface": "virtual", "channel": channel}, "dbc_path": DEMO_POWERTRAIN_DBC,
            "signals": SIGNALS, **extra}


CONTRACT_CHANNEL = fresh_channel("hw_can_contract")  # every rig closes its buses when it shuts down


def start_ecu(ctx: Context, vehicle: str) -> CanDevice:
    return start_can_device(ctx, dbc=DEMO_POWERTRAIN_DBC, channel=CONTRACT_CHANNEL, messages=MESSAGES,
                            values=ecu_values)


HARNESS = DriverHarness("hw_can", "hw_can", "can", frozenset({"can"}), start_ecu, can_params(CONTRACT_CHANNEL))


J1939_CHANNEL = fresh_channel("hw_j1939_contract")


def truck_values(message: str, now: float) -> dict[str, Any]:
    return {"CCVS1": {"WheelBasedVehicleSpeed": 88.5, "BrakeSwitch": 0, "CruiseControlActive": 1,
                      "ParkingBrakeSwitch": 0},
            "EEC2": {"AccelPedalPosition1": 42.0, "EngineLoad": 50}}[message]


def start_truck_ecus(ctx: Context, vehicle: str) -> CanDevice:
    return start_can_device(ctx, dbc=J1939_DBC, channel=J1939_CHANNEL, messages=["CCVS1", "EEC2"],
                            values=truck_values)


HARNESSES = [
    HARNESS,
    DriverHarness("hw_j1939", "hw_j1939", "can", frozenset({"can"}), start_truck_ecus,
                  {"bus": {"interface": "virtual", "channel": J1939_CHANNEL}, "dbc_path": J1939_DBC,
                   "signals": {"wheel_speed": {"message": "CCVS1", "signal": "WheelBasedVehicleSpeed"}}}),
]


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
@pytest.mark.parametrize("harness", HARNESSES, ids=lambda h: h.id)
def test_hw_can_contract(harness: DriverHarness, check) -> None:
    check(harness)


def _rig(params: dict[str, Any], messages: list[str] = MESSAGES, values=ecu_values, dbc: str = DEMO_POWERTRAIN_DBC,
         driver: str = "hw_can") -> tuple[Context, CanDevice, Any, list[Any]]:
    from carma.drivers.registry import load_driver

    ctx = Context.simulated(seed=3)
    device = start_can_device(ctx, dbc=dbc, channel=params["bus"]["channel"], messages=messages, values=values)
    out: list[Any] = []
    node = ctx.add_node(load_driver(driver), "can", "/veh1/drivers", {"post_timeout_s": 1.0, **params})
    listener = ctx.add_node(_Sink, "sink", "/test", {"topic": "/veh1/drivers/can/vehicle_data", "sink": out})
    assert listener
    return ctx, device, node, out


class _Sink(Node):
    def on_configure(self) -> None:
        self.create_subscription(carma_msgs.CanVehicleData, self.params["topic"], self.params["sink"].append)


def _vcan() -> str | None:
    """A SocketCAN virtual interface, if the kernel has one up (vcan0)."""
    return "vcan0" if Path("/sys/class/net/vcan0").exists() else None


@pytest.mark.skipif(_vcan() is None, reason="no vcan0 (modprobe vcan; ip link add dev vcan0 type vcan; "
                                            "ip link set up vcan0)")
def test_signals_over_socketcan_vcan() -> None:
    from carma.drivers.registry import load_driver

    ctx = Context.simulated(seed=3)
    try:
        start_can_device(ctx, dbc=DEMO_POWERTRAIN_DBC, channel="vcan0", messages=MESSAGES, values=ecu_values,
                         interface="socketcan")
        out: list[Any] = []
        params = {**can_params("vcan0"), "bus": {"interface": "socketcan", "channel": "vcan0"}}
        node = ctx.add_node(load_driver("hw_can"), "can", "/veh1/drivers", {"post_timeout_s": 1.0, **params})
        ctx.add_node(_Sink, "sink", "/test", {"topic": "/veh1/drivers/can/vehicle_data", "sink": out})
        ctx.spin_for(1.0)
        assert out and out[-1].wheel_speed == pytest.approx(90.0) and node.health.state.name == "OPERATIONAL"
    finally:
        ctx.shutdown()


def test_signals_decoded_in_bus_units() -> None:
    ctx, _device, node, out = _rig(can_params(fresh_channel("vals")))
    try:
        ctx.spin_for(1.0)
        assert len(out) >= 45  # VEHICLE_SPEED at 50 Hz
        m = out[-1]
        assert m.wheel_speed == pytest.approx(90.0) and m.wheel_speed_unit == "km/h"
        assert m.accel == pytest.approx(-0.5) and m.yaw_rate == pytest.approx(1.5) and m.yaw_rate_valid
        assert m.brake_position == pytest.approx(0.2) and m.throttle_position == 0.0
        assert m.acc_switch_on and not m.driver_override
        assert m.wheel_speed_variance == pytest.approx(0.01**2 / 12)  # the signal's resolution
        assert node.health.state.name == "OPERATIONAL"
    finally:
        ctx.shutdown()


def test_bad_dlc_and_unknown_ids_are_counted_logged_once_per_interval_and_ignored() -> None:
    ctx, device, node, out = _rig(can_params(fresh_channel("bad"), log_interval_s=5.0))
    warnings: list[str] = []
    node.errors._log = warnings.append
    try:
        ctx.spin_for(1.0)
        before = len(out)
        for _ in range(200):
            device.send_raw(0x1F0, b"\x01\x02\x03")          # VEHICLE_SPEED with DLC 3 (DBC: 8)
            device.send_raw(0x7AB, b"\x00" * 8)              # not in the DBC
        ctx.spin_for(1.0)
        assert node.errors.totals == {"bad_dlc_frames": 200, "unknown_frames": 200}
        assert len(warnings) == 2 and "DLC 3, the DBC says 8" in warnings[0]  # once per kind per interval
        assert len(out) - before >= 45  # good frames still decoded
        assert ctx.callback_errors == [] and node.health.state.name == "OPERATIONAL"
        ctx.spin_for(5.0)
        device.send_raw(0x1F0, b"\x01")
        ctx.spin_for(0.1)
        assert len(warnings) == 3 and "200 bad dlc frames in the last 6.0 s" in warnings[2]  # 199 held back + 1
    finally:
        ctx.shutdown()


def test_a_stale_optional_message_degrades_and_a_silent_speed_faults() -> None:
    state = {"pedals": True, "speed": True}

    def values(message: str, now: float) -> dict[str, Any] | None:
        if message == "PEDALS" and not state["pedals"]:
            return None
        if message == "VEHICLE_SPEED" and not state["speed"]:
            return None
        return ecu_values(message, now)

    ctx, _device, node, _out = _rig(can_params(fresh_channel("stale")), values=values)
    try:
        ctx.spin_for(1.5)
        assert node.health.state.name == "OPERATIONAL"
        state["pedals"] = False
        ctx.spin_for(0.5)
        assert node.health.state.name == "DEGRADED" and "PEDALS" in node.health.message
        state["speed"] = False
        ctx.spin_for(0.5)
        assert node.health.state.name == "FAULT" and "VEHICLE_SPEED" in node.health.message
    finally:
        ctx.shutdown()


@pytest.mark.parametrize("signals, key", [
    ({"wheel_speed": {"message": "NOPE", "signal": "WheelSpeed"}}, "signals.wheel_speed.message"),
    ({"wheel_speed": {"message": "VEHICLE_SPEED", "signal": "Nope"}}, "signals.wheel_speed.signal"),
])
def test_a_signal_map_that_does_not_match_the_dbc_is_refused_naming_the_key(signals, key) -> None:
    ctx = Context.simulated()
    try:
        from carma.drivers.registry import load_driver

        node = ctx.add_node(load_driver("hw_can"), "can", "/veh1/drivers",
                            {"bus": {"interface": "virtual", "channel": "x"}, "dbc_path": DEMO_POWERTRAIN_DBC,
                             "signals": signals})
        assert node.state == "unconfigured"
        (_fqn, what, error), = ctx.failures
        assert what == "configure" and f"key '{key}'" in error
    finally:
        ctx.shutdown()


def test_missing_dbc_is_refused() -> None:
    from carma.drivers.registry import load_driver

    ctx = Context.simulated()
    try:
        ctx.add_node(load_driver("hw_can"), "can", "/veh1/drivers", {"dbc_path": "nowhere.dbc", "signals": SIGNALS})
        (_fqn, _what, error), = ctx.failures
        assert "key 'dbc_path': file 'nowhere.dbc' not found" in error
    finally:
        ctx.shutdown()


def test_an_unopenable_bus_is_a_post_failure_not_a_crash() -> None:
    from carma.drivers.registry import load_driver

    ctx = Context.simulated()
    try:
        node = ctx.add_node(load_driver("hw_can"), "can", "/veh1/drivers",
                            {"bus": {"interface": "socketcan", "channel": "nosuchcan0"},
                             "dbc_path": DEMO_POWERTRAIN_DBC, "signals": SIGNALS, "post_timeout_s": 0.5})
        ctx.spin_for(1.0)
        assert node.health.state.name == "FAULT" and "cannot open CAN bus socketcan:nosuchcan0" in node.health.message
        assert ctx.callback_errors == []
    finally:
        ctx.shutdown()


# ----------------------------------------------------------------------- J1939

def test_pgn_fields() -> None:
    assert pgn_of(0x18FEF100) == 65265 and source_address_of(0x18FEF100) == 0 and priority_of(0x18FEF100) == 6
    assert pgn_of(0x0CF00300) == 61443 and priority_of(0x0CF00300) == 3
    assert pgn_of(0x18EA0017) == 0xEA00  # PDU1 (addressed): PS is the destination, not part of the PGN


J1939_SIGNALS = {
    "wheel_speed": {"message": "CCVS1", "signal": "WheelBasedVehicleSpeed"},
    "brake_position": {"message": "CCVS1", "signal": "BrakeSwitch", "scale": 1.0},
    "acc_switch_on": {"message": "CCVS1", "signal": "CruiseControlActive", "true_values": [1]},
    "throttle_position": {"message": "EEC2", "signal": "AccelPedalPosition1", "scale": 0.01},
}


def test_j1939_matches_by_pgn_from_any_source_and_priority() -> None:
    channel = fresh_channel("j1939")

    params = {"bus": {"interface": "virtual", "channel": channel}, "dbc_path": J1939_DBC,
              "signals": J1939_SIGNALS, "source_addresses": [0, 0x17]}
    ctx, device, node, out = _rig(params, messages=["CCVS1", "EEC2"], values=truck_values, dbc=J1939_DBC,
                                  driver="hw_j1939")
    try:
        ctx.spin_for(1.0)
        assert out[-1].wheel_speed == pytest.approx(88.5, abs=1 / 256) and out[-1].acc_switch_on
        assert out[-1].throttle_position == pytest.approx(0.42)
        db = device.db
        ccvs = db.get_message_by_name("CCVS1")
        frame = ccvs.encode({"WheelBasedVehicleSpeed": 20.0, "BrakeSwitch": 0, "CruiseControlActive": 0,
                             "ParkingBrakeSwitch": 0})
        device.stop()
        device.send_raw(0x0CFEF117, frame, extended=True)  # same PGN, priority 3, from the instrument cluster 0x17
        ctx.spin_for(0.05)
        assert out[-1].wheel_speed == pytest.approx(20.0, abs=1 / 256)
        device.send_raw(0x18FEF121, frame, extended=True)  # a source address not accepted: ignored, not an error
        device.send_raw(0x18FEAA00, b"\x00" * 8, extended=True)  # a PGN not in the DBC
        ctx.spin_for(0.05)
        assert node.errors.totals == {"unknown_frames": 1}
    finally:
        ctx.shutdown()
