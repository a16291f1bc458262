"""Exceptions raised by sensor fusion.

Every message names the offending field and, where known, the message or input it came
from, so one line in a log says what to fix.
"""

from __future__ import annotations

from carma.core.errors import CarmaError, ConfigError

__all__ = ["SensorFusionError", "UnitError", "FusionInputError", "FusionConfigError"]


class SensorFusionError(CarmaError):
    """Base of the errors sensor fusion raises."""


class UnitError(SensorFusionError):
    """A unit string is unknown or measures the wrong kind of quantity."""


class FusionInputError(SensorFusionError):
    """A measurement is malformed: not finite, negative variance, out of range."""


class FusionConfigError(SensorFusionError, ConfigError):
    """A tracker or estimator parameter is out of range."""
