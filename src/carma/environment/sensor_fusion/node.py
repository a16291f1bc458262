"""The sensor fusion node: ``sensor_fusion`` in ``/<vehicle>/environment``.

Subscribes to the position, CAN and radar drivers and to decoded inbound BSMs
(``carma_msgs/BSM`` on ``bsm_inbound``, timed by their ``secMark``); publishes
``carma_msgs/HostState`` on ``host_state`` (every ``publish_period_s`` and on each GNSS
fix) and ``carma_msgs/ExternalObjectList`` on ``tracked_objects`` (every
``publish_period_s``), both in the map frame: ENU at the map origin parameter, or at the
first GNSS fix when the origin is not given.

BSMs of senders farther than ``v2x_track_range_m`` from the host are dropped before any
other work (see :class:`SensorFusionParams`); they are counted in ``out_of_range_bsms``.

A malformed input message is dropped with a one-line warning (at most one per kind every
``warn_interval_s``); it never stops the node.  The host position filter's parameters are
the ``host`` section (:class:`~carma.environment.sensor_fusion.host_filter.HostEstimatorConfig`);
a re-initialisation of the position at a GNSS fix is logged as a warning.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from carma import msgs
from carma.core.node import Node
from carma.environment.geometry.geodesy import GeoPoint
from carma.environment.sensor_fusion.errors import FusionInputError, SensorFusionError
from carma.environment.sensor_fusion.host_state import (
    HostEstimate,
    HostEstimatorConfig,
    HostStateEstimator,
)
from carma.environment.sensor_fusion.inputs import (
    BsmReport,
    CanReading,
    GnssReading,
    RadarMount,
    RadarScan,
    stamp_to_s,
)
from carma.environment.sensor_fusion.measurement import (
    V2xNoise,
    V2xObservation,
    metres_per_degree,
    v2x_observation_at,
)
from carma.environment.sensor_fusion.tracker import (
    MultiObjectTracker,
    TrackedObject,
    TrackerConfig,
)
from carma.msgs import carma_msgs, topics

__all__ = ["SensorFusionNode", "SensorFusionParams", "bsm_report_from_msg", "bsm_state_time_s",
           "host_state_msg", "external_object_msg"]

MAP_FRAME_ID = "map"


@dataclass
class SensorFusionParams:
    """Parameters of :class:`SensorFusionNode` (topics relative to the node's namespace
    unless absolute; empty driver topics default to ``/<vehicle>/drivers/...``)."""

    map_origin_latitude_deg: float | None = field(default=None, metadata={"min": -90.0, "max": 90.0})
    map_origin_longitude_deg: float | None = field(default=None, metadata={"min": -180.0, "max": 180.0})
    map_origin_altitude_m: float = 0.0
    radar_mount_x_m: float = field(default=2.0, metadata={"unit": "m", "help": "from base_link"})
    radar_mount_y_m: float = field(default=0.0, metadata={"unit": "m"})
    radar_mount_yaw_rad: float = field(default=0.0, metadata={"unit": "rad"})
    publish_period_s: float = field(default=0.1, metadata={"min": 1e-3, "unit": "s"})
    publish_tentative: bool = False
    warn_interval_s: float = field(default=5.0, metadata={"min": 0.0, "unit": "s"})
    gnss_topic: str = ""
    can_topic: str = ""
    radar_topic: str = ""
    bsm_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})
    max_bsm_latency_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s",
                                     "help": "secMark older than this: use the reception time"})
    #: BSMs of senders farther than this from the host are not tracked.  What reads the
    #: object list acts within about 250 m: the ACC's reach (the gap at which it starts
    #: to close on a stopped vehicle: 5 m + 1.2 s x 35 m/s + (35 m/s)^2 / (2 x 3 m/s^2)
    #: = 251 m for a car at 35 m/s), the forward-collision guard (its braking distance,
    #: well inside that), lane-change conflicts (seconds of relative motion: tens of
    #: metres) and the leader choice (the nearest object ahead in lane); the radar
    #: sees 150 m.  300 m adds a margin.  The simulated DSRC radio reaches 300 m, so
    #: in simulation this cuts almost nothing; a real radio (C-V2X: up to about 1 km)
    #: hears far more senders than anything reads, and each costs a filter update.
    #: ``.inf`` tracks every sender (raise it for slower-braking vehicles: a truck at
    #: 2 m/s^2 and 35 m/s reaches 353 m).
    v2x_track_range_m: float = field(default=300.0, metadata={
        "min": 0.0, "unit": "m", "help": "BSM senders farther from the host are not tracked (.inf: all)"})
    host_state_topic: str = field(default="", metadata={"help": "empty: the topic table's"})
    tracked_objects_topic: str = field(default="", metadata={"help": "empty: the topic table's"})
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    host: HostEstimatorConfig = field(default_factory=HostEstimatorConfig)
    v2x_noise: V2xNoise = field(default_factory=V2xNoise)

    def __post_init__(self) -> None:
        if (self.map_origin_latitude_deg is None) != (self.map_origin_longitude_deg is None):
            raise ValueError("map_origin_latitude_deg and map_origin_longitude_deg: give both or neither")
        if not (isinstance(self.v2x_track_range_m, (int, float)) and self.v2x_track_range_m > 0.0):
            raise ValueError(f"v2x_track_range_m: must be a distance > 0 m (.inf: no limit), "
                             f"got {self.v2x_track_range_m!r}")


def bsm_state_time_s(received_s: float, sec_mark_ms: int, max_latency_s: float = 1.0) -> float:
    """The time a BSM's state refers to, from its reception time and ``secMark``.

    ``secMark`` is milliseconds within the UTC minute, so the state time is the latest
    time not after reception whose phase in the minute matches it.  This assumes sender
    and receiver clocks share the minute's phase (GNSS-disciplined clocks, or one
    simulated clock); a latency above ``max_latency_s`` means they do not, and the
    reception time is used instead.
    """
    latency_ms = (round(received_s * 1000.0) - int(sec_mark_ms)) % 60000
    latency_s = latency_ms / 1000.0
    return received_s - latency_s if latency_s <= max_latency_s else received_s


def bsm_report_from_msg(msg: Any, max_latency_s: float = 1.0) -> BsmReport:
    """Adapt a decoded ``carma_msgs/BSM`` into a :class:`BsmReport` (unknowns -> ``None``).

    Raises :class:`FusionInputError` when the BSM has no position.
    """
    bsm_id = str(msg.temporary_id)
    if not msg.position_known:
        raise FusionInputError(f"BSM[{bsm_id}]: position unknown")
    received_s = stamp_to_s(msg.header.stamp)
    stamp_s = (bsm_state_time_s(received_s, msg.sec_mark_ms, max_latency_s)
               if msg.sec_mark_known else received_s)

    m = msg
    ellipse = m.semi_major_known and m.semi_minor_known
    size = m.size_known
    return BsmReport(
        bsm_id=bsm_id, stamp_s=stamp_s,
        latitude_deg=float(m.latitude_deg), longitude_deg=float(m.longitude_deg),
        elevation_m=float(m.elevation_m) if m.elevation_known else None,
        speed_mps=float(m.speed_mps) if m.speed_known else None,
        heading_deg=float(m.heading_deg) if m.heading_known else None,
        accel_mps2=float(m.accel_long_mps2) if m.accel_long_known else None,
        length_m=float(m.length_m) if size else None,
        width_m=float(m.width_m) if size else None,
        position_semi_major_m=float(m.semi_major_m) if ellipse else None,
        position_semi_minor_m=float(m.semi_minor_m) if ellipse else None,
        position_orientation_deg=(float(m.orientation_deg) if ellipse and m.orientation_known
                                  else None),
    )


#: Every field of a ``carma_msgs/BSM`` that :func:`bsm_report_from_msg` reads except the
#: reception stamp and ``secMark`` (which give each receiver its own state time).
_BSM_CONTENT_FIELDS = (
    "temporary_id", "position_known", "latitude_deg", "longitude_deg", "elevation_known", "elevation_m",
    "speed_known", "speed_mps", "heading_known", "heading_deg", "accel_long_known", "accel_long_mps2",
    "size_known", "length_m", "width_m", "semi_major_known", "semi_minor_known", "semi_major_m",
    "semi_minor_m", "orientation_known", "orientation_deg",
)
_bsm_content = operator.attrgetter(*_BSM_CONTENT_FIELDS)


class _PlacedBsms:
    """What a BSM's content became in one map frame under one noise model, shared by
    every fusion node of the process.

    Every vehicle in radio range receives each BSM (twenty vehicles: each payload up to
    nineteen times, within the radio's jitter of each other), and all that a receiver's
    own reception changes is the state time (from its reception stamp and ``secMark``).
    The first receiver validates the report, converts its position to the map frame and
    builds the measurement; the others with the same map origin and noise take the result
    (:meth:`SensorFusionNode.on_bsm`) -- the same floats, since the same function of the
    same values made them.  Only reports that passed validation are kept, so every error
    is still raised, worded and counted per receiver.  Bounded: the oldest entry goes
    first (a broadcast is only useful within its latency of the first reception: 1024
    entries hold five seconds of twenty senders at 10 Hz, about 1.3 MB); a ``limit`` of
    0 keeps nothing.
    """

    __slots__ = ("limit", "_entries", "hits", "misses")

    def __init__(self, limit: int = 1024) -> None:
        self.limit = limit
        self._entries: dict[tuple, tuple] = {}
        self.hits = 0
        self.misses = 0

    def get(self, key: tuple) -> tuple | None:
        entry = self._entries.get(key)
        if entry is None:
            self.misses += 1
        else:
            self.hits += 1
        return entry

    def put(self, key: tuple, entry: tuple) -> None:
        if self.limit <= 0:
            return                           # sharing off
        entries = self._entries
        if len(entries) >= self.limit:
            del entries[next(iter(entries))]
        entries[key] = entry

    def clear(self) -> None:
        self._entries.clear()


#: The process's shared cache of placed BSM contents (see :class:`_PlacedBsms`).
PLACED_BSMS = _PlacedBsms()


class SensorFusionNode(Node):
    """Fuses GNSS, CAN, radar and BSMs into the host state and a tracked-object list."""

    Params = SensorFusionParams

    def on_configure(self) -> None:
        p: SensorFusionParams = self.params
        origin = None
        if p.map_origin_latitude_deg is not None and p.map_origin_longitude_deg is not None:
            origin = GeoPoint(p.map_origin_latitude_deg, p.map_origin_longitude_deg,
                              p.map_origin_altitude_m)
        self.host = HostStateEstimator(p.host, map_origin=origin)
        self.tracker = MultiObjectTracker(p.tracker)
        self.mount = RadarMount(p.radar_mount_x_m, p.radar_mount_y_m, p.radar_mount_yaw_rad)
        self.dropped: dict[str, int] = {}
        self._last_warn_s: dict[str, float] = {}
        self.out_of_range_bsms = 0
        # the host's latitude, longitude and metres per degree there, from the last valid
        # host state: the BSM range check's reference (see _beyond_range)
        self._range_ref: tuple[float, float, float, float] | None = None
        self._range2_m2 = p.v2x_track_range_m ** 2
        # (map frame, the PLACED_BSMS key part of this node's frame and noise model)
        self._placement: tuple[Any, tuple] | None = None

        ns = self.vehicle_ns
        self.host_pub = self.create_publisher(carma_msgs.HostState, topics.resolve(topics.HOST_STATE, ns,
                                                                                   p.host_state_topic))
        self.objects_pub = self.create_publisher(carma_msgs.ExternalObjectList,
                                                 topics.resolve(topics.TRACKED_OBJECTS, ns, p.tracked_objects_topic))
        self.create_subscription(carma_msgs.GnssFix, topics.resolve(topics.GNSS_FIX, ns, p.gnss_topic), self.on_gnss)
        self.create_subscription(carma_msgs.CanVehicleData, topics.resolve(topics.CAN_VEHICLE_DATA, ns, p.can_topic),
                                 self.on_can)
        self.create_subscription(carma_msgs.RadarObjectList, topics.resolve(topics.RADAR_OBJECTS, ns, p.radar_topic),
                                 self.on_radar)
        self.create_subscription(carma_msgs.BSM, topics.resolve(topics.BSM_INBOUND, ns, p.bsm_topic), self.on_bsm)
        self.create_timer(p.publish_period_s, self.tick)

    # ----------------------------------------------------------------- inputs
    def _drop(self, kind: str, reason: str) -> None:
        self.dropped[kind] = self.dropped.get(kind, 0) + 1
        now = self.now()
        last = self._last_warn_s.get(kind)
        if last is None or now - last >= self.params.warn_interval_s:
            self._last_warn_s[kind] = now
            self.log.warn(f"dropped {kind} input ({self.dropped[kind]} so far): {reason}")

    def on_gnss(self, msg: Any) -> None:
        resets = self.host.stats.position_resets
        try:
            self.host.update_gnss(GnssReading.from_msg(msg))
        except SensorFusionError as exc:
            self._drop("gnss", str(exc))
            return
        if self.host.stats.position_resets > resets:
            self.log.warn(f"GNSS fix outside the position gate after "
                          f"{self.params.host.position_reset_after_s:g} s without an accepted "
                          f"fix: position re-initialised at the fix "
                          f"({self.host.stats.position_resets} so far)")
        if msg.status == carma_msgs.GnssFix.STATUS_FIX:
            self.publish_host_state(self.now())

    def on_can(self, msg: Any) -> None:
        try:
            self.host.update_can(CanReading.from_msg(msg))
        except SensorFusionError as exc:
            self._drop("can", str(exc))

    def on_radar(self, msg: Any) -> None:
        try:
            scan = RadarScan.from_msg(msg)
            scan.validate()
        except SensorFusionError as exc:
            self._drop("radar", str(exc))
            return
        pose = self.host.pose(scan.stamp_s)
        if pose is None:
            self._drop("radar", "no valid host position and speed yet to place detections")
            return
        try:
            self.tracker.update_radar(scan, pose, self.mount, validated=True)
        except SensorFusionError as exc:
            self._drop("radar", str(exc))

    def on_bsm(self, msg: Any) -> None:
        # A content another receiver of this process already placed in the same map frame
        # under the same noise model: only the state time is this node's (see _PlacedBsms).
        frame = self.host.frame
        if frame is not None:
            placement = self._placement
            if placement is None or placement[0] is not frame:
                o, n = frame.origin, self.params.v2x_noise
                placement = self._placement = (frame, (o.latitude_deg, o.longitude_deg, o.altitude_m,
                                                       n.position_std_m, n.speed_std_mps, n.heading_std_deg))
            key: tuple | None = (_bsm_content(msg), placement[1])
            try:
                placed = PLACED_BSMS.get(key)
            except TypeError:                # a field holds something unhashable: no sharing
                placed = key = None
            if placed is not None:
                self._fuse_placed(msg, placed)
                return
        else:
            key = None
        try:
            report = bsm_report_from_msg(msg, self.params.max_bsm_latency_s)
        except SensorFusionError as exc:
            self._drop("bsm", str(exc))
            return
        obs = self.on_bsm_report(report)
        if obs is not None and key is not None:
            PLACED_BSMS.put(key, (report.latitude_deg, report.longitude_deg, obs))

    def _fuse_placed(self, msg: Any, placed: tuple) -> None:
        """:meth:`on_bsm_report` of a BSM whose content was validated and placed before."""
        lat, lon, template = placed
        if self._beyond_range_at(lat, lon):
            self.out_of_range_bsms += 1
            return
        received_s = stamp_to_s(msg.header.stamp)
        stamp_s = (bsm_state_time_s(received_s, msg.sec_mark_ms, self.params.max_bsm_latency_s)
                   if msg.sec_mark_known else received_s)
        if not math.isfinite(stamp_s):       # what validation would say: the full path says it
            self.on_bsm_report(bsm_report_from_msg(msg, self.params.max_bsm_latency_s))
            return
        t = template
        try:
            self.tracker.update_v2x(V2xObservation(
                t.bsm_id, float(stamp_s), t.position_xy, t.position_covariance, t.velocity_xy,
                t.velocity_covariance, t.heading_deg, t.length_m, t.width_m, t.object_class, t.accel_mps2))
        except SensorFusionError as exc:
            self._drop("bsm", str(exc))

    def on_bsm_report(self, report: BsmReport) -> V2xObservation | None:
        """Fuse one decoded BSM (the subscription calls this; so may tests and adapters).

        Returns the measurement it fused (validated and placed in the map frame), or None
        when the report was dropped before (no map frame, out of range, invalid)."""
        frame = self.host.frame
        if frame is None:
            self._drop("bsm", "no map origin yet (no origin parameter and no GNSS fix)")
            return None
        if self._beyond_range(report):
            self.out_of_range_bsms += 1
            return None
        obs = None
        try:
            report.validate()
            east, north, _ = frame.to_enu(report.latitude_deg, report.longitude_deg,
                                          report.elevation_m if report.elevation_m is not None
                                          else frame.origin.altitude_m)
            obs = v2x_observation_at(report, float(east), float(north), self.params.v2x_noise)
            self.tracker.update_v2x(obs)
        except SensorFusionError as exc:
            self._drop("bsm", str(exc))
        return obs

    def _beyond_range(self, report: BsmReport) -> bool:
        """True when the sender is farther than ``v2x_track_range_m`` from the host.

        The distance is taken on the plane tangent at the host's last published position
        (metres per degree of latitude and longitude there): within a few hundred metres
        that is the map-frame distance to a few millimetres, and it costs four
        multiplications, no conversion.  The host moves at most one publish period
        between reference updates (3.5 m at 35 m/s).  Without a valid host position, or a
        BSM position that is not a number, nothing is dropped here (validation decides).
        """
        return self._beyond_range_at(report.latitude_deg, report.longitude_deg)

    def _beyond_range_at(self, lat: Any, lon: Any) -> bool:
        ref = self._range_ref
        if ref is None:
            return False
        if type(lat) is not float or type(lon) is not float:
            return False
        lat0, lon0, k_north, k_east = ref
        d_north = (lat - lat0) * k_north
        d_lon = lon - lon0
        if d_lon > 180.0:
            d_lon -= 360.0
        elif d_lon < -180.0:
            d_lon += 360.0
        d_east = d_lon * k_east
        return d_north * d_north + d_east * d_east > self._range2_m2

    # ----------------------------------------------------------------- outputs
    def tick(self) -> None:
        now = self.now()
        self.publish_host_state(now)
        self.publish_objects(now)

    def publish_host_state(self, now: float) -> None:
        est = self.host.estimate(now)
        if est.position_valid and math.isfinite(self.params.v2x_track_range_m):
            self._range_ref = (est.latitude_deg, est.longitude_deg,
                               *metres_per_degree(est.latitude_deg))
        self.host_pub.publish(host_state_msg(est))

    def publish_objects(self, now: float) -> None:
        objects = self.tracker.objects(now, include_tentative=self.params.publish_tentative)
        self.objects_pub.publish(carma_msgs.ExternalObjectList(
            header=msgs.header(now, MAP_FRAME_ID),
            objects=[external_object_msg(o) for o in objects],
        ))


def _finite_or_zero(value: float) -> float:
    return float(value) if math.isfinite(value) else 0.0


def host_state_msg(est: HostEstimate) -> Any:
    """``carma_msgs/HostState`` from an estimate; unknown variances are published as 0 with
    the matching ``*_valid`` flag false."""
    isfinite = math.isfinite
    cov = np.array([v if isfinite(v) else 0.0 for v in est.position_covariance.reshape(9).tolist()])
    return carma_msgs.HostState(
        header=msgs.header(est.stamp_s, MAP_FRAME_ID),
        latitude_deg=est.latitude_deg, longitude_deg=est.longitude_deg, altitude_m=est.altitude_m,
        position_covariance=cov,
        heading_deg=est.heading_deg, heading_variance_deg2=est.heading_variance_deg2,
        speed_mps=est.speed_mps, speed_variance=_finite_or_zero(est.speed_variance),
        accel_mps2=est.accel_mps2, yaw_rate_rps=est.yaw_rate_rps, x_m=est.x_m, y_m=est.y_m,
        position_valid=est.position_valid, speed_valid=est.speed_valid,
    )


def external_object_msg(obj: TrackedObject) -> Any:
    """``carma_msgs/ExternalObject`` from a tracker snapshot (its covariance is a
    read-only view of the snapshot's: no copy)."""
    cov = obj.covariance
    if not (isinstance(cov, np.ndarray) and cov.dtype == np.float64 and not cov.flags.writeable):
        cov = np.array(cov, dtype=float)       # a snapshot made elsewhere: copy it
    return carma_msgs.ExternalObject(
        id=obj.id, bsm_id=obj.bsm_id, static_id="", sources=obj.sources,
        object_class=obj.object_class, x_m=obj.x_m, y_m=obj.y_m, vx_mps=obj.vx_mps,
        vy_mps=obj.vy_mps, covariance=cov.reshape(16),
        length_m=obj.length_m, width_m=obj.width_m, heading_deg=obj.heading_deg,
        speed_mps=obj.speed_mps, confidence=obj.confidence, last_update_s=obj.last_update_s,
    )
