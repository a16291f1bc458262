"""The simulator's exception tree (all under :class:`carma.core.errors.CarmaError`)."""

from __future__ import annotations

from carma.core.errors import CarmaError, ConfigError

__all__ = ["SimError", "InvalidValueError", "RoadError", "ScenarioError", "RadioError",
           "UnknownVehicleError"]


class SimError(CarmaError):
    """Base of every error raised on purpose by :mod:`carma.sim`."""


class InvalidValueError(SimError, ValueError):
    """A model parameter is out of range (also a ValueError, so config validation reports
    it with the file and key that supplied it)."""


class RoadError(SimError):
    """A road definition is inconsistent, or a lane / position asked for does not exist."""


class ScenarioError(ConfigError, SimError):
    """A scenario file is wrong; the message names the file, the key and the reason."""


class RadioError(InvalidValueError):
    """A radio frame cannot be handled (unknown channel, cellular frame without a target)."""


class UnknownVehicleError(SimError):
    """A vehicle id named in a command or event is not in the world."""
