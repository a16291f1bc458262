"""Measurement models: radar detections and BSMs as linear measurements in the map frame.

Radar: the polar detection (range, azimuth) is the point of the object's footprint
nearest the sensor (a lead vehicle's rear face, a corner of a car in the next lane).  It
is placed in the map frame through the radar mount and the host pose, then moved to the
object's centre: along the line of sight by the distance from the face the line of sight
enters to the centre of the hypothesised track's footprint.  Where on that face the
return came from is not known (the nearest point of a car seen side-on at 40 m jumps to
a corner with a 3 degree heading change), so the face's extent is added as uncertainty
across the line of sight.  The covariance is the polar noise propagated through the
Jacobian, plus the host's position and yaw uncertainty, the footprint-size uncertainty
along the line of sight and the face extent across it.  The range rate becomes the pseudo-linear measurement
``u . v_object = range_rate + u . v_sensor`` (``u`` the measured line of sight), so the
whole radar measurement ``[x, y, u . v]`` is linear in the state.

V2X: a BSM gives position (lat/lon converted into the map frame) and, when speed and
heading are known, velocity ``speed * (sin h, cos h)`` with its covariance propagated
from speed and heading noise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from carma.environment.geometry.geodesy import LocalFrame
from carma.environment.sensor_fusion.errors import FusionConfigError
from carma.environment.sensor_fusion.inputs import (
    CLASS_VEHICLE,
    BsmReport,
    HostPose,
    RadarDetection,
    RadarMount,
)

__all__ = [
    "MIN_RANGE_STD_M",
    "MIN_AZIMUTH_STD_RAD",
    "MIN_RANGE_RATE_STD_MPS",
    "RadarGeometry",
    "V2xNoise",
    "V2xObservation",
    "radar_geometry",
    "FootprintOffset",
    "center_offset_m",
    "footprint_offset",
    "nearest_point",
    "RadarModel",
    "radar_model",
    "box_radar_model",
    "radar_measurement",
    "box_radar_measurement",
    "v2x_observation",
    "v2x_observation_at",
    "metres_per_degree",
]


MIN_RANGE_STD_M = 0.01
MIN_AZIMUTH_STD_RAD = 1.0e-4
MIN_RANGE_RATE_STD_MPS = 0.01


@dataclass(frozen=True, slots=True)
class RadarGeometry:
    """A radar detection placed in the map frame, before the centre offset.

    ``reflection_xy`` is the measured reflecting point, ``los_unit`` the line of sight
    from the sensor to it, ``position_covariance`` its 2x2 covariance (polar noise,
    host position and yaw; rows), ``los_speed_mps`` the object's velocity along the line
    of sight (range rate plus the sensor's own velocity along it) with variance
    ``los_speed_variance``.  Vectors and matrices are tuples of floats: each detection is
    used one pair at a time, where numpy's per-call cost would dominate.
    """

    detection: RadarDetection
    sensor_xy: tuple[float, float]
    reflection_xy: tuple[float, float]
    los_unit: tuple[float, float]
    range_m: float
    azimuth_variance: float
    position_covariance: tuple[tuple[float, float], tuple[float, float]]
    los_speed_mps: float
    los_speed_variance: float
    sensor_velocity: tuple[float, float]


def radar_geometry(det: RadarDetection, host: HostPose, mount: RadarMount) -> RadarGeometry:
    """Place one detection in the map frame (see the module docstring)."""
    c, s = math.cos(host.yaw_rad), math.sin(host.yaw_rad)
    mx, my = c * mount.x_m - s * mount.y_m, s * mount.x_m + c * mount.y_m   # mount, map axes
    sx, sy = host.x_m + mx, host.y_m + my
    bearing = host.yaw_rad + mount.yaw_rad + det.azimuth_rad
    u0, u1 = math.cos(bearing), math.sin(bearing)
    rng = det.range_m
    rx, ry = sx + rng * u0, sy + rng * u1

    range_var = max(det.range_variance, MIN_RANGE_STD_M ** 2)
    azimuth_var = max(det.azimuth_variance, MIN_AZIMUTH_STD_RAD ** 2)
    range_rate_var = max(det.range_rate_variance, MIN_RANGE_RATE_STD_MPS ** 2)
    across_var = rng * rng * azimuth_var
    # polar noise along (u) and across (n = (-u1, u0)) the line of sight, the host's
    # position, and its yaw error swinging the point about base_link (lever ⟂ (-ly, lx))
    (h00, h01), (h10, h11) = host.position_covariance.tolist()
    lx, ly = rx - host.x_m, ry - host.y_m
    yaw_var = host.yaw_variance_rad2
    c00 = range_var * (u0 * u0) + across_var * (u1 * u1) + h00 + yaw_var * (ly * ly)
    c01 = (range_var - across_var) * (u0 * u1) + 0.5 * (h01 + h10) - yaw_var * (ly * lx)
    c11 = range_var * (u1 * u1) + across_var * (u0 * u0) + h11 + yaw_var * (lx * lx)

    speed = host.speed_mps
    vx, vy = speed * c - host.yaw_rate_rps * my, speed * s + host.yaw_rate_rps * mx
    along = u0 * c + u1 * s                 # the line of sight on the host's heading ...
    side = u1 * c - u0 * s                  # ... and across it
    los_speed = det.range_rate_mps + (u0 * vx + u1 * vy)
    los_var = range_rate_var + (host.speed_variance * (along * along)
                                + speed * speed * host.yaw_variance_rad2 * (side * side))
    return RadarGeometry(
        detection=det, sensor_xy=(sx, sy), reflection_xy=(rx, ry), los_unit=(u0, u1),
        range_m=rng, azimuth_variance=azimuth_var, position_covariance=((c00, c01), (c01, c11)),
        los_speed_mps=los_speed, los_speed_variance=los_var, sensor_velocity=(vx, vy),
    )


def nearest_point(sensor_xy: np.ndarray, centre_xy: np.ndarray, yaw_rad: float,
                  length_m: float, width_m: float) -> np.ndarray:
    """The point of a box footprint (centre, yaw, length, width) nearest the sensor."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    axis_along = np.array([c, s])
    axis_across = np.array([-s, c])
    rel = sensor_xy - centre_xy
    along = min(max(float(axis_along @ rel), -0.5 * length_m), 0.5 * length_m)
    across = min(max(float(axis_across @ rel), -0.5 * width_m), 0.5 * width_m)
    return centre_xy + along * axis_along + across * axis_across


@dataclass(frozen=True, slots=True)
class FootprintOffset:
    """Where a radar return sits on a box footprint, seen along the line of sight.

    ``offset_m`` is the distance from the face the line of sight through the centre
    enters to the centre; ``face_half_m`` is half the length of that face.  The
    return may come from anywhere on the visible face (the nearest point moves along it
    with small heading changes), so the face adds ``face_half_m^2 / 3`` of variance
    across the line of sight.
    """

    offset_m: float
    face_half_m: float


def footprint_offset(los_unit: np.ndarray, object_yaw_rad: float, length_m: float,
                     width_m: float) -> FootprintOffset:
    """The :class:`FootprintOffset` of a box seen along ``los_unit``."""
    if length_m <= 0.0 and width_m <= 0.0:
        return FootprintOffset(0.0, 0.0)
    rel = float(math.atan2(los_unit[1], los_unit[0]) - object_yaw_rad)
    c, s = abs(math.cos(rel)), abs(math.sin(rel))
    half_l, half_w = 0.5 * length_m, 0.5 * width_m
    through_end = half_l / c if c > 1e-9 else math.inf     # enters the front or rear face
    through_side = half_w / s if s > 1e-9 else math.inf    # enters a side
    if through_end <= through_side:
        return FootprintOffset(float(through_end), half_w)
    return FootprintOffset(float(through_side), half_l)


def center_offset_m(los_unit: np.ndarray, object_yaw_rad: float, length_m: float,
                    width_m: float) -> float:
    """Distance from a box's centre to its boundary along the line of sight ``los_unit``."""
    return footprint_offset(los_unit, object_yaw_rad, length_m, width_m).offset_m


RadarModel = tuple[tuple[float, float, float], tuple[tuple[float, float, float], ...]]
"""``(z, R)`` of a radar measurement ``[x, y, u . v]``: the values and the 3x3 covariance rows."""


def radar_model(geom: RadarGeometry, footprint: FootprintOffset, offset_std_m: float) -> RadarModel:
    """``(z, R)`` of the radar measurement ``[x, y, u . v]`` of the object's centre.

    The centre is the reflecting point moved ``footprint.offset_m`` along the line of
    sight (uncertain by ``offset_std_m``), with the visible face's extent as extra
    uncertainty across the line of sight.
    """
    u0, u1 = geom.los_unit
    rx, ry = geom.reflection_xy
    off = footprint.offset_m
    var_u = offset_std_m ** 2
    var_n = footprint.face_half_m ** 2 / 3.0
    (c00, c01), (_, c11) = geom.position_covariance
    return _with_range_rate(geom, rx + off * u0, ry + off * u1,
                            c00 + var_u * (u0 * u0) + var_n * (u1 * u1),
                            c01 + (var_u - var_n) * (u0 * u1),
                            c11 + var_u * (u1 * u1) + var_n * (u0 * u0))


def _with_range_rate(geom: RadarGeometry, cx: float, cy: float, r00: float, r01: float,
                     r11: float) -> RadarModel:
    """``(z, R)`` of a centre position (covariance entries ``r``) plus the range rate
    along the line of sight."""
    return ((cx, cy, geom.los_speed_mps),
            ((r00, r01, 0.0), (r01, r11, 0.0), (0.0, 0.0, geom.los_speed_variance)))


def box_radar_model(geom: RadarGeometry, sensor_rel_x_m: float, sensor_rel_y_m: float,
                    object_yaw_rad: float, length_m: float, width_m: float, size_std_m: float
                    ) -> RadarModel:
    """``(z, R)`` of ``geom`` as a measurement of the centre of a box footprint.

    The return is the point of the box nearest the sensor.  On each of the box's axes
    (along, across) the sensor is either outside the box's extent -- then the return lies
    on that face and the centre is half the extent further (uncertain by ``size_std_m``) --
    or inside it -- then the return has the sensor's own coordinate on that axis and the
    centre is anywhere within half the extent of it (uniform: variance ``half^2 / 3``).
    ``sensor_rel_*`` (the sensor minus the hypothesised centre, map frame) picks the case
    per axis.  A car in the next lane ahead is seen at its near rear corner, so its
    centre is half a length ahead *and half a width further out*; moving the return
    along the line of sight instead puts it half a width too close to the host's lane.
    """
    c, s = math.cos(object_yaw_rad), math.sin(object_yaw_rad)
    q_along = c * sensor_rel_x_m + s * sensor_rel_y_m
    q_across = -s * sensor_rel_x_m + c * sensor_rel_y_m
    std2 = size_std_m * size_std_m
    o0 = v0 = o1 = v1 = 0.0
    half = 0.5 * length_m
    if half > 0.0:
        if abs(q_along) > half:
            o0, v0 = -math.copysign(half, q_along), std2   # centre = return - sign(q) * half
        else:
            v0 = half * half / 3.0
    half = 0.5 * width_m
    if half > 0.0:
        if abs(q_across) > half:
            o1, v1 = -math.copysign(half, q_across), std2
        else:
            v1 = half * half / 3.0
    rx, ry = geom.reflection_xy
    (c00, c01), (_, c11) = geom.position_covariance
    return _with_range_rate(geom, rx + (c * o0 - s * o1), ry + (s * o0 + c * o1),
                            c00 + (c * c * v0 + s * s * v1), c01 + (c * s) * (v0 - v1),
                            c11 + (s * s * v0 + c * c * v1))


def _as_matrices(geom: RadarGeometry, model: RadarModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u0, u1 = geom.los_unit
    h = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, u0, u1]])
    return np.array(model[0]), h, np.array(model[1])


def radar_measurement(geom: RadarGeometry, footprint: FootprintOffset, offset_std_m: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`radar_model` as matrices ``(z, H, R)`` for :mod:`.kalman`."""
    return _as_matrices(geom, radar_model(geom, footprint, offset_std_m))


def box_radar_measurement(geom: RadarGeometry, sensor_rel_centre_xy: Sequence[float],
                          object_yaw_rad: float, length_m: float, width_m: float,
                          size_std_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`box_radar_model` as matrices ``(z, H, R)`` for :mod:`.kalman`."""
    return _as_matrices(geom, box_radar_model(geom, float(sensor_rel_centre_xy[0]),
                                              float(sensor_rel_centre_xy[1]), object_yaw_rad,
                                              length_m, width_m, size_std_m))


@dataclass(frozen=True, slots=True)
class V2xNoise:
    """Noise assumed for BSM contents when the sender gives no accuracy (one sigma)."""

    position_std_m: float = 1.5
    speed_std_mps: float = 0.3
    heading_std_deg: float = 3.0

    def __post_init__(self) -> None:
        for name in ("position_std_m", "speed_std_mps", "heading_std_deg"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise FusionConfigError(f"V2xNoise.{name}: must be a number > 0, got {value!r}")


Matrix2 = tuple[tuple[float, float], tuple[float, float]]


@dataclass(slots=True)
class V2xObservation:
    """A BSM as a map-frame measurement of one neighbour, bound to its temporary id.

    Vectors and 2x2 covariances are tuples of floats (rows); ``np.asarray`` gives the
    matrices.

    Made per BSM and read once by the tracker (not frozen: that costs several
    microseconds per BSM); treat it as read-only.
    """

    bsm_id: str
    stamp_s: float
    position_xy: tuple[float, float]
    position_covariance: Matrix2
    velocity_xy: tuple[float, float] | None
    velocity_covariance: Matrix2 | None
    heading_deg: float | None
    length_m: float
    width_m: float
    object_class: int = CLASS_VEHICLE
    accel_mps2: float | None = None     # longitudinal acceleration (BSM accelSet.long), m/s^2

    def measurement(self) -> tuple[tuple[float, ...], tuple[tuple[float, ...], ...]]:
        """``(z, R)`` of the measurement of the state's first ``len(z)`` components:
        position, plus velocity when known (``R`` block diagonal, as rows)."""
        (a00, a01), (a10, a11) = self.position_covariance
        if self.velocity_xy is None or self.velocity_covariance is None:
            return self.position_xy, ((a00, a01), (a10, a11))
        (b00, b01), (b10, b11) = self.velocity_covariance
        return ((*self.position_xy, *self.velocity_xy),
                ((a00, a01, 0.0, 0.0), (a10, a11, 0.0, 0.0), (0.0, 0.0, b00, b01), (0.0, 0.0, b10, b11)))

    def linear(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(z, H, R)`` as matrices: position, plus velocity when known."""
        z, r = self.measurement()
        return np.array(z), np.eye(4)[:len(z)], np.array(r)


def _two_axis_covariance(var_u: float, u0: float, u1: float, var_n: float) -> Matrix2:
    """``var_u u u^T + var_n n n^T`` for the unit vector ``u = (u0, u1)`` and ``n = (u1, -u0)``."""
    off = (var_u - var_n) * (u0 * u1)
    return ((var_u * (u0 * u0) + var_n * (u1 * u1), off), (off, var_u * (u1 * u1) + var_n * (u0 * u0)))


def v2x_observation(bsm: BsmReport, frame: LocalFrame, noise: V2xNoise) -> V2xObservation:
    """Convert a validated BSM into a map-frame observation."""
    bsm.validate()
    east, north, _ = frame.to_enu(bsm.latitude_deg, bsm.longitude_deg,
                                  bsm.elevation_m if bsm.elevation_m is not None else
                                  frame.origin.altitude_m)
    return v2x_observation_at(bsm, float(east), float(north), noise)


def v2x_observation_at(bsm: BsmReport, east_m: float, north_m: float, noise: V2xNoise
                       ) -> V2xObservation:
    """:func:`v2x_observation` of a validated BSM already placed at ``(east_m, north_m)``."""
    if bsm.position_semi_major_m is not None and bsm.position_semi_minor_m is not None:
        theta = math.radians(bsm.position_orientation_deg or 0.0)
        m0, m1 = math.sin(theta), math.cos(theta)    # heading -> ENU unit vector; minor (m1, -m0)
        pos_cov = _two_axis_covariance(bsm.position_semi_major_m ** 2, m0, m1,
                                       bsm.position_semi_minor_m ** 2)
    else:
        var = noise.position_std_m ** 2
        pos_cov = ((var, 0.0), (0.0, var))

    velocity = vel_cov = None
    if bsm.speed_mps is not None and bsm.heading_deg is not None:
        h = math.radians(bsm.heading_deg)
        a0, a1 = math.sin(h), math.cos(h)            # along; across is (a1, -a0)
        velocity = (bsm.speed_mps * a0, bsm.speed_mps * a1)
        var_speed = noise.speed_std_mps ** 2
        var_across = (bsm.speed_mps * math.radians(noise.heading_std_deg)) ** 2 + var_speed
        vel_cov = _two_axis_covariance(var_speed, a0, a1, var_across)
    return V2xObservation(
        bsm_id=bsm.bsm_id.lower(), stamp_s=float(bsm.stamp_s), position_xy=(east_m, north_m),
        position_covariance=pos_cov, velocity_xy=velocity, velocity_covariance=vel_cov,
        heading_deg=bsm.heading_deg, length_m=bsm.length_m or 0.0, width_m=bsm.width_m or 0.0,
        accel_mps2=bsm.accel_mps2,
    )


_WGS84_A_M = 6378137.0
_WGS84_E2 = 6.69437999014e-3


def metres_per_degree(latitude_deg: float) -> tuple[float, float]:
    """``(north, east)`` metres per degree of latitude and of longitude at ``latitude_deg``
    on the WGS-84 ellipsoid (the meridian and prime-vertical radii of curvature)."""
    phi = math.radians(latitude_deg)
    w2 = 1.0 - _WGS84_E2 * math.sin(phi) ** 2
    per_rad = math.pi / 180.0
    north = _WGS84_A_M * (1.0 - _WGS84_E2) / (w2 * math.sqrt(w2)) * per_rad
    east = _WGS84_A_M / math.sqrt(w2) * math.cos(phi) * per_rad
    return north, east
