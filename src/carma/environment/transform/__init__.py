"""The Transform Server: a frame tree with time-stamped transforms, as a library and a node.

Library: :class:`TransformBuffer` (store, look up, interpolate).  Node:
:mod:`carma.environment.transform.node` serves ``lookup_transform`` and listens to the
``tf`` / ``tf_static`` topics.
"""

from carma.environment.transform.buffer import LookupResult, TransformBuffer
from carma.environment.transform.errors import (
    COULD_NOT_EXTRAPOLATE,
    NO_ERROR,
    NO_TRANSFORM_EXISTS,
    CouldNotExtrapolate,
    InvalidTransform,
    NoTransformExists,
    TransformError,
)
from carma.environment.transform.transform import (
    StampedTransform,
    Transform,
    quaternion_from_matrix,
    quaternion_from_yaw,
    quaternion_multiply,
    quaternion_to_matrix,
    slerp,
)

__all__ = [
    "COULD_NOT_EXTRAPOLATE",
    "CouldNotExtrapolate",
    "InvalidTransform",
    "LookupResult",
    "NO_ERROR",
    "NO_TRANSFORM_EXISTS",
    "NoTransformExists",
    "StampedTransform",
    "Transform",
    "TransformBuffer",
    "TransformError",
    "quaternion_from_matrix",
    "quaternion_from_yaw",
    "quaternion_multiply",
    "quaternion_to_matrix",
    "slerp",
]
