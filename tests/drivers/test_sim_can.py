"""Simulated OEM CAN bus: signals in OEM units, quantised, with the switches."""

from __future__ import annotations

import numpy as np
import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.errors import DriverConfigError
from carma.drivers.sim.can import OemCanConfig, OemCanEncoder, SimCanDriver
from carma.msgs import carma_msgs, header

QUIET = dict(wheel_speed_sigma_mps=0.0, accel_sigma_mps2=0.0, yaw_rate_sigma_rps=0.0)


@pytest.mark.parametrize("unit,expected", [("km/h", 72.0), ("mi/h", 44.74), ("ft/s", 65.62), ("m/s", 20.0),
                                           ("kn", 38.88)])
def test_wheel_speed_in_oem_unit(unit: str, expected: float) -> None:
    enc = OemCanEncoder(OemCanConfig(wheel_speed_unit=unit, **QUIET), np.random.default_rng(1))
    frame = enc.encode(20.0, 0.0, 0.0, 0.0, False, False)
    assert frame.wheel_speed_unit == unit and frame.wheel_speed == pytest.approx(expected, abs=0.01)


@pytest.mark.parametrize("unit,expected", [("ft/s^2", 3.28), ("g", 0.1), ("m/s^2", 1.0)])
def test_accel_in_oem_unit(unit: str, expected: float) -> None:
    enc = OemCanEncoder(OemCanConfig(accel_unit=unit, **QUIET), np.random.default_rng(1))
    assert enc.encode(0.0, 1.0, 0.0, 0.0, False, False).accel == pytest.approx(expected, abs=0.01)


def test_signals_are_quantised_to_resolution() -> None:
    enc = OemCanEncoder(OemCanConfig(wheel_speed_resolution=0.5, **QUIET), np.random.default_rng(1))
    assert enc.encode(20.1, 0.0, 0.0, 0.0, False, False).wheel_speed == 72.5  # 72.36 km/h -> 72.5


def test_tyre_scale_error() -> None:
    enc = OemCanEncoder(OemCanConfig(wheel_speed_unit="m/s", wheel_speed_scale_error=0.02,
                                     wheel_speed_resolution=0.0, **QUIET), np.random.default_rng(1))
    assert enc.encode(20.0, 0.0, 0.0, 0.0, False, False).wheel_speed == pytest.approx(20.4)


def test_wheel_speed_noise_and_reported_variance() -> None:
    cfg = OemCanConfig(wheel_speed_unit="m/s", wheel_speed_sigma_mps=0.1, wheel_speed_resolution=0.0)
    enc = OemCanEncoder(cfg, np.random.default_rng(2))
    speeds = [enc.encode(20.0, 0.0, 0.0, 0.0, False, False).wheel_speed for _ in range(4000)]
    assert np.std(speeds) == pytest.approx(0.1, rel=0.06)
    assert enc.encode(20.0, 0, 0, 0, False, False).wheel_speed_variance == pytest.approx(0.01)


def test_pedals_and_switches_pass_through() -> None:
    enc = OemCanEncoder(OemCanConfig(**QUIET), np.random.default_rng(1))
    f = enc.encode(10.0, 0.0, 0.3, 1.4, True, True)
    assert (f.brake_position, f.throttle_position, f.acc_switch_on, f.driver_override) == (0.3, 1.0, True, True)


def test_bad_unit_rejected() -> None:
    with pytest.raises(DriverConfigError, match="wheel_speed_unit"):
        OemCanConfig(wheel_speed_unit="furlong/fortnight")
    with pytest.raises(DriverConfigError, match="yaw_rate_unit"):
        OemCanConfig(yaw_rate_unit="rpm")


@pytest.mark.parametrize("unit,expected", [("deg/s", 5.73), ("rad/s", 0.1)])
def test_yaw_rate_in_oem_unit_with_bias(unit: str, expected: float) -> None:
    enc = OemCanEncoder(OemCanConfig(yaw_rate_unit=unit, **QUIET), np.random.default_rng(1))
    f = enc.encode(20.0, 0.0, 0.0, 0.0, False, False, yaw_rate_rps=0.1)
    assert (f.yaw_rate_unit, f.yaw_rate_valid) == (unit, True)
    assert f.yaw_rate == pytest.approx(expected, abs=0.01)
    biased = OemCanEncoder(OemCanConfig(yaw_rate_unit="rad/s", yaw_rate_resolution=0.0, yaw_rate_bias_rps=0.01,
                                        **QUIET), np.random.default_rng(1))
    assert biased.encode(20.0, 0.0, 0.0, 0.0, False, False, yaw_rate_rps=0.1).yaw_rate == pytest.approx(0.11)


def test_yaw_rate_noise_does_not_change_the_other_signals_noise() -> None:
    with_yaw = OemCanEncoder(OemCanConfig(), np.random.default_rng(3))
    without = OemCanEncoder(OemCanConfig(report_yaw_rate=False), np.random.default_rng(3))
    a = [with_yaw.encode(20.0, 0.5, 0, 0, False, False, 0.05) for _ in range(50)]
    b = [without.encode(20.0, 0.5, 0, 0, False, False, 0.05) for _ in range(50)]
    assert [f.wheel_speed for f in a[:1]] == [f.wheel_speed for f in b[:1]]
    assert not b[0].yaw_rate_valid and b[0].yaw_rate == 0.0
    rates = [f.yaw_rate for f in a]
    assert np.std(rates) == pytest.approx(np.degrees(0.002), rel=0.4)


class Bus(Node):
    def on_configure(self) -> None:
        self.data: list = []
        self.truth = self.create_publisher(carma_msgs.SimVehicleTruth, "/veh1/sim/truth")
        self.create_subscription(carma_msgs.CanVehicleData, "/veh1/drivers/can/vehicle_data", self.data.append)
        self.create_timer(0.1, lambda: self.truth.publish(carma_msgs.SimVehicleTruth(
            header=header(self.now()), vehicle_id="veh1", speed_mps=25.0, accel_mps2=-0.5,
            yaw_rate_rps=-0.05, brake_pedal=0.2, acc_switch_on=True, driver_override=True)))


def test_node_publishes_vehicle_data_in_default_oem_units() -> None:
    ctx = Context.simulated(seed=1)
    bus = ctx.add_node(Bus, "bus", "/test")
    ctx.add_node(SimCanDriver, "can", "/veh1/drivers", {"seed": 1, "bus": QUIET})
    ctx.spin_for(1.0)
    d = bus.data[-1]
    assert (d.wheel_speed_unit, d.accel_unit) == ("km/h", "ft/s^2")
    assert d.wheel_speed == pytest.approx(90.0) and d.accel == pytest.approx(-0.5 / 0.3048, abs=0.01)
    assert (d.brake_position, d.acc_switch_on, d.driver_override) == (0.2, True, True)
    assert (d.yaw_rate_unit, d.yaw_rate_valid) == ("deg/s", True)
    assert d.yaw_rate == pytest.approx(np.degrees(-0.05), abs=0.01)   # right turn: negative
    assert 18 <= len(bus.data) <= 20  # 20 Hz
