"""Units that devices report in, and conversions from SI.

Drivers publish quantities in the device's own unit (an OEM bus may report wheel speed
in km/h, an NMEA receiver speed in knots) together with the unit's name; sensor fusion
normalises them.  These are the unit names the messages allow.
"""

from __future__ import annotations

from carma.drivers.errors import DriverConfigError
from carma.msgs.units import Quantity, units_of

__all__ = ["SPEED_UNITS", "ACCEL_UNITS", "speed_from_mps", "accel_from_mps2"]

#: Value of 1 m/s in each speed unit a device may report in (the messages' unit table).
SPEED_UNITS: dict[str, float] = units_of(Quantity.SPEED, ("m/s", "km/h", "mi/h", "ft/s", "kn"))

#: Value of 1 m/s^2 in each acceleration unit.
ACCEL_UNITS: dict[str, float] = units_of(Quantity.ACCELERATION, ("m/s^2", "ft/s^2", "g"))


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
