"""The Transform Server node: ``transform_server`` in ``/<vehicle>``.

Listens to ``tf`` and ``tf_static`` (tf2_msgs/TFMessage) and answers
``lookup_transform`` (carma_msgs/LookupTransform) with NO_ERROR, NO_TRANSFORM_EXISTS or
COULD_NOT_EXTRAPOLATE.  A request time of 0 asks for the latest common time.  Malformed
transforms are logged (once per parent/child pair) and dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from carma import msgs
from carma.core.node import Node
from carma.environment.transform.buffer import TransformBuffer
from carma.environment.transform.conversions import deferred_from_msg, from_msg, transform_to_msg
from carma.environment.transform.errors import InvalidTransform
from carma.msgs import carma_msgs, geometry_msgs, tf2_msgs

__all__ = ["TransformServerNode"]


class TransformServerNode(Node):
    """Keeps a :class:`TransformBuffer` fed from the tf topics and serves lookups."""

    @dataclass
    class Params:
        tf_topic: str = "tf"
        tf_static_topic: str = "tf_static"
        cache_time_s: float = field(default=10.0, metadata={"min": 0.01, "unit": "s"})

    def on_configure(self) -> None:
        self.buffer = TransformBuffer(cache_time_s=self.params.cache_time_s)
        self._warned: set[tuple[str, str]] = set()
        self.create_subscription(tf2_msgs.TFMessage, self.params.tf_topic,
                                 lambda m: self._store(m, static=False))
        self.create_subscription(tf2_msgs.TFMessage, self.params.tf_static_topic,
                                 lambda m: self._store(m, static=True))
        self.create_service(carma_msgs.LookupTransform, "lookup_transform", self.handle_lookup)

    def on_cleanup(self) -> None:
        self.buffer.clear()

    def _store(self, message, *, static: bool) -> None:
        # Checked now, converted to numpy on the first lookup that reads it: most samples
        # (the pose at 20 Hz) are never looked up.
        for t in message.transforms:
            try:
                deferred = deferred_from_msg(t)
                if deferred is None:
                    self.buffer.set_transform(from_msg(t), static=static)
                else:
                    self.buffer.set_transform_deferred(*deferred, static=static)
            except InvalidTransform as exc:
                key = (t.header.frame_id, t.child_frame_id)
                if key not in self._warned:
                    self._warned.add(key)
                    self.log.warn(f"transform {key[0]} -> {key[1]} dropped: {exc}")

    def handle_lookup(self, request):
        R = carma_msgs.LookupTransform.Response
        time_s = msgs.to_seconds(request.time)
        result = self.buffer.lookup_result(request.target_frame, request.source_frame,
                                           None if time_s == 0.0 else time_s)
        if not result.ok:
            return R(error_code=result.code, message=result.message)
        return R(error_code=R.NO_ERROR, transform=geometry_msgs.TransformStamped(
            header=msgs.header(result.time_s, request.target_frame),
            child_frame_id=request.source_frame,
            transform=transform_to_msg(result.transform)))
