"""Vehicle characteristics (the seed's "Vehicle Characteristics"): dimensions, limits and
controller constants of one vehicle, loaded from a vehicle file and validated."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from carma.core.params import ConfigLayers

__all__ = ["PidGains", "VehicleCharacteristics", "load_vehicle_characteristics", "VEHICLES_DIR"]

VEHICLES_DIR = Path(__file__).resolve().parent.parent / "data" / "vehicles"


@dataclass
class PidGains:
    kp: float = 0.5
    ki: float = 0.0
    kd: float = 0.0


@dataclass
class VehicleCharacteristics:
    length_m: float = field(default=4.8, metadata={"min": 0.5, "max": 30.0, "unit": "m"})
    width_m: float = field(default=1.9, metadata={"min": 0.5, "max": 4.0, "unit": "m"})
    height_m: float = field(default=1.5, metadata={"min": 0.5, "max": 5.0, "unit": "m"})
    wheelbase_m: float = field(default=2.9, metadata={"min": 0.5, "max": 25.0, "unit": "m"})
    max_speed_mps: float = field(default=35.0, metadata={"min": 1.0, "max": 70.0, "unit": "m/s"})
    max_accel_mps2: float = field(default=2.5, metadata={"min": 0.1, "max": 10.0, "unit": "m/s^2"})
    max_decel_mps2: float = field(default=4.0, metadata={"min": 0.1, "max": 12.0, "unit": "m/s^2"})
    max_jerk_mps3: float = field(default=5.0, metadata={"min": 0.1, "max": 50.0, "unit": "m/s^3"})
    actuator_tau_s: float = field(default=0.5, metadata={"min": 0.0, "max": 5.0, "unit": "s"})
    speed_pid: PidGains = field(default_factory=lambda: PidGains(kp=0.8, ki=0.05, kd=0.0))
    acc_pid: PidGains = field(default_factory=lambda: PidGains(kp=-2.0, ki=0.0, kd=0.1))
    gnss_antenna_offset_m: tuple[float, float, float] = (0.0, 0.0, 1.5)
    radar_offset_m: tuple[float, float, float] = (2.0, 0.0, 0.5)

    def __post_init__(self) -> None:
        if self.wheelbase_m >= self.length_m:
            raise ValueError(f"wheelbase_m ({self.wheelbase_m}) must be shorter than length_m ({self.length_m})")


def load_vehicle_characteristics(*layers: tuple[str, dict] | str | Path) -> VehicleCharacteristics:
    """Layer the package default, then each file (path) or (source, mapping) given."""
    config = ConfigLayers().add_file(VEHICLES_DIR / "default.yaml", what="vehicle file")
    for layer in layers:
        if isinstance(layer, tuple):
            config.add(*layer)
        else:
            config.add_file(layer, what="vehicle file")
    return config.build(VehicleCharacteristics, default_source="vehicle characteristics")
