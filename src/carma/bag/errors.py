"""Errors of the recording tools."""

from __future__ import annotations

from carma.core.errors import CarmaError

__all__ = ["BagError"]


class BagError(CarmaError):
    """A recording cannot be written or read; the message names the file and the reason."""
