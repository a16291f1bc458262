"""Unit names that messages carry next to device quantities, and their SI factors.

Devices report in their own units (an OEM bus may give wheel speed in km/h or ft/s, an
NMEA receiver speed in knots); the message says which (``speed_unit: "ft/s"``).  This table
is that contract: drivers convert SI into a unit with :data:`UNITS`, sensor fusion converts
back.  Spellings are case-sensitive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

__all__ = ["Quantity", "Unit", "UNITS", "units_of"]

_FOOT_M = 0.3048
_MILE_M = 1609.344
_NAUTICAL_MILE_M = 1852.0
_STANDARD_GRAVITY_MPS2 = 9.80665


class Quantity(Enum):
    """The kind of physical quantity a unit measures."""

    SPEED = "speed"                # SI: m/s
    ACCELERATION = "acceleration"  # SI: m/s^2
    LENGTH = "length"              # SI: m
    ANGLE = "angle"                # SI: rad
    ANGULAR_RATE = "angular rate"  # SI: rad/s


@dataclass(frozen=True, slots=True)
class Unit:
    quantity: Quantity
    to_si: float  # SI value of one of this unit


UNITS: dict[str, Unit] = {
    # speed
    "m/s": Unit(Quantity.SPEED, 1.0),
    "mps": Unit(Quantity.SPEED, 1.0),
    "km/h": Unit(Quantity.SPEED, 1000.0 / 3600.0),
    "kph": Unit(Quantity.SPEED, 1000.0 / 3600.0),
    "mi/h": Unit(Quantity.SPEED, _MILE_M / 3600.0),
    "mph": Unit(Quantity.SPEED, _MILE_M / 3600.0),
    "ft/s": Unit(Quantity.SPEED, _FOOT_M),
    "kn": Unit(Quantity.SPEED, _NAUTICAL_MILE_M / 3600.0),
    # acceleration
    "m/s^2": Unit(Quantity.ACCELERATION, 1.0),
    "ft/s^2": Unit(Quantity.ACCELERATION, _FOOT_M),
    "g": Unit(Quantity.ACCELERATION, _STANDARD_GRAVITY_MPS2),
    # length
    "m": Unit(Quantity.LENGTH, 1.0),
    "cm": Unit(Quantity.LENGTH, 0.01),
    "ft": Unit(Quantity.LENGTH, _FOOT_M),
    # angle
    "rad": Unit(Quantity.ANGLE, 1.0),
    "deg": Unit(Quantity.ANGLE, math.pi / 180.0),
    # angular rate (yaw rate)
    "rad/s": Unit(Quantity.ANGULAR_RATE, 1.0),
    "deg/s": Unit(Quantity.ANGULAR_RATE, math.pi / 180.0),
}


def units_of(quantity: Quantity, names: tuple[str, ...] | None = None) -> dict[str, float]:
    """``{unit: value of 1 SI unit in it}`` for one quantity (optionally only ``names``)."""
    return {name: 1.0 / unit.to_si for name, unit in UNITS.items()
            if unit.quantity is quantity and (names is None or name in names)}
