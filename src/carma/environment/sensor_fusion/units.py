"""Unit normalisation: every quantity leaves sensor fusion in SI.

Drivers report quantities in the device's own units (a wheel speed in ft/s, a GNSS speed
in mi/h); :func:`normalise` turns a value and its unit string into SI, and
:func:`normalise_variance` does the same for a variance given in that unit squared.

>>> normalise(10.0, "ft/s", field="CanVehicleData.wheel_speed")
3.048
"""

from __future__ import annotations

import math

from carma.environment.sensor_fusion.errors import FusionInputError, UnitError
from carma.msgs.units import UNITS, Quantity, Unit

__all__ = [
    "Quantity",
    "UNITS",
    "normalise",
    "normalise_variance",
    "require_finite",
    "require_variance",
]

_Unit = Unit


def _lookup(unit: str, field: str, quantity: Quantity | None) -> _Unit:
    if not isinstance(unit, str):
        raise UnitError(f"{field}: unit must be a string, got {type(unit).__name__}")
    entry = UNITS.get(unit.strip())
    if entry is None:
        known = sorted(k for k, u in UNITS.items() if quantity is None or u.quantity is quantity)
        raise UnitError(f"{field}: unknown unit {unit!r} (known: {', '.join(known)})")
    if quantity is not None and entry.quantity is not quantity:
        raise UnitError(
            f"{field}: unit {unit!r} measures {entry.quantity.value}, expected {quantity.value}"
        )
    return entry


def require_finite(value: float, field: str) -> float:
    """Return ``value`` as float, or raise :class:`FusionInputError` naming ``field``."""
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise FusionInputError(f"{field}: not a number ({value!r})") from exc
    if not math.isfinite(number):
        raise FusionInputError(f"{field}: not finite ({number})")
    return number


def require_variance(value: float, field: str, *, allow_zero: bool = False) -> float:
    """Return a finite variance that is > 0 (or >= 0 with ``allow_zero``)."""
    number = require_finite(value, field)
    if number < 0.0 or (number == 0.0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise FusionInputError(f"{field}: variance must be {bound}, got {number}")
    return number


def normalise(value: float, unit: str, *, field: str = "value",
              quantity: Quantity | None = None) -> float:
    """Convert ``value`` given in ``unit`` to SI.

    ``field`` names the input in error messages (e.g. ``"GnssFix.speed_unit"``);
    ``quantity``, when given, rejects a unit of another kind (a speed given in "g").
    Raises :class:`UnitError` for an unknown or mismatched unit and
    :class:`FusionInputError` for a value that is not finite.
    """
    entry = _lookup(unit, field, quantity)
    return require_finite(value, field) * entry.to_si


def normalise_variance(variance: float, unit: str, *, field: str = "variance",
                       quantity: Quantity | None = None, allow_zero: bool = False) -> float:
    """Convert a variance given in ``unit`` squared to SI units squared."""
    entry = _lookup(unit, field, quantity)
    return require_variance(variance, field, allow_zero=allow_zero) * entry.to_si ** 2
