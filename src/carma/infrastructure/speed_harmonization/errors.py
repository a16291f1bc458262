"""Errors of the speed harmonization server."""

from __future__ import annotations

from carma.core.errors import ConfigError
from carma.errors import CarmaError

__all__ = ["SpeedHarmonizationError", "RequestError"]


class SpeedHarmonizationError(ConfigError):
    """The server's configuration (parameters, corridor file) is unusable."""


class RequestError(CarmaError):
    """A client request the server refuses: ``status`` is the HTTP status (4xx) and the
    message names what is wrong.  The service's state is unchanged when it is raised."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = int(status)
