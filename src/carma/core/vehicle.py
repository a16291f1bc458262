"""Vehicle characteristics (the seed's "Vehicle Characteristics"): dimensions, limits and
controller constants of one vehicle, loaded from a vehicle file and validated."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from carma.core.params import ConfigLayers

__all__ = ["VehicleCharacteristics", "load_vehicle_characteristics", "VEHICLES_DIR", "speed_loop_accel_mps2"]

VEHICLES_DIR = Path(__file__).resolve().parent.parent / "data" / "vehicles"


def speed_loop_accel_mps2(target_speed_mps: float, speed_mps: float, accel_limit_mps2: float,
                          decel_limit_mps2: float, gain_per_s: float) -> float:
    """The acceleration [m/s^2] the vehicle's low-level speed controller asks for a speed
    command (``SpeedAccel``: target speed, acceleration and deceleration limits).

    Proportional within the limits, ``gain * (v_cmd - v)``, except for a *stop*: a target of
    0 while moving brakes at the deceleration limit until the vehicle stands, then holds
    (the stop-and-hold of production stop-and-go ACC).  The proportional law alone tapers
    its braking to ``gain * v`` below ``decel / gain`` and so stops ``decel / (2 gain^2)``
    later than the constant deceleration a stop command asks for -- 4 m from 8 m/s^2 with
    the simulator's gain of 1 /s, enough for the forward-collision guard's full-braking
    stop to touch a stopped leader.  The simulated plant, the guard's envelope and the
    platoon's reported commands all use this one definition.
    """
    if target_speed_mps <= 0.0 and speed_mps > 0.0:
        return -decel_limit_mps2
    return min(max(gain_per_s * (target_speed_mps - max(speed_mps, 0.0)), -decel_limit_mps2), accel_limit_mps2)


@dataclass
class VehicleCharacteristics:
    """The only source of the vehicle's physical limits: guidance plans within fractions of
    them, the controller driver clamps to them, and the simulated world builds the vehicle's
    plant from them.  Limits are positive magnitudes."""

    length_m: float = field(default=4.8, metadata={"min": 0.5, "max": 30.0, "unit": "m"})
    width_m: float = field(default=1.9, metadata={"min": 0.5, "max": 4.0, "unit": "m"})
    height_m: float = field(default=1.5, metadata={"min": 0.5, "max": 5.0, "unit": "m"})
    wheelbase_m: float = field(default=2.9, metadata={"min": 0.5, "max": 25.0, "unit": "m"})
    max_speed_mps: float = field(default=35.0, metadata={"min": 1.0, "max": 70.0, "unit": "m/s"})
    max_accel_mps2: float = field(default=2.5, metadata={
        "min": 0.1, "max": 10.0, "unit": "m/s^2", "help": "largest acceleration the powertrain gives"})
    comfort_decel_mps2: float = field(default=3.0, metadata={
        "min": 0.1, "max": 12.0, "unit": "m/s^2", "help": "deceleration for normal driving (ACC, plans)"})
    max_decel_mps2: float = field(default=8.0, metadata={
        "min": 0.1, "max": 12.0, "unit": "m/s^2", "help": "full braking: the emergency authority"})
    max_jerk_mps3: float = field(default=10.0, metadata={"min": 0.1, "max": 100.0, "unit": "m/s^3"})
    actuator_lag_s: float = field(default=0.5, metadata={
        "min": 0.0, "max": 5.0, "unit": "s", "help": "first-order lag from commanded to actual acceleration"})
    radar_offset_m: tuple[float, float, float] = (2.0, 0.0, 0.5)

    def __post_init__(self) -> None:
        if self.wheelbase_m >= self.length_m:
            raise ValueError(f"wheelbase_m ({self.wheelbase_m}) must be shorter than length_m ({self.length_m})")
        if self.comfort_decel_mps2 > self.max_decel_mps2:
            raise ValueError(f"comfort_decel_mps2 ({self.comfort_decel_mps2}) must not exceed "
                             f"max_decel_mps2 ({self.max_decel_mps2})")


def load_vehicle_characteristics(*layers: tuple[str, dict] | str | Path) -> VehicleCharacteristics:
    """Layer the package default, then each file (path) or (source, mapping) given."""
    config = ConfigLayers().add_file(VEHICLES_DIR / "default.yaml", what="vehicle file")
    for layer in layers:
        if isinstance(layer, tuple):
            config.add(*layer)
        else:
            config.add_file(layer, what="vehicle file")
    return config.build(VehicleCharacteristics, default_source="vehicle characteristics")
