"""Errors raised by the drivers layer.

Device I/O problems inside a running driver are *not* raised to the caller: the driver
base turns them into a FAULT status (a missing device never stops higher layers).  These
exceptions are for the places where a caller asked for something that cannot be done:
an unknown driver name, a driver that fails to import, a bad driver parameter.
"""

from __future__ import annotations

from carma.core.errors import CarmaError, ConfigError

__all__ = [
    "DriverError",
    "UnknownDriverError",
    "DriverLoadError",
    "DriverConfigError",
    "DeviceError",
]


class DriverError(CarmaError):
    """Base of every error raised by :mod:`carma.drivers`."""


class UnknownDriverError(DriverError):
    """No driver of that name is built in or registered through an entry point."""


class DriverLoadError(DriverError):
    """A registered driver could not be imported or is not a driver class.

    ``name`` is the registry name, ``target`` the ``"module:Class"`` it points at.
    """

    def __init__(self, name: str, target: str, reason: str) -> None:
        super().__init__(f"driver {name!r} ({target}) failed to load: {reason}")
        self.name = name
        self.target = target
        self.reason = reason


class DriverConfigError(DriverError, ConfigError):
    """A driver parameter is missing or out of range; the message names driver, key and reason."""


class DeviceError(DriverError):
    """Raised by a driver's device I/O when the device is absent or misbehaves.

    The driver base catches it and reports FAULT with the message; drivers raise it from
    their POST and I/O hooks instead of inventing their own status handling.
    """
