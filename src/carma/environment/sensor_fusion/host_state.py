"""Host-vehicle state from CAN and GNSS: forward speed, acceleration, heading, position.

Speed and acceleration come from a two-state Kalman filter ``[v, a]`` (white-jerk
process) updated by every speed source: CAN wheel speed and GNSS ground speed, each with
the variance its driver reports, and CAN acceleration.  Simultaneous readings are
therefore blended by inverse-variance weighting.  All inputs are normalised to SI first
(:mod:`.units`), so a wheel speed in ft/s and a GNSS speed in mi/h both end up in m/s.

Heading comes from GNSS course over ground through a ``[heading, rate]`` filter with
wrapped innovations, updated only when the fix's own ground speed is at least
``heading_min_speed_mps``.  The default 0 suits a GNSS/INS (CARMA's PinPoint), whose
heading is good at standstill; for a plain receiver reporting course over ground, which
is noise when nearly stopped, set it to about 1 m/s.  Position is the latest GNSS fix dead-reckoned to the
requested time with the fused speed and heading; the map frame is ENU at a given origin
or, by default, at the first fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from carma.environment.geometry.geodesy import GeoPoint, LocalFrame, heading_deg_to_enu_yaw_rad
from carma.environment.sensor_fusion.errors import FusionConfigError, FusionInputError
from carma.environment.sensor_fusion.inputs import CanReading, GnssReading, HostPose
from carma.environment.sensor_fusion.units import (
    Quantity,
    normalise,
    normalise_variance,
    require_finite,
    require_variance,
)

__all__ = ["HostEstimatorConfig", "HostEstimate", "HostEstimatorStats", "HostStateEstimator"]


@dataclass(frozen=True, slots=True)
class HostEstimatorConfig:
    """Host estimator parameters (SI).  Invalid values raise :class:`FusionConfigError`."""

    jerk_psd_m2ps5: float = 1.0            # white-jerk spectral density of the speed filter
    initial_accel_std_mps2: float = 2.0
    can_accel_std_mps2: float = 0.3        # CAN gives no variance for acceleration
    use_can_accel: bool = True
    heading_rate_psd_deg2ps3: float = 25.0  # white heading-acceleration spectral density
    initial_heading_rate_std_dps: float = 10.0
    heading_min_speed_mps: float = 0.0    # > 0 for course-over-ground receivers (see module doc)
    speed_timeout_s: float = 0.5           # speed invalid this long after the last reading
    position_timeout_s: float = 1.0        # position invalid this long after the last fix
    max_lateness_s: float = 0.2            # readings older than the filter by more are dropped
    min_speed_std_mps: float = 0.01        # reported speed variances are floored at this sigma
    min_heading_std_deg: float = 0.1       # ... heading variances at this sigma
    min_position_std_m: float = 0.01       # ... position variances at this sigma

    def __post_init__(self) -> None:
        for name in ("jerk_psd_m2ps5", "initial_accel_std_mps2", "can_accel_std_mps2",
                     "heading_rate_psd_deg2ps3", "initial_heading_rate_std_dps",
                     "speed_timeout_s", "position_timeout_s",
                     "max_lateness_s", "min_speed_std_mps", "min_heading_std_deg",
                     "min_position_std_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise FusionConfigError(
                    f"HostEstimatorConfig.{name}: must be a number > 0, got {value!r}")
        value = self.heading_min_speed_mps
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
            raise FusionConfigError(
                f"HostEstimatorConfig.heading_min_speed_mps: must be a number >= 0, got {value!r}")


@dataclass(slots=True)
class HostEstimatorStats:
    gnss_fixes: int = 0
    gnss_no_fix: int = 0
    can_readings: int = 0
    late_dropped: int = 0


@dataclass(frozen=True, slots=True)
class HostEstimate:
    """The fused host state at ``stamp_s`` (fields as in carma_msgs/HostState)."""

    stamp_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    position_covariance: np.ndarray    # 3x3 ENU, m^2
    x_m: float
    y_m: float
    heading_deg: float
    heading_variance_deg2: float
    speed_mps: float
    speed_variance: float
    accel_mps2: float
    accel_variance: float
    yaw_rate_rps: float
    position_valid: bool
    speed_valid: bool
    heading_valid: bool

    def to_pose(self) -> HostPose:
        """This estimate as the pose the object tracker places radar detections with."""
        return HostPose(
            stamp_s=self.stamp_s, x_m=self.x_m, y_m=self.y_m,
            yaw_rad=heading_deg_to_enu_yaw_rad(self.heading_deg), speed_mps=self.speed_mps,
            yaw_rate_rps=self.yaw_rate_rps,
            position_covariance=self.position_covariance[:2, :2].copy(),
            yaw_variance_rad2=math.radians(1.0) ** 2 * self.heading_variance_deg2,
            speed_variance=self.speed_variance,
        )


def _wrap_deg(angle: float) -> float:
    return (angle + 180.0) % 360.0 - 180.0


@dataclass(slots=True)
class _Filter2:
    """A two-state [value, rate] filter with a white noise on the rate's derivative."""

    psd: float
    x: np.ndarray = field(default_factory=lambda: np.zeros(2))
    p: np.ndarray = field(default_factory=lambda: np.eye(2))
    time_s: float | None = None

    def predicted(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        if self.time_s is None:
            return self.x.copy(), self.p.copy()
        dt = t_s - self.time_s
        f = np.array([[1.0, dt], [0.0, 1.0]])
        a = abs(dt)
        q = self.psd * np.array([[a ** 3 / 3.0, a ** 2 / 2.0], [a ** 2 / 2.0, a]])
        p = f @ self.p @ f.T + q
        return f @ self.x, 0.5 * (p + p.T)

    def advance(self, t_s: float) -> None:
        self.x, self.p = self.predicted(t_s)
        self.time_s = t_s

    def update(self, index: int, residual: float, variance: float) -> None:
        s = self.p[index, index] + variance
        gain = self.p[:, index] / s
        self.x = self.x + gain * residual
        i_kh = np.eye(2)
        i_kh[:, index] -= gain
        p = i_kh @ self.p @ i_kh.T + np.outer(gain, gain) * variance
        self.p = 0.5 * (p + p.T)


class HostStateEstimator:
    """Fuses CAN and GNSS into the host state; see the module docstring.

    ``map_origin`` anchors the map frame; ``None`` uses the first valid GNSS fix.
    """

    def __init__(self, config: HostEstimatorConfig | None = None,
                 map_origin: GeoPoint | None = None) -> None:
        self.config = config if config is not None else HostEstimatorConfig()
        self.stats = HostEstimatorStats()
        self._frame = LocalFrame(map_origin) if map_origin is not None else None
        self._speed = _Filter2(psd=self.config.jerk_psd_m2ps5)
        self._heading = _Filter2(psd=self.config.heading_rate_psd_deg2ps3)
        self._last_speed_s: float | None = None
        self._last_heading_s: float | None = None
        self._fix: tuple[float, np.ndarray, np.ndarray, float] | None = None  # t, enu, cov, alt
        self.last_can: CanReading | None = None

    @property
    def frame(self) -> LocalFrame | None:
        """The map frame (ENU at the origin), or ``None`` before the first fix."""
        return self._frame

    # ----------------------------------------------------------------- inputs
    def update_can(self, reading: CanReading) -> None:
        """Fuse one CAN reading (wheel speed and, if enabled, acceleration)."""
        t = require_finite(reading.stamp_s, "CanVehicleData.header.stamp")
        speed = normalise(reading.wheel_speed, reading.wheel_speed_unit,
                          field="CanVehicleData.wheel_speed", quantity=Quantity.SPEED)
        speed_var = normalise_variance(reading.wheel_speed_variance, reading.wheel_speed_unit,
                                       field="CanVehicleData.wheel_speed_variance",
                                       quantity=Quantity.SPEED, allow_zero=True)
        speed_var = max(speed_var, self.config.min_speed_std_mps ** 2)
        accel = normalise(reading.accel, reading.accel_unit, field="CanVehicleData.accel",
                          quantity=Quantity.ACCELERATION)
        for name in ("brake_position", "throttle_position"):
            value = require_finite(getattr(reading, name), f"CanVehicleData.{name}")
            if not 0.0 <= value <= 1.0:
                raise FusionInputError(f"CanVehicleData.{name}: must be in 0..1, got {value}")
        if not self._advance_speed(t):
            return
        self.stats.can_readings += 1
        self._speed_measurement(t, speed, speed_var)
        if self.config.use_can_accel:
            self._speed.update(1, accel - self._speed.x[1], self.config.can_accel_std_mps2 ** 2)
        self.last_can = reading

    def update_gnss(self, reading: GnssReading) -> None:
        """Fuse one GNSS fix: position, ground speed and course over ground."""
        if reading.status != GnssReading.STATUS_FIX:
            if reading.status != GnssReading.STATUS_NO_FIX:
                raise FusionInputError(f"GnssFix.status: unknown status {reading.status}")
            self.stats.gnss_no_fix += 1
            return
        reading.validate_position()
        t = float(reading.stamp_s)
        speed = normalise(reading.speed, reading.speed_unit, field="GnssFix.speed",
                          quantity=Quantity.SPEED)
        speed_var = normalise_variance(reading.speed_variance, reading.speed_unit,
                                       field="GnssFix.speed_variance", quantity=Quantity.SPEED,
                                       allow_zero=True)
        speed_var = max(speed_var, self.config.min_speed_std_mps ** 2)
        heading = require_finite(reading.heading_deg, "GnssFix.heading_deg") % 360.0
        heading_var = require_variance(reading.heading_variance_deg2,
                                       "GnssFix.heading_variance_deg2", allow_zero=True)
        heading_var = max(heading_var, self.config.min_heading_std_deg ** 2)
        cov = reading.position_covariance_enu()
        floor = self.config.min_position_std_m ** 2
        for axis in range(3):
            cov[axis, axis] = max(cov[axis, axis], floor)
        if self._frame is None:
            self._frame = LocalFrame(GeoPoint(reading.latitude_deg, reading.longitude_deg,
                                              reading.altitude_m))
        if self._fix is not None and self._fix[0] - t > self.config.max_lateness_s:
            self.stats.late_dropped += 1
            return
        east, north, up = self._frame.to_enu(reading.latitude_deg, reading.longitude_deg,
                                             reading.altitude_m)
        if self._fix is None or t >= self._fix[0]:
            self._fix = (t, np.array([float(east), float(north), float(up)]), cov,
                         float(reading.altitude_m))
        self.stats.gnss_fixes += 1
        if self._advance_speed(t):
            self._speed_measurement(t, speed, speed_var)
        if speed >= self.config.heading_min_speed_mps:   # the receiver's own speed
            self._heading_measurement(t, heading, heading_var)

    def _advance_speed(self, t: float) -> bool:
        filt = self._speed
        if filt.time_s is not None and filt.time_s - t > self.config.max_lateness_s:
            self.stats.late_dropped += 1
            return False
        if filt.time_s is not None and t > filt.time_s:
            filt.advance(t)
        return True

    def _speed_measurement(self, t: float, speed: float, variance: float) -> None:
        filt = self._speed
        if self._last_speed_s is None:
            filt.x = np.array([speed, 0.0])
            filt.p = np.diag([variance, self.config.initial_accel_std_mps2 ** 2])
            filt.time_s = t
        else:
            filt.update(0, speed - filt.x[0], variance)
        self._last_speed_s = t if self._last_speed_s is None else max(self._last_speed_s, t)

    def _heading_measurement(self, t: float, heading_deg: float, variance: float) -> None:
        filt = self._heading
        if self._last_heading_s is None:
            filt.x = np.array([heading_deg, 0.0])
            filt.p = np.diag([variance, self.config.initial_heading_rate_std_dps ** 2])
            filt.time_s = t
        else:
            if filt.time_s is not None and filt.time_s - t > self.config.max_lateness_s:
                self.stats.late_dropped += 1
                return
            if filt.time_s is not None and t > filt.time_s:
                filt.advance(t)
            filt.update(0, _wrap_deg(heading_deg - filt.x[0]), variance)
            filt.x[0] %= 360.0
        self._last_heading_s = t if self._last_heading_s is None else max(self._last_heading_s, t)

    # ----------------------------------------------------------------- output
    def estimate(self, now_s: float) -> HostEstimate:
        """The fused host state predicted to ``now_s`` (validity flags say what is usable)."""
        cfg = self.config
        speed_valid = (self._last_speed_s is not None
                       and now_s - self._last_speed_s <= cfg.speed_timeout_s)
        if self._last_speed_s is not None:
            (speed, accel), p_speed = self._speed.predicted(max(now_s, self._speed.time_s or now_s))
            speed_var, accel_var = float(p_speed[0, 0]), float(p_speed[1, 1])
        else:
            speed, accel, speed_var, accel_var = 0.0, 0.0, math.inf, math.inf
        heading_valid = self._last_heading_s is not None
        if heading_valid:
            (heading, rate_dps), p_heading = self._heading.predicted(
                max(now_s, self._heading.time_s or now_s))
            heading %= 360.0
            heading_var = float(p_heading[0, 0])
        else:
            heading, rate_dps, heading_var = 0.0, 0.0, 180.0 ** 2 / 3.0  # uniform on the circle

        position_valid = False
        lat = lon = alt = x = y = 0.0
        cov = np.diag([math.inf, math.inf, math.inf])
        if self._fix is not None and self._frame is not None:
            t_fix, enu, fix_cov, _ = self._fix
            dt = now_s - t_fix
            position_valid = abs(dt) <= cfg.position_timeout_s
            enu = enu.copy()
            cov = fix_cov.copy()
            if heading_valid and self._last_speed_s is not None:
                yaw = heading_deg_to_enu_yaw_rad(heading)
                along = np.array([math.cos(yaw), math.sin(yaw)])
                across = np.array([-along[1], along[0]])
                enu[:2] += speed * dt * along
                cov[:2, :2] += dt ** 2 * (speed_var * np.outer(along, along)
                                          + speed ** 2 * math.radians(1.0) ** 2 * heading_var
                                          * np.outer(across, across))
            x, y = float(enu[0]), float(enu[1])
            lat, lon, alt = (float(v) for v in self._frame.to_geodetic(enu[0], enu[1], enu[2]))
        return HostEstimate(
            stamp_s=float(now_s), latitude_deg=lat, longitude_deg=lon, altitude_m=alt,
            position_covariance=cov, x_m=x, y_m=y, heading_deg=float(heading),
            heading_variance_deg2=heading_var, speed_mps=float(speed), speed_variance=speed_var,
            accel_mps2=float(accel), accel_variance=accel_var,
            yaw_rate_rps=-math.radians(float(rate_dps)),
            position_valid=position_valid, speed_valid=speed_valid, heading_valid=heading_valid,
        )

    def pose(self, now_s: float) -> HostPose | None:
        """The host pose for the tracker at ``now_s``, or ``None`` while position, speed
        or heading is not valid."""
        est = self.estimate(now_s)
        if not (est.position_valid and est.speed_valid and est.heading_valid):
            return None
        return est.to_pose()
