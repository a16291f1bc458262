"""Units that devices report in, and conversions from SI.

Drivers publish quantities in the device's own unit (an OEM bus may report wheel speed
in km/h, an NMEA receiver speed in knots) together with the unit's name; sensor fusion
normalises them.  These are the unit names the messages allow.
"""

from __future__ import annotations

from carma.drivers.errors import DriverConfigError

__all__ = ["SPEED_UNITS", "ACCEL_UNITS", "speed_from_mps", "accel_from_mps2"]

#: Value of 1 m/s in each speed unit.
SPEED_UNITS: dict[str, float] = {
    "m/s": 1.0,
    "km/h": 3.6,
    "mi/h": 1.0 / 0.44704,
    "ft/s": 1.0 / 0.3048,
    "kn": 3600.0 / 1852.0,
}

#: Value of 1 m/s^2 in each acceleration unit.
ACCEL_UNITS: dict[str, float] = {
    "m/s^2": 1.0,
    "ft/s^2": 1.0 / 0.3048,
    "g": 1.0 / 9.80665,
}


def _factor(table: dict[str, float], unit: str, what: str) -> float:
    try:
        return table[unit]
    except KeyError:
        raise DriverConfigError(f"unknown {what} unit {unit!r}; known: {', '.join(table)}") from None


def speed_from_mps(speed_mps: float, unit: str) -> float:
    """``speed_mps`` expressed in ``unit``."""
    return speed_mps * _factor(SPEED_UNITS, unit, "speed")


def accel_from_mps2(accel_mps2: float, unit: str) -> float:
    """``accel_mps2`` expressed in ``unit``."""
    return accel_mps2 * _factor(ACCEL_UNITS, unit, "acceleration")
