"""Exception tree of :mod:`carma.guidance`.

Every error names what was wrong and where, in one line.
"""

from __future__ import annotations

from carma.core.errors import CarmaError, ConfigError


class GuidanceError(CarmaError):
    """Base of every error raised on purpose by guidance."""


class ManeuverError(GuidanceError):
    """A maneuver cannot be built or planned as asked (bad speeds, limits, distances)."""


class TrajectoryError(GuidanceError):
    """A maneuver cannot be added to a trajectory (overlap, out of bounds, after a complex one)."""


class TrajectoryVerificationError(TrajectoryError):
    """A finished trajectory failed verification; ``issues`` lists every problem found."""

    def __init__(self, message: str, issues: tuple[object, ...] = ()) -> None:
        super().__init__(message)
        self.issues = issues


class StateTransitionError(GuidanceError):
    """An event is not allowed in the current state of a state machine."""


class PluginError(GuidanceError):
    """A guidance plug-in misbehaved or could not be used."""


class PluginLoadError(PluginError):
    """A plug-in could not be found, imported or instantiated."""


class PluginLifecycleError(PluginError):
    """A plug-in lifecycle event is not allowed in the plug-in's current state."""


class PlanningError(GuidanceError):
    """The arbitrator could not produce a valid trajectory within its attempts."""


class GuidanceConfigError(ConfigError, GuidanceError):
    """A guidance parameter is missing, unknown or out of range."""


__all__ = [
    "GuidanceError",
    "ManeuverError",
    "TrajectoryError",
    "TrajectoryVerificationError",
    "StateTransitionError",
    "PluginError",
    "PluginLoadError",
    "PluginLifecycleError",
    "PlanningError",
    "GuidanceConfigError",
]
