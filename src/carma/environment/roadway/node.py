"""The roadway node: ``roadway`` in ``/<vehicle>/environment``.

Subscribes ``tracked_objects`` (carma_msgs/ExternalObjectList), ``host_state``
(carma_msgs/HostState) and ``active_route`` (carma_msgs/ActiveRoute, from the route node:
the selected route; in one process the route store's shared route, never a directory load
of its own); publishes ``roadway_obstacles`` (carma_msgs/RoadwayObstacleList) for every
object list while a route is selected.  It also keeps the vehicle's frame tree up to date on
``/<vehicle>/tf`` and ``/<vehicle>/tf_static`` (tf2_msgs/TFMessage)::

    earth (ECEF) -> map (ENU at the map origin)       static
    map -> odom                                       static identity (no odometry drift)
    odom -> base_link                                 every host state (x_m, y_m, heading)
    base_link -> <sensor>                             static, from ``sensor_frames``

Static transforms are re-sent every ``static_period_s`` because topics are not latched.
The map origin is a parameter; if absent it is recovered from the first valid host state
(its lat/lon and map x/y, :func:`recover_map_origin`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from carma import msgs
from carma.core.node import Node
from carma.environment.geometry import GeoPoint, LocalFrame, heading_deg_to_enu_yaw_rad
from carma.environment.roadway.space import HostInRoute, RoadwayModel
from carma.environment.route import RouteError
from carma.environment.route.active import ActiveRouteFollower
from carma.environment.transform import StampedTransform, Transform
from carma.environment.transform.conversions import to_msg
from carma.environment.transform.transform import quaternion_from_yaw
from carma.msgs import carma_msgs, geometry_msgs, tf2_msgs, topics

__all__ = ["RoadwayNode", "planar_pose_msg", "recover_map_origin"]


def recover_map_origin(latitude_deg: float, longitude_deg: float, altitude_m: float,
                       x_m: float, y_m: float, iterations: int = 4) -> GeoPoint:
    """The origin of the ENU map frame in which the point (lat, lon) lies at (x_m, y_m).

    Starts at (-x, -y) in the point's own tangent plane and corrects the residual in the
    guessed frame; each step shrinks the error by about distance / earth radius, so four
    steps are exact to far below a millimetre.  The origin's altitude is the point's.
    """
    host = GeoPoint(latitude_deg, longitude_deg, altitude_m)
    lat, lon, _ = LocalFrame(host).to_geodetic(-x_m, -y_m, 0.0)
    origin = GeoPoint(float(lat), float(lon), altitude_m)
    for _ in range(iterations):
        e, n, _u = LocalFrame(origin).to_enu(latitude_deg, longitude_deg, altitude_m)
        lat, lon, _ = LocalFrame(origin).to_geodetic(float(e) - x_m, float(n) - y_m, 0.0)
        origin = GeoPoint(float(lat), float(lon), altitude_m)
    return origin


def planar_pose_msg(parent: str, child: str, stamp_s: float, x_m: float, y_m: float, yaw_rad: float,
                    z_m: float = 0.0):
    """geometry_msgs/TransformStamped of a planar pose: bit for bit the message
    ``to_msg(StampedTransform(parent, child, stamp_s, Transform.from_planar(x_m, y_m, yaw_rad, z_m)))``.

    Published for every host state, so the quaternion is normalised as ``Transform`` does
    (``q / np.linalg.norm(q)``) without building the validated, read-only ``Transform``
    that only its message is wanted of.  Non-finite values take that path, and its error.
    """
    if not (math.isfinite(x_m) and math.isfinite(y_m) and math.isfinite(yaw_rad) and math.isfinite(z_m)):
        return to_msg(StampedTransform(parent, child, stamp_s, Transform.from_planar(x_m, y_m, yaw_rad, z_m)))
    q = quaternion_from_yaw(yaw_rad)
    q = q / float(np.linalg.norm(q))
    return geometry_msgs.TransformStamped(
        header=msgs.header(stamp_s, parent), child_frame_id=child,
        transform=geometry_msgs.Transform(
            translation=geometry_msgs.Vector3(x=float(x_m), y=float(y_m), z=float(z_m)),
            rotation=geometry_msgs.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))))


class RoadwayNode(Node):
    """Objects in route space and the host's frame tree."""

    @dataclass
    class Params:
        map_origin_latitude_deg: float | None = field(default=None, metadata={"min": -90.0, "max": 90.0})
        map_origin_longitude_deg: float | None = field(default=None, metadata={"min": -180.0, "max": 180.0})
        map_origin_altitude_m: float = 0.0
        host_length_m: float = field(default=4.8, metadata={"min": 0.5, "unit": "m"})
        tracked_objects_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})
        host_state_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})
        active_route_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})
        publish_tf: bool = True
        tf_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})
        tf_static_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})
        static_period_s: float = field(default=1.0, metadata={"min": 0.01, "unit": "s"})
        sensor_frames: dict[str, list[float]] = field(
            default_factory=lambda: {"radar": [2.0, 0.0, 0.5, 0.0], "gnss": [0.0, 0.0, 1.5, 0.0]},
            metadata={"help": "frame -> [x_m, y_m, z_m, yaw_rad] from base_link"})

        def __post_init__(self) -> None:
            if (self.map_origin_latitude_deg is None) != (self.map_origin_longitude_deg is None):
                raise ValueError("map_origin_latitude_deg and map_origin_longitude_deg: give both or neither")
            for name, mount in self.sensor_frames.items():
                if len(mount) != 4 or not all(math.isfinite(float(v)) for v in mount):
                    raise ValueError(f"sensor_frames.{name}: expected [x_m, y_m, z_m, yaw_rad], got {mount}")

    def on_configure(self) -> None:
        p = self.params
        self.active_route = ActiveRouteFollower()
        self.map_frame: LocalFrame | None = None
        if p.map_origin_latitude_deg is not None:
            self.map_frame = LocalFrame(GeoPoint(p.map_origin_latitude_deg, p.map_origin_longitude_deg,
                                                 p.map_origin_altitude_m))
        self.model: RoadwayModel | None = None
        self.host: HostInRoute | None = None
        self.host_state = None
        ns = self.vehicle_ns
        self.pub = self.create_publisher(carma_msgs.RoadwayObstacleList, topics.ROADWAY_OBSTACLES.under(ns))
        self.create_subscription(carma_msgs.ExternalObjectList,
                                 topics.resolve(topics.TRACKED_OBJECTS, ns, p.tracked_objects_topic), self.on_objects)
        self.create_subscription(carma_msgs.HostState, topics.resolve(topics.HOST_STATE, ns, p.host_state_topic),
                                 self.on_host_state)
        self.create_subscription(carma_msgs.ActiveRoute, topics.resolve(topics.ACTIVE_ROUTE, ns, p.active_route_topic),
                                 self.on_active_route)
        if p.publish_tf:
            self.tf_pub = self.create_publisher(tf2_msgs.TFMessage, topics.resolve(topics.TF, ns, p.tf_topic))
            self.tf_static_pub = self.create_publisher(tf2_msgs.TFMessage,
                                                       topics.resolve(topics.TF_STATIC, ns, p.tf_static_topic))
            self.create_timer(p.static_period_s, self.publish_static)

    def on_activate(self) -> None:
        if self.params.publish_tf:
            self.call_later(0.0, self.publish_static)

    # -- frames --------------------------------------------------------------------
    def static_transforms(self) -> list[StampedTransform]:
        now = self.now()
        out = [StampedTransform("map", "odom", now, Transform.identity())]
        if self.map_frame is not None:
            f = self.map_frame
            out.append(StampedTransform("earth", "map", now, Transform.from_matrix(
                f.enu_rotation_to_ecef(), f.enu_to_ecef(0.0, 0.0, 0.0))))
        for name, (x, y, z, yaw) in sorted(self.params.sensor_frames.items()):
            out.append(StampedTransform("base_link", name, now, Transform.from_planar(x, y, yaw, z)))
        return out

    def publish_static(self) -> None:
        if self.params.publish_tf:
            self.tf_static_pub.publish(tf2_msgs.TFMessage(
                transforms=[to_msg(t) for t in self.static_transforms()]))

    def _recover_map_frame(self, msg) -> None:
        origin = recover_map_origin(msg.latitude_deg, msg.longitude_deg, msg.altitude_m, msg.x_m, msg.y_m)
        self.map_frame = LocalFrame(origin)
        self.log.info(f"map origin recovered from host state: "
                      f"{origin.latitude_deg:.8f}, {origin.longitude_deg:.8f}")
        self.model = None
        self.publish_static()

    # -- inputs --------------------------------------------------------------------
    def on_active_route(self, msg) -> None:
        before = self.active_route.route
        try:
            self.active_route.update(msg)
        except RouteError as exc:
            self.log.warn(f"active route not usable: {exc}")
        if self.active_route.route is not before:
            self.model = None
            self.host = None

    def _ensure_model(self) -> RoadwayModel | None:
        route = self.active_route.route
        if self.model is not None or route is None or self.map_frame is None:
            return self.model
        self.model = RoadwayModel(route, self.map_frame)
        if self.host_state is not None:
            self._place_host(self.host_state)
        return self.model

    def on_host_state(self, msg) -> None:
        if not msg.position_valid:
            return
        if self.map_frame is None:
            self._recover_map_frame(msg)
        self.host_state = msg
        stamp_s = msgs.to_seconds(msg.header.stamp)
        if self.params.publish_tf:
            yaw = heading_deg_to_enu_yaw_rad(msg.heading_deg)
            # Height above the map plane from the geodetic altitude (HostState has no z).
            _e, _n, up = self.map_frame.to_enu(msg.latitude_deg, msg.longitude_deg, msg.altitude_m)
            self.tf_pub.publish(tf2_msgs.TFMessage(transforms=[
                planar_pose_msg("odom", "base_link", stamp_s, msg.x_m, msg.y_m, yaw, float(up))]))
        if self._ensure_model() is not None:
            self._place_host(msg)

    def _place_host(self, msg) -> None:
        model = self.model
        hint = self.host.segment_index if self.host is not None else None
        try:
            self.host = model.host(msgs.to_seconds(msg.header.stamp), msg.latitude_deg,
                                   msg.longitude_deg, msg.speed_mps, self.params.host_length_m, hint)
        except RouteError as exc:
            self.log.warn(f"host not placed on route: {exc}")

    def on_objects(self, msg) -> None:
        model = self._ensure_model()
        if model is None:
            return
        stamp_s = msgs.to_seconds(msg.header.stamp)
        placed, errors = model.place_many(msg.objects, stamp_s, self.host)
        for exc in errors:
            self.log.warn(f"object skipped: {exc}")
        placed.sort(key=lambda o: o.downtrack_m)
        out = carma_msgs.RoadwayObstacleList(header=msgs.header(stamp_s, "route"),
                                             route_name=model.route.name)
        host = self.host
        if host is not None:
            out.host_valid = True
            out.host_downtrack_m = host.downtrack_at(stamp_s)
            out.host_crosstrack_m = host.crosstrack_m
            out.host_lane_index = host.lane_index
            out.host_speed_mps = host.speed_mps
            out.host_length_m = host.length_m
        out.obstacles = [carma_msgs.RoadwayObstacle(
            id=o.id, bsm_id=o.bsm_id, static_id=o.static_id, object_class=o.object_class,
            sources=o.sources, connected=o.connected, downtrack_m=o.downtrack_m,
            crosstrack_m=o.crosstrack_m, downtrack_variance_m2=o.downtrack_variance_m2,
            crosstrack_variance_m2=o.crosstrack_variance_m2, lane_index=o.lane_index,
            length_m=o.length_m, width_m=o.width_m, speed_mps=o.speed_mps,
            crosstrack_speed_mps=o.crosstrack_speed_mps,
            relative_downtrack_m=o.relative_downtrack_m, gap_m=o.gap_m) for o in placed]
        self.pub.publish(out)
