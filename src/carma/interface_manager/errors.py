"""Errors raised by the interface manager."""

from __future__ import annotations

from carma.core.errors import CarmaError, ConfigError

__all__ = ["InterfaceManagerError", "InterfaceManagerConfigError"]


class InterfaceManagerError(CarmaError):
    """Base of every error raised by :mod:`carma.interface_manager`."""


class InterfaceManagerConfigError(InterfaceManagerError, ConfigError):
    """A parameter of the interface manager is wrong; the message names key and reason."""
