"""Simulated OEM vehicle CAN bus driver.

Reads ground truth from ``/<vehicle>/sim/truth`` and publishes what an OEM powertrain
bus would carry -- wheel speed, longitudinal acceleration, the stability-control yaw
rate, brake and throttle pedal positions, the ACC switch and the driver-override flag --
as ``carma_msgs/CanVehicleData`` on ``/<vehicle>/drivers/can/vehicle_data``.  Quantities
stay in the OEM's units (by default wheel speed in km/h, acceleration in ft/s^2 and yaw
rate in deg/s) and are quantised to the signal resolution, as decoded CAN signals are;
sensor fusion normalises them.  The yaw rate is the truth's ``yaw_rate_rps``
(counter-clockwise positive) with white noise and a constant sensor bias.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from carma.drivers.errors import DriverConfigError
from carma.drivers.health import StreamSpec
from carma.drivers.sim.base import SimDriver, SimDriverParams
from carma.drivers.units import ACCEL_UNITS, SPEED_UNITS
from carma.msgs import carma_msgs, header, to_seconds
from carma.msgs.units import Quantity, units_of

__all__ = ["OemCanConfig", "OemCanFrame", "OemCanEncoder", "SimCanDriver", "SimCanParams", "YAW_RATE_UNITS"]

#: Value of 1 rad/s in each yaw-rate unit a bus may report in.
YAW_RATE_UNITS: dict[str, float] = units_of(Quantity.ANGULAR_RATE, ("rad/s", "deg/s"))


@dataclass(frozen=True)
class OemCanConfig:
    """How the simulated OEM bus reports the vehicle state."""

    wheel_speed_unit: str = field(default="km/h", metadata={"choices": tuple(SPEED_UNITS)})
    wheel_speed_resolution: float = field(default=0.01, metadata={
        "min": 0.0, "help": "signal resolution in wheel_speed_unit (0 = none)"})
    wheel_speed_sigma_mps: float = field(default=0.02, metadata={"min": 0.0, "unit": "m/s"})
    wheel_speed_scale_error: float = field(default=0.0, metadata={
        "min": -0.2, "max": 0.2, "help": "tyre-size error: 0.01 reads 1 % fast"})
    accel_unit: str = field(default="ft/s^2", metadata={"choices": tuple(ACCEL_UNITS)})
    accel_resolution: float = field(default=0.01, metadata={"min": 0.0, "help": "in accel_unit"})
    accel_sigma_mps2: float = field(default=0.05, metadata={"min": 0.0, "unit": "m/s^2"})
    pedal_resolution: float = field(default=0.005, metadata={"min": 0.0, "max": 0.5})
    yaw_rate_unit: str = field(default="deg/s", metadata={"choices": tuple(YAW_RATE_UNITS)})
    yaw_rate_resolution: float = field(default=0.01, metadata={"min": 0.0, "help": "in yaw_rate_unit"})
    yaw_rate_sigma_rps: float = field(default=0.002, metadata={"min": 0.0, "unit": "rad/s"})
    yaw_rate_bias_rps: float = field(default=0.0, metadata={"unit": "rad/s",
                                     "help": "constant sensor bias (counter-clockwise positive)"})
    report_yaw_rate: bool = field(default=True, metadata={"help": "false: the bus carries no yaw rate"})

    def __post_init__(self) -> None:
        if self.yaw_rate_unit not in YAW_RATE_UNITS:
            raise DriverConfigError(f"can: yaw_rate_unit {self.yaw_rate_unit!r} not in {list(YAW_RATE_UNITS)}")
        if not math.isfinite(self.yaw_rate_bias_rps):
            raise DriverConfigError(f"can: yaw_rate_bias_rps must be finite, got {self.yaw_rate_bias_rps!r}")
        if self.wheel_speed_unit not in SPEED_UNITS:
            raise DriverConfigError(f"can: wheel_speed_unit {self.wheel_speed_unit!r} not in {list(SPEED_UNITS)}")
        if self.accel_unit not in ACCEL_UNITS:
            raise DriverConfigError(f"can: accel_unit {self.accel_unit!r} not in {list(ACCEL_UNITS)}")
        for name in ("wheel_speed_resolution", "wheel_speed_sigma_mps", "accel_resolution",
                     "accel_sigma_mps2", "pedal_resolution", "yaw_rate_resolution", "yaw_rate_sigma_rps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise DriverConfigError(f"can: {name} must be >= 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class OemCanFrame:
    """Decoded OEM signals, in the bus's units."""

    wheel_speed: float
    wheel_speed_unit: str
    wheel_speed_variance: float
    accel: float
    accel_unit: str
    brake_position: float
    throttle_position: float
    acc_switch_on: bool
    driver_override: bool
    yaw_rate: float = 0.0
    yaw_rate_unit: str = "rad/s"
    yaw_rate_valid: bool = False


def _quantise(value: float, resolution: float) -> float:
    return round(value / resolution) * resolution if resolution > 0.0 else value


class OemCanEncoder:
    """True state -> OEM bus signals (pure, seeded)."""

    def __init__(self, config: OemCanConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._speed_k = SPEED_UNITS[config.wheel_speed_unit]
        self._accel_k = ACCEL_UNITS[config.accel_unit]
        self._yaw_k = YAW_RATE_UNITS[config.yaw_rate_unit]

    def encode(self, speed_mps: float, accel_mps2: float, brake_pedal: float, throttle_pedal: float,
               acc_switch_on: bool, driver_override: bool, yaw_rate_rps: float = 0.0) -> OemCanFrame:
        c = self.config
        speed = speed_mps * (1.0 + c.wheel_speed_scale_error)
        if c.wheel_speed_sigma_mps > 0.0:
            speed += self._rng.normal(0.0, c.wheel_speed_sigma_mps)
        speed = max(0.0, speed)  # wheel-speed sensors do not report direction
        accel = accel_mps2 + (self._rng.normal(0.0, c.accel_sigma_mps2) if c.accel_sigma_mps2 > 0.0 else 0.0)
        variance = (c.wheel_speed_sigma_mps * self._speed_k) ** 2 + c.wheel_speed_resolution**2 / 12.0
        yaw_rate = yaw_rate_rps + c.yaw_rate_bias_rps
        if c.yaw_rate_sigma_rps > 0.0 and c.report_yaw_rate:   # drawn last: other signals keep their noise
            yaw_rate += self._rng.normal(0.0, c.yaw_rate_sigma_rps)
        return OemCanFrame(
            wheel_speed=_quantise(speed * self._speed_k, c.wheel_speed_resolution),
            wheel_speed_unit=c.wheel_speed_unit,
            wheel_speed_variance=variance,
            accel=_quantise(accel * self._accel_k, c.accel_resolution),
            accel_unit=c.accel_unit,
            brake_position=_quantise(min(1.0, max(0.0, brake_pedal)), c.pedal_resolution),
            throttle_position=_quantise(min(1.0, max(0.0, throttle_pedal)), c.pedal_resolution),
            acc_switch_on=bool(acc_switch_on),
            driver_override=bool(driver_override),
            yaw_rate=_quantise(yaw_rate * self._yaw_k, c.yaw_rate_resolution) if c.report_yaw_rate else 0.0,
            yaw_rate_unit=c.yaw_rate_unit,
            yaw_rate_valid=c.report_yaw_rate and math.isfinite(yaw_rate_rps),
        )


@dataclass
class SimCanParams(SimDriverParams):
    rate_hz: float = field(default=20.0, metadata={"min": 0.1, "max": 200.0, "unit": "Hz"})
    truth_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "unit": "Hz"})
    bus: OemCanConfig = field(default_factory=OemCanConfig)
    data_topic: str = "can/vehicle_data"


class SimCanDriver(SimDriver):
    """OEM vehicle bus driver (capability ``can``)."""

    Params = SimCanParams
    capabilities = ("can",)
    default_device_name = "can"

    def declared_streams(self) -> tuple[StreamSpec, ...]:
        return (StreamSpec("truth", self.params.truth_rate_hz),)

    def setup_device(self) -> None:
        p = self.params
        self._encoder = OemCanEncoder(p.bus, self.noise_rng)
        self._truth: Any = None
        self._truth_s = -math.inf
        self._pub = self.create_api_publisher(carma_msgs.CanVehicleData, p.data_topic)
        self.create_device_subscription(carma_msgs.SimVehicleTruth, self.sim_topic("truth"),
                                        self._on_truth, stream="truth")
        self.create_timer(1.0 / p.rate_hz, self._publish)

    def post_device(self) -> str:
        return f"OEM bus on {self.sim_topic('truth')}"

    def _on_truth(self, truth: Any) -> None:
        self._truth = truth
        self._truth_s = self.now()

    def _publish(self) -> None:
        now = self.now()
        if not self.device_delivers or self._truth is None or now - self._truth_s > 2.0 / self.params.truth_rate_hz + 1e-9:
            return
        t = self._truth
        f = self._encoder.encode(t.speed_mps, t.accel_mps2, t.brake_pedal, t.throttle_pedal,
                                 t.acc_switch_on, t.driver_override, float(t.yaw_rate_rps))
        self._pub.publish(carma_msgs.CanVehicleData(
            header=header(to_seconds(t.header.stamp), "base_link"), wheel_speed=f.wheel_speed, wheel_speed_unit=f.wheel_speed_unit,
            wheel_speed_variance=f.wheel_speed_variance, accel=f.accel, accel_unit=f.accel_unit,
            brake_position=f.brake_position, throttle_position=f.throttle_position,
            acc_switch_on=f.acc_switch_on, driver_override=f.driver_override,
            yaw_rate=f.yaw_rate, yaw_rate_unit=f.yaw_rate_unit, yaw_rate_valid=f.yaw_rate_valid,
        ))
