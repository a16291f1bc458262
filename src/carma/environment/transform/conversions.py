"""geometry_msgs/TransformStamped <-> :class:`StampedTransform`."""

from __future__ import annotations

import math
from functools import partial
from typing import Any, Callable

from carma import msgs
from carma.environment.transform.transform import StampedTransform, Transform
from carma.msgs import geometry_msgs

__all__ = ["to_msg", "from_msg", "deferred_from_msg", "transform_to_msg"]


def transform_to_msg(transform: Transform):
    """:class:`Transform` to geometry_msgs/Transform."""
    t, q = transform.translation, transform.rotation
    return geometry_msgs.Transform(
        translation=geometry_msgs.Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
        rotation=geometry_msgs.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def to_msg(stamped: StampedTransform):
    """:class:`StampedTransform` to geometry_msgs/TransformStamped (frame_id = parent)."""
    return geometry_msgs.TransformStamped(
        header=msgs.header(stamped.stamp_s, stamped.parent_frame),
        child_frame_id=stamped.child_frame,
        transform=transform_to_msg(stamped.transform),
    )


def from_msg(msg) -> StampedTransform:
    """geometry_msgs/TransformStamped to :class:`StampedTransform`; raises InvalidTransform."""
    t, q = msg.transform.translation, msg.transform.rotation
    return StampedTransform(
        parent_frame=msg.header.frame_id,
        child_frame=msg.child_frame_id,
        stamp_s=msgs.to_seconds(msg.header.stamp),
        transform=Transform((t.x, t.y, t.z), (q.x, q.y, q.z, q.w)),
    )


#: How far inside :class:`Transform`'s unit-length tolerance (1e-3) a quaternion's norm,
#: summed in Python, must be for :func:`deferred_from_msg` to accept it: numpy's norm of
#: the same four numbers differs from it by a few ulp at most, so inside this margin both
#: decide the same; nearer the bound the message takes the eager path, which decides.
_NORM_MARGIN = 1.0e-9


def deferred_from_msg(msg: Any) -> tuple[str, str, float, Callable[[], Transform]] | None:
    """``(parent_frame, child_frame, stamp_s, make)`` of a geometry_msgs/TransformStamped
    whose numbers :class:`Transform` accepts for sure (seven finite floats, a quaternion
    of unit length well within tolerance), for
    :meth:`~carma.environment.transform.buffer.TransformBuffer.set_transform_deferred`;
    ``make()`` builds exactly what :func:`from_msg` would.  None for anything else:
    :func:`from_msg` then decides (and names the error)."""
    t, q = msg.transform.translation, msg.transform.rotation
    translation = (t.x, t.y, t.z)
    rotation = (q.x, q.y, q.z, q.w)
    isfinite = math.isfinite
    for value in translation + rotation:
        if type(value) is not float or not isfinite(value):
            return None
    qx, qy, qz, qw = rotation
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not abs(norm - 1.0) < 1.0e-3 - _NORM_MARGIN:
        return None
    return (msg.header.frame_id, msg.child_frame_id, msgs.to_seconds(msg.header.stamp),
            partial(Transform, translation, rotation))
