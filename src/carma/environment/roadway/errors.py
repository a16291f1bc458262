"""Errors of the roadway package."""

from __future__ import annotations

from carma.core.errors import CarmaError


class RoadwayError(CarmaError):
    """An object or host state cannot be placed in route space (bad or non-finite input)."""
