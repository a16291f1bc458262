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
    "radar_measurement",
    "box_radar_measurement",
    "v2x_observation",
]


MIN_RANGE_STD_M = 0.01
MIN_AZIMUTH_STD_RAD = 1.0e-4
MIN_RANGE_RATE_STD_MPS = 0.01


def _rot(yaw_rad: float) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True, slots=True)
class RadarGeometry:
    """A radar detection placed in the map frame, before the centre offset.

    ``reflection_xy`` is the measured reflecting point, ``los_unit`` the line of sight
    from the sensor to it, ``position_covariance`` its 2x2 covariance (polar noise,
    host position and yaw), ``los_speed_mps`` the object's velocity along the line of
    sight (range rate plus the sensor's own velocity along it) with variance
    ``los_speed_variance``.
    """

    detection: RadarDetection
    sensor_xy: np.ndarray
    reflection_xy: np.ndarray
    los_unit: np.ndarray
    range_m: float
    azimuth_variance: float
    position_covariance: np.ndarray
    los_speed_mps: float
    los_speed_variance: float
    sensor_velocity: np.ndarray


def radar_geometry(det: RadarDetection, host: HostPose, mount: RadarMount) -> RadarGeometry:
    """Place one detection in the map frame (see the module docstring)."""
    host_xy = np.array([host.x_m, host.y_m])
    rot_host = _rot(host.yaw_rad)
    mount_xy = np.array([mount.x_m, mount.y_m])
    sensor_xy = host_xy + rot_host @ mount_xy
    bearing = host.yaw_rad + mount.yaw_rad + det.azimuth_rad
    los = np.array([math.cos(bearing), math.sin(bearing)])
    normal = np.array([-los[1], los[0]])
    reflection = sensor_xy + det.range_m * los

    range_var = max(det.range_variance, MIN_RANGE_STD_M ** 2)
    azimuth_var = max(det.azimuth_variance, MIN_AZIMUTH_STD_RAD ** 2)
    range_rate_var = max(det.range_rate_variance, MIN_RANGE_RATE_STD_MPS ** 2)
    polar = (range_var * np.outer(los, los)
             + det.range_m ** 2 * azimuth_var * np.outer(normal, normal))
    lever = reflection - host_xy           # host yaw error swings the point about base_link
    lever_perp = np.array([-lever[1], lever[0]])
    cov = polar + host.position_covariance + host.yaw_variance_rad2 * np.outer(lever_perp, lever_perp)

    heading = np.array([math.cos(host.yaw_rad), math.sin(host.yaw_rad)])
    heading_perp = np.array([-heading[1], heading[0]])
    mount_map = rot_host @ mount_xy
    sensor_vel = (host.speed_mps * heading
                  + host.yaw_rate_rps * np.array([-mount_map[1], mount_map[0]]))
    vel_cov = (host.speed_variance * np.outer(heading, heading)
               + host.speed_mps ** 2 * host.yaw_variance_rad2 * np.outer(heading_perp, heading_perp))
    los_speed = det.range_rate_mps + float(los @ sensor_vel)
    los_var = range_rate_var + float(los @ vel_cov @ los)
    return RadarGeometry(
        detection=det, sensor_xy=sensor_xy, reflection_xy=reflection, los_unit=los,
        range_m=det.range_m, azimuth_variance=azimuth_var, position_covariance=cov,
        los_speed_mps=los_speed, los_speed_variance=los_var, sensor_velocity=sensor_vel,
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


def radar_measurement(geom: RadarGeometry, footprint: FootprintOffset, offset_std_m: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(z, H, R)`` of the radar measurement ``[x, y, u . v]`` of the object's centre.

    The centre is the reflecting point moved ``footprint.offset_m`` along the line of
    sight (uncertain by ``offset_std_m``), with the visible face's extent as extra
    uncertainty across the line of sight.
    """
    los = geom.los_unit
    normal = np.array([-los[1], los[0]])
    centre = geom.reflection_xy + footprint.offset_m * los
    r_pos = (geom.position_covariance
             + offset_std_m ** 2 * np.outer(los, los)
             + footprint.face_half_m ** 2 / 3.0 * np.outer(normal, normal))
    return _centre_and_range_rate(geom, centre, r_pos)


def _centre_and_range_rate(geom: RadarGeometry, centre: np.ndarray, r_pos: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(z, H, R)`` of a centre position (covariance ``r_pos``) plus the range rate along
    the line of sight, for the state (x, y, vx, vy)."""
    u0, u1 = geom.los_unit.tolist()
    (r00, r01), (r10, r11) = r_pos.tolist()
    z = np.array([centre[0], centre[1], geom.los_speed_mps])
    h = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, u0, u1]])
    r = np.array([[r00, r01, 0.0], [r10, r11, 0.0], [0.0, 0.0, geom.los_speed_variance]])
    return z, h, r


def box_radar_measurement(geom: RadarGeometry, sensor_rel_centre_xy: np.ndarray, object_yaw_rad: float,
                          length_m: float, width_m: float, size_std_m: float
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(z, H, R)`` of ``geom`` as a measurement of the centre of a box footprint.

    The return is the point of the box nearest the sensor.  On each of the box's axes
    (along, across) the sensor is either outside the box's extent -- then the return lies
    on that face and the centre is half the extent further (uncertain by ``size_std_m``) --
    or inside it -- then the return has the sensor's own coordinate on that axis and the
    centre is anywhere within half the extent of it (uniform: variance ``half^2 / 3``).
    ``sensor_rel_centre_xy`` (the sensor minus the hypothesised centre, map frame) picks
    the case per axis.  A car in the next lane ahead is seen at its near rear corner, so
    its centre is half a length ahead *and half a width further out*; moving the return
    along the line of sight instead puts it half a width too close to the host's lane.
    """
    c, s = math.cos(object_yaw_rad), math.sin(object_yaw_rad)
    axes = np.array([[c, s], [-s, c]])          # rows: along, across (map -> box axes)
    q = (axes @ np.asarray(sensor_rel_centre_xy, dtype=float)).tolist()
    offset = [0.0, 0.0]
    var = [0.0, 0.0]
    for k, half in enumerate((0.5 * length_m, 0.5 * width_m)):
        if half <= 0.0:
            continue
        if abs(q[k]) > half:
            offset[k] = -math.copysign(half, q[k])   # centre = return - sign(q) * half
            var[k] = size_std_m ** 2
        else:
            var[k] = half ** 2 / 3.0
    # axes^T offset and axes^T diag(var) axes, written out: the diagonal product is
    # exact either way, the last product stays a matrix product.
    o0, o1 = offset
    rx, ry = geom.reflection_xy.tolist()
    centre = (rx + (c * o0 + -s * o1), ry + (s * o0 + c * o1))
    r_pos = geom.position_covariance + (axes.T * np.array(var)) @ axes
    return _centre_and_range_rate(geom, centre, 0.5 * (r_pos + r_pos.T))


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


@dataclass(frozen=True, slots=True)
class V2xObservation:
    """A BSM as a map-frame measurement of one neighbour, bound to its temporary id."""

    bsm_id: str
    stamp_s: float
    position_xy: np.ndarray
    position_covariance: np.ndarray
    velocity_xy: np.ndarray | None
    velocity_covariance: np.ndarray | None
    heading_deg: float | None
    length_m: float
    width_m: float
    object_class: int = CLASS_VEHICLE

    def linear(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(z, H, R)``: position, plus velocity when known."""
        if self.velocity_xy is None or self.velocity_covariance is None:
            h = np.zeros((2, 4))
            h[0, 0] = h[1, 1] = 1.0
            return self.position_xy.copy(), h, self.position_covariance.copy()
        z = np.concatenate([self.position_xy, self.velocity_xy])
        r = np.zeros((4, 4))
        r[:2, :2] = self.position_covariance
        r[2:, 2:] = self.velocity_covariance
        return z, np.eye(4), r


def _two_axis_covariance(var_u: float, u0: float, u1: float, var_n: float) -> np.ndarray:
    """``var_u u u^T + var_n n n^T`` for the unit vector ``u = (u0, u1)`` and ``n = (u1, -u0)``,
    entry by entry in the order of the outer-product form."""
    off = var_u * (u0 * u1) + var_n * (u1 * -u0)
    return np.array([[var_u * (u0 * u0) + var_n * (u1 * u1), off],
                     [var_u * (u1 * u0) + var_n * (-u0 * u1), var_u * (u1 * u1) + var_n * (-u0 * -u0)]])


def v2x_observation(bsm: BsmReport, frame: LocalFrame, noise: V2xNoise) -> V2xObservation:
    """Convert a validated BSM into a map-frame observation."""
    bsm.validate()
    east, north, _ = frame.to_enu(bsm.latitude_deg, bsm.longitude_deg,
                                  bsm.elevation_m if bsm.elevation_m is not None else
                                  frame.origin.altitude_m)
    position = np.array([float(east), float(north)])
    if bsm.position_semi_major_m is not None and bsm.position_semi_minor_m is not None:
        theta = math.radians(bsm.position_orientation_deg or 0.0)
        m0, m1 = math.sin(theta), math.cos(theta)    # heading -> ENU unit vector; minor (m1, -m0)
        pos_cov = _two_axis_covariance(bsm.position_semi_major_m ** 2, m0, m1,
                                       bsm.position_semi_minor_m ** 2)
    else:
        var = noise.position_std_m ** 2
        pos_cov = np.array([[var, 0.0], [0.0, var]])

    velocity = vel_cov = None
    if bsm.speed_mps is not None and bsm.heading_deg is not None:
        h = math.radians(bsm.heading_deg)
        a0, a1 = math.sin(h), math.cos(h)            # along; across is (a1, -a0)
        velocity = np.array([bsm.speed_mps * a0, bsm.speed_mps * a1])
        var_speed = noise.speed_std_mps ** 2
        var_across = (bsm.speed_mps * math.radians(noise.heading_std_deg)) ** 2 + var_speed
        vel_cov = _two_axis_covariance(var_speed, a0, a1, var_across)
    return V2xObservation(
        bsm_id=bsm.bsm_id.lower(), stamp_s=float(bsm.stamp_s), position_xy=position,
        position_covariance=pos_cov, velocity_xy=velocity, velocity_covariance=vel_cov,
        heading_deg=bsm.heading_deg, length_m=bsm.length_m or 0.0, width_m=bsm.width_m or 0.0,
    )
