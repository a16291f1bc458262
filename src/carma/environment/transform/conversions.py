"""geometry_msgs/TransformStamped <-> :class:`StampedTransform`."""

from __future__ import annotations

from carma import msgs
from carma.environment.transform.transform import StampedTransform, Transform
from carma.msgs import geometry_msgs

__all__ = ["to_msg", "from_msg", "transform_to_msg"]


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
