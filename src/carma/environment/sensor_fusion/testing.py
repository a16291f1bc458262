"""Synthetic measurements for testing and benchmarking sensor fusion.

Ground-truth targets move at constant velocity in the map frame; :func:`radar_scan`
and :func:`bsm` turn them into the inputs the tracker takes, with noise drawn from the
numpy Generator passed in.  :class:`HostDrive` is a host trajectory (straight with
constant acceleration, or a constant-speed circle); :func:`gnss_reading` and
:func:`can_reading` are what its GNSS receiver and CAN bus would report.  The radar model is the simulated radar driver's: range,
azimuth and range rate of the footprint point nearest the sensor.  These are fakes shipped with the real thing (like
``trio.testing``), not a sensor simulator; the simulated drivers live in
:mod:`carma.drivers.sim`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from carma.environment.geometry.geodesy import LocalFrame, enu_yaw_rad_to_heading_deg
from carma.environment.sensor_fusion.inputs import (
    CLASS_VEHICLE,
    BsmReport,
    CanReading,
    GnssReading,
    HostPose,
    RadarDetection,
    RadarMount,
    RadarScan,
)
from carma.environment.sensor_fusion.measurement import nearest_point

__all__ = ["TruthTarget", "RadarNoise", "host_pose", "radar_scan", "bsm", "HostDrive",
           "gnss_reading", "can_reading"]


@dataclass(frozen=True, slots=True)
class TruthTarget:
    """A road user at ``(x0_m, y0_m)`` at t = 0 moving with constant velocity (map frame)."""

    name: str
    x0_m: float
    y0_m: float
    vx_mps: float
    vy_mps: float
    length_m: float = 4.5
    width_m: float = 1.8
    object_class: int = CLASS_VEHICLE
    bsm_id: str | None = None

    def position(self, t_s: float) -> np.ndarray:
        return np.array([self.x0_m + self.vx_mps * t_s, self.y0_m + self.vy_mps * t_s])

    def velocity(self) -> np.ndarray:
        return np.array([self.vx_mps, self.vy_mps])

    @property
    def yaw_rad(self) -> float:
        return math.atan2(self.vy_mps, self.vx_mps)


@dataclass(frozen=True, slots=True)
class RadarNoise:
    """One-sigma radar noise; the variances the synthetic radar reports match it."""

    range_std_m: float = 0.25
    azimuth_std_rad: float = math.radians(0.5)
    range_rate_std_mps: float = 0.15


def host_pose(t_s: float, x0_m: float = 0.0, y0_m: float = 0.0, speed_mps: float = 20.0,
              yaw_rad: float = 0.0, position_std_m: float = 0.0) -> HostPose:
    """The true pose of a host driving straight at constant speed."""
    return HostPose(
        stamp_s=t_s, x_m=x0_m + speed_mps * math.cos(yaw_rad) * t_s,
        y_m=y0_m + speed_mps * math.sin(yaw_rad) * t_s, yaw_rad=yaw_rad, speed_mps=speed_mps,
        position_covariance=position_std_m ** 2 * np.eye(2),
    )


def radar_scan(t_s: float, targets: Sequence[TruthTarget], host: HostPose,
               rng: np.random.Generator, *, mount: RadarMount | None = None,
               noise: RadarNoise | None = None, max_range_m: float = 150.0,
               fov_rad: float = math.radians(40.0), detection_probability: float = 1.0,
               reference: str = "nearest_face") -> RadarScan:
    """One radar frame of ``targets`` seen from ``host`` (the true host pose)."""
    mount = mount if mount is not None else RadarMount()
    noise = noise if noise is not None else RadarNoise()
    c, s = math.cos(host.yaw_rad), math.sin(host.yaw_rad)
    sensor = np.array([host.x_m + c * mount.x_m - s * mount.y_m,
                       host.y_m + s * mount.x_m + c * mount.y_m])
    mount_map = np.array([c * mount.x_m - s * mount.y_m, s * mount.x_m + c * mount.y_m])
    sensor_vel = (host.speed_mps * np.array([c, s])
                  + host.yaw_rate_rps * np.array([-mount_map[1], mount_map[0]]))
    detections = []
    for index, target in enumerate(targets):
        centre = target.position(t_s)
        point = centre
        if reference == "nearest_face":
            point = nearest_point(sensor, centre, target.yaw_rad, target.length_m, target.width_m)
        rel = point - sensor
        range_m = float(np.hypot(rel[0], rel[1]))
        if range_m <= 0.0:
            continue   # the target overlaps the sensor: nothing a radar could report
        azimuth = math.atan2(rel[1], rel[0]) - host.yaw_rad - mount.yaw_rad
        azimuth = (azimuth + math.pi) % (2.0 * math.pi) - math.pi
        if range_m > max_range_m or abs(azimuth) > 0.5 * fov_rad:
            continue
        if rng.random() >= detection_probability:
            continue
        range_rate = float((rel / range_m) @ (target.velocity() - sensor_vel))
        detections.append(RadarDetection(
            range_m=max(0.0, range_m + rng.normal(0.0, noise.range_std_m)),
            azimuth_rad=azimuth + rng.normal(0.0, noise.azimuth_std_rad),
            range_rate_mps=range_rate + rng.normal(0.0, noise.range_rate_std_mps),
            range_variance=noise.range_std_m ** 2,
            azimuth_variance=noise.azimuth_std_rad ** 2,
            range_rate_variance=noise.range_rate_std_mps ** 2,
            object_class=target.object_class, device_id=index + 1,
        ))
    return RadarScan(stamp_s=t_s, detections=tuple(detections), max_range_m=max_range_m,
                     fov_rad=fov_rad)


def bsm(t_s: float, target: TruthTarget, frame: LocalFrame, rng: np.random.Generator, *,
        position_std_m: float = 1.0, speed_std_mps: float = 0.2,
        heading_std_deg: float = 1.0) -> BsmReport:
    """The BSM ``target`` would send at ``t_s`` (its GNSS noise included)."""
    if target.bsm_id is None:
        raise ValueError(f"target {target.name} is not connected (bsm_id is None)")
    pos = target.position(t_s) + rng.normal(0.0, position_std_m, size=2)
    lat, lon, alt = frame.to_geodetic(pos[0], pos[1], 0.0)
    speed = float(np.hypot(target.vx_mps, target.vy_mps))
    return BsmReport(
        bsm_id=target.bsm_id, stamp_s=t_s, latitude_deg=float(lat), longitude_deg=float(lon),
        elevation_m=float(alt), speed_mps=max(0.0, speed + rng.normal(0.0, speed_std_mps)),
        heading_deg=(enu_yaw_rad_to_heading_deg(target.yaw_rad)
                     + rng.normal(0.0, heading_std_deg)) % 360.0,
        length_m=target.length_m, width_m=target.width_m,
        position_semi_major_m=position_std_m, position_semi_minor_m=position_std_m,
        position_orientation_deg=0.0,
    )


@dataclass(frozen=True, slots=True)
class HostDrive:
    """A host trajectory in the map frame from ``(x0_m, y0_m)`` at t = 0.

    Straight along ``heading_deg`` (clockwise from north) with constant
    ``accel_mps2``, or, with ``turn_rate_dps`` (clockwise) non-zero, a circle at
    constant speed.  Speed must stay >= 0 over the times asked for.
    """

    speed_mps: float
    heading_deg: float = 90.0
    accel_mps2: float = 0.0
    turn_rate_dps: float = 0.0
    x0_m: float = 0.0
    y0_m: float = 0.0

    def __post_init__(self) -> None:
        if self.accel_mps2 != 0.0 and self.turn_rate_dps != 0.0:
            raise ValueError("HostDrive: give an acceleration or a turn rate, not both")

    def speed(self, t_s: float) -> float:
        return self.speed_mps + self.accel_mps2 * t_s

    def heading(self, t_s: float) -> float:
        """Heading in degrees clockwise from north, in [0, 360)."""
        return (self.heading_deg + self.turn_rate_dps * t_s) % 360.0

    def position(self, t_s: float) -> np.ndarray:
        h0 = math.radians(self.heading_deg)
        if self.turn_rate_dps == 0.0:
            distance = self.speed_mps * t_s + 0.5 * self.accel_mps2 * t_s * t_s
            return np.array([self.x0_m + distance * math.sin(h0),
                             self.y0_m + distance * math.cos(h0)])
        rate = math.radians(self.turn_rate_dps)
        radius = self.speed_mps / rate
        h = h0 + rate * t_s
        return np.array([self.x0_m + radius * (math.cos(h0) - math.cos(h)),
                         self.y0_m + radius * (math.sin(h) - math.sin(h0))])

    def along_unit(self, t_s: float) -> np.ndarray:
        """The unit vector along the heading at ``t_s`` (east, north)."""
        h = math.radians(self.heading(t_s))
        return np.array([math.sin(h), math.cos(h)])


def gnss_reading(t_s: float, drive: HostDrive, frame: LocalFrame, rng: np.random.Generator, *,
                 position_std_m: float = 0.5, speed_std_mps: float = 0.05,
                 heading_std_deg: float = 0.5, offset_m: tuple[float, float] = (0.0, 0.0)
                 ) -> GnssReading:
    """The fix a GNSS/INS receiver reports for ``drive`` at ``t_s`` (white noise, plus a
    deliberate ``offset_m`` east/north for outliers and jumps); the reported covariance
    is the white noise's."""
    pos = (drive.position(t_s) + rng.normal(0.0, position_std_m, size=2)
           + np.asarray(offset_m, dtype=float))
    lat, lon, alt = frame.to_geodetic(pos[0], pos[1], 0.0)
    var = position_std_m ** 2
    return GnssReading(
        stamp_s=t_s, status=GnssReading.STATUS_FIX, latitude_deg=float(lat),
        longitude_deg=float(lon), altitude_m=float(alt),
        position_covariance=(var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4.0 * var),
        heading_deg=(drive.heading(t_s) + rng.normal(0.0, heading_std_deg)) % 360.0,
        heading_variance_deg2=heading_std_deg ** 2,
        speed=max(0.0, drive.speed(t_s) + rng.normal(0.0, speed_std_mps)), speed_unit="m/s",
        speed_variance=speed_std_mps ** 2,
    )


def can_reading(t_s: float, drive: HostDrive, rng: np.random.Generator, *,
                speed_std_mps: float = 0.02, scale_error: float = 0.0,
                accel_std_mps2: float = 0.05, yaw_rate_std_rps: float | None = 0.002,
                yaw_rate_bias_rps: float = 0.0) -> CanReading:
    """The CAN frame for ``drive`` at ``t_s``: wheel speed reading ``(1 + scale_error)``
    times the true speed (a tyre-size error), acceleration and yaw rate (counter-clockwise
    positive, white noise plus a constant bias; ``yaw_rate_std_rps=None``: the bus has no
    yaw rate).  The reported variance is the white noise's: the scale error is unknown to
    the bus, as on a real vehicle."""
    yaw_rate = -math.radians(drive.turn_rate_dps) + yaw_rate_bias_rps
    return CanReading(
        stamp_s=t_s,
        wheel_speed=max(0.0, drive.speed(t_s) * (1.0 + scale_error)
                        + rng.normal(0.0, speed_std_mps)),
        wheel_speed_unit="m/s", wheel_speed_variance=speed_std_mps ** 2,
        accel=drive.accel_mps2 + rng.normal(0.0, accel_std_mps2), accel_unit="m/s^2",
        yaw_rate=yaw_rate + (rng.normal(0.0, yaw_rate_std_rps) if yaw_rate_std_rps else 0.0),
        yaw_rate_unit="rad/s", yaw_rate_valid=yaw_rate_std_rps is not None,
    )
