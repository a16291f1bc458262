"""Host-vehicle state from CAN and GNSS: position, forward speed, acceleration, heading.

:class:`HostStateEstimator` normalises the driver readings to SI (:mod:`.units`: a wheel
speed in ft/s and a GNSS speed in mi/h both end up in m/s), floors the variances the
drivers report and feeds them to :class:`~.host_filter.HostFilter`, one extended Kalman
filter over position (map frame), speed, acceleration, CAN wheel-speed scale, heading
and heading rate.  Position is dead-reckoned with the fused speed and heading between
GNSS fixes and corrected by each fix with its covariance; outlying fixes are gated,
dropouts coasted through (the covariance grows), and a jump after a long dropout
re-initialises the position.  See :mod:`.host_filter` for the model.

Speed sources are blended by their variances; because GNSS ground speed is unbiased the
filter also learns the wheel-speed scale (a tyre-size error), so neither speed nor
position along track inherits it.  The CAN yaw rate (when the bus reports one) measures the heading rate, so a GNSS gap is
bridged by dead reckoning on CAN speed and yaw rate; the position stays valid while its
1-sigma across the heading is below ``max_lateral_std_m`` (and its largest axis below
``max_position_std_m``, and the last fix is at most ``position_timeout_s`` old), and a
returning fix restores it.  Heading comes from the GNSS heading, used only when
the fix's own ground speed is at least ``heading_min_speed_mps``: the default 0 suits a
GNSS/INS (CARMA's PinPoint), whose heading is good at standstill; for a plain receiver
reporting course over ground, which is noise when nearly stopped, set it to about 1 m/s.

The map frame is ENU at a given origin or, by default, at the first fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carma.environment.geometry.geodesy import GeoPoint, LocalFrame, heading_deg_to_enu_yaw_rad
from carma.environment.sensor_fusion.errors import FusionInputError
from carma.environment.sensor_fusion.host_filter import (
    ACCEL,
    HEADING,
    RATE,
    SCALE,
    SPEED,
    AccelObservation,
    FilterState,
    HeadingObservation,
    HostEstimatorConfig,
    HostFilter,
    Observation,
    PositionObservation,
    SpeedObservation,
    WheelSpeedObservation,
    YawRateObservation,
)
from carma.environment.sensor_fusion.inputs import CanReading, GnssReading, HostPose
from carma.environment.sensor_fusion.units import (
    Quantity,
    normalise,
    normalise_variance,
    require_finite,
    require_variance,
)

__all__ = ["HostEstimatorConfig", "HostEstimate", "HostEstimatorStats", "HostStateEstimator"]


@dataclass(slots=True)
class HostEstimatorStats:
    """What the estimator has taken in and what became of the position fixes."""

    gnss_fixes: int = 0          # fixes fused (STATUS_FIX, not too late)
    gnss_no_fix: int = 0
    can_readings: int = 0
    late_dropped: int = 0        # readings older than the replay window
    fixes_rejected: int = 0      # position fixes outside the innovation gate
    position_resets: int = 0     # re-initialisations at a fix (after a dropout or a jump)


@dataclass(frozen=True, slots=True)
class HostEstimate:
    """The fused host state at ``stamp_s`` (fields as in carma_msgs/HostState).

    ``position_covariance`` is the filter's 3x3 ENU covariance (m^2) of the position at
    ``stamp_s``, including the growth since the last fix; ``wheel_scale`` is the
    estimated CAN wheel-speed scale error (0.01: the wheel speed reads 1 % fast).
    """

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
    wheel_scale: float = 0.0
    wheel_scale_variance: float = 0.0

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


_UNKNOWN_HEADING_VARIANCE_DEG2 = 180.0 ** 2 / 3.0   # uniform on the circle


class HostStateEstimator:
    """Fuses CAN and GNSS into the host state; see the module docstring.

    ``map_origin`` anchors the map frame; ``None`` uses the first valid GNSS fix.
    """

    def __init__(self, config: HostEstimatorConfig | None = None,
                 map_origin: GeoPoint | None = None) -> None:
        self.config = config if config is not None else HostEstimatorConfig()
        self.stats = HostEstimatorStats()
        self.filter = HostFilter(self.config)
        self._frame = LocalFrame(map_origin) if map_origin is not None else None
        self.last_can: CanReading | None = None
        # the last estimate per ``geodetic`` flag, with what it was computed from
        self._last_estimates: dict[bool, tuple[float, object, object, HostEstimate]] = {}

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
        observations: list[Observation] = [WheelSpeedObservation(speed, speed_var)]
        if self.config.use_can_accel:
            observations.append(AccelObservation(accel, self.config.can_accel_std_mps2 ** 2))
        if self.config.use_can_yaw_rate and reading.yaw_rate_valid:
            yaw_rate = normalise(reading.yaw_rate, reading.yaw_rate_unit, field="CanVehicleData.yaw_rate",
                                 quantity=Quantity.ANGULAR_RATE)
            observations.append(YawRateObservation(yaw_rate, self.config.can_yaw_rate_std_rps ** 2))
        if not self._ingest(t, observations):
            return
        self.stats.can_readings += 1
        self.last_can = reading

    def update_gnss(self, reading: GnssReading) -> None:
        """Fuse one GNSS fix: position, ground speed and heading."""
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
        (a, b), (_, d) = cov[:2, :2].tolist()     # symmetric: PD iff a > 0 and det > 0
        if not (a > 0.0 and a * d - b * b > 0.0):
            raise FusionInputError("GnssFix.position_covariance: horizontal block is not "
                                   "positive definite")
        if self._frame is None:
            self._frame = LocalFrame(GeoPoint(reading.latitude_deg, reading.longitude_deg,
                                              reading.altitude_m))
        east, north, up = self._frame.to_enu(reading.latitude_deg, reading.longitude_deg,
                                             reading.altitude_m)
        observations: list[Observation] = [SpeedObservation(speed, speed_var)]
        if speed >= self.config.heading_min_speed_mps:   # the receiver's own speed
            observations.append(HeadingObservation(math.radians(heading),
                                                   math.radians(1.0) ** 2 * heading_var))
        observations.append(PositionObservation(
            np.array([float(east), float(north), float(up)]), cov))
        if self._ingest(t, observations):
            self.stats.gnss_fixes += 1

    def _ingest(self, t: float, observations: list[Observation]) -> bool:
        if not self.filter.ingest(t, observations):
            self.stats.late_dropped += 1
            return False
        state = self.filter.state
        self.stats.fixes_rejected = state.fixes_rejected
        self.stats.position_resets = state.position_resets
        return True

    # ----------------------------------------------------------------- output
    def estimate(self, now_s: float) -> HostEstimate:
        """The fused host state at ``now_s`` (validity flags say what is usable).

        ``now_s`` may lie a little in the past (up to ``max_lateness_s`` before the
        latest reading): the estimate then comes from the filter's history.
        """
        return self._estimate(now_s, geodetic=True)

    def _estimate(self, now_s: float, *, geodetic: bool) -> HostEstimate:
        """:meth:`estimate`; without ``geodetic`` latitude, longitude and altitude stay 0
        (the tracker's pose needs only the map frame, and the conversion is not free).

        The host state is published on each fix and on the timer, often at the same
        time: an estimate is reused while the time, the filter's state (replaced by every
        reading) and the frame are the same objects.
        """
        last = self._last_estimates.get(geodetic)
        state = self.filter.state
        if last is not None and last[0] == now_s and last[1] is state and last[2] is self._frame:
            return last[3]
        est = self._compute_estimate(now_s, geodetic=geodetic)
        self._last_estimates[geodetic] = (now_s, state, self._frame, est)
        return est

    def _compute_estimate(self, now_s: float, *, geodetic: bool) -> HostEstimate:
        cfg = self.config
        s: FilterState = self.filter.state_at(now_s)
        speed_valid = s.last_speed_s is not None and now_s - s.last_speed_s <= cfg.speed_timeout_s
        if s.speed_init:
            speed, accel = float(s.x[SPEED]), float(s.x[ACCEL])
            speed_var, accel_var = float(s.p[SPEED, SPEED]), float(s.p[ACCEL, ACCEL])
        else:
            speed, accel, speed_var, accel_var = 0.0, 0.0, math.inf, math.inf
        heading_valid = s.heading_init
        if heading_valid:
            heading = s.heading_deg
            heading_var = math.degrees(1.0) ** 2 * float(s.p[HEADING, HEADING])
            rate_rps = float(s.x[RATE])
        else:
            heading, heading_var, rate_rps = 0.0, _UNKNOWN_HEADING_VARIANCE_DEG2, 0.0

        position_valid = False
        lat = lon = alt = x = y = 0.0
        inf = math.inf
        cov = np.array([[inf, 0.0, 0.0], [0.0, inf, 0.0], [0.0, 0.0, inf]])
        if s.position_init and self._frame is not None and s.last_fix_s is not None:
            position_valid = (abs(now_s - s.last_fix_s) <= cfg.position_timeout_s
                              and s.horizontal_std_m() <= cfg.max_position_std_m
                              and s.lateral_std_m() <= cfg.max_lateral_std_m)
            x, y = float(s.x[0]), float(s.x[1])
            (p00, p01), (p10, p11) = s.p[:2, :2].tolist()
            cov = np.array([[p00, p01, 0.0], [p10, p11, 0.0], [0.0, 0.0, s.up_variance]])
            if geodetic:
                lat, lon, alt = (float(v) for v in self._frame.to_geodetic(x, y, s.up_m))
        cov.setflags(write=False)      # the estimate may be handed out again (see _estimate)
        return HostEstimate(
            stamp_s=float(now_s), latitude_deg=lat, longitude_deg=lon, altitude_m=alt,
            position_covariance=cov, x_m=x, y_m=y, heading_deg=float(heading),
            heading_variance_deg2=heading_var, speed_mps=speed, speed_variance=speed_var,
            accel_mps2=accel, accel_variance=accel_var,
            yaw_rate_rps=-rate_rps,            # clockwise heading rate -> ENU yaw rate
            position_valid=position_valid, speed_valid=speed_valid, heading_valid=heading_valid,
            wheel_scale=float(s.x[SCALE]), wheel_scale_variance=float(s.p[SCALE, SCALE]),
        )

    def pose(self, now_s: float) -> HostPose | None:
        """The host pose for the tracker at ``now_s``, or ``None`` while position, speed
        or heading is not valid."""
        est = self._estimate(now_s, geodetic=False)
        if not (est.position_valid and est.speed_valid and est.heading_valid):
            return None
        return est.to_pose()
