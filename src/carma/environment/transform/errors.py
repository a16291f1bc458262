"""Errors of the transform tree.  Lookup failures carry the service's error code."""

from __future__ import annotations

from carma.core.errors import CarmaError

NO_ERROR = 0
NO_TRANSFORM_EXISTS = 1
COULD_NOT_EXTRAPOLATE = 2


class TransformError(CarmaError):
    """A transform could not be stored or looked up."""

    code: int = NO_TRANSFORM_EXISTS


class InvalidTransform(TransformError):
    """A transform given to the tree is malformed (bad quaternion, cycle, empty frame name)."""


class NoTransformExists(TransformError):
    """A frame is unknown, or the two frames are not connected in the tree."""

    code = NO_TRANSFORM_EXISTS


class CouldNotExtrapolate(TransformError):
    """The requested time is outside the times buffered for some link of the chain."""

    code = COULD_NOT_EXTRAPOLATE
