"""Errors of the route package."""

from __future__ import annotations

from pathlib import Path

from carma.core.errors import CarmaError, ConfigError


class RouteError(CarmaError):
    """Base of the route package's errors."""


class RouteFileError(RouteError, ConfigError):
    """A route file is rejected: names the file, the waypoint index (if any) and the reason.

    A file with several problems raises the first one; ``problems`` holds all of them
    (including the first), each itself a RouteFileError.
    """

    def __init__(self, file: str | Path, reason: str, waypoint_index: int | None = None,
                 key: str | None = None) -> None:
        self.file = str(file)
        self.reason = reason
        self.waypoint_index = waypoint_index
        self.key = key
        self.problems: list[RouteFileError] = [self]
        super().__init__(self._format())

    def _format(self) -> str:
        where = [self.file]
        if self.waypoint_index is not None:
            where.append(f"waypoint {self.waypoint_index}")
        if self.key is not None:
            where.append(self.key)
        return ": ".join(where + [self.reason])


class RouteStateError(RouteError):
    """A route request is not allowed in the route worker's current state."""


class RouteNotFound(RouteError):
    """No route with the requested name is loaded."""


class OverrideError(RouteError):
    """An infrastructure override is malformed (bad range, type or expiry)."""


class StartLocationError(RouteError):
    """The route cannot start: the host is not on it (or its position is unknown)."""
