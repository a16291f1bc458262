"""Errors raised by the geometry library."""

from __future__ import annotations

from carma.core.errors import CarmaError


class GeometryError(CarmaError):
    """Geometry input is malformed (too few points, zero-length segment, non-finite value)."""
