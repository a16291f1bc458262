"""Parameters and observation records of the host filter (:mod:`.host_filter`).

:class:`HostEstimatorConfig` holds the filter's noise model and validity rules; each
observation class is one measurement of the host state in SI units, checked when built,
so the filter itself does not re-validate what it is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carma.environment.sensor_fusion.errors import FusionConfigError, FusionInputError

__all__ = [
    "HostEstimatorConfig",
    "WheelSpeedObservation",
    "SpeedObservation",
    "AccelObservation",
    "HeadingObservation",
    "YawRateObservation",
    "PositionObservation",
    "Observation",
    "OBSERVATION_TYPES",
]


def _positive(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value) and value > 0.0


def _non_negative(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value) and value >= 0.0


@dataclass(frozen=True, slots=True)
class HostEstimatorConfig:
    """Host estimator parameters (SI unless the name says otherwise).

    Invalid values raise :class:`FusionConfigError` naming the field.
    """

    jerk_psd_m2ps5: float = 1.0             # white-jerk spectral density of speed/accel
    initial_accel_std_mps2: float = 2.0
    can_accel_std_mps2: float = 0.3         # CAN gives no variance for acceleration
    use_can_accel: bool = True
    heading_rate_psd_deg2ps3: float = 9.0   # white heading-acceleration spectral density
    heading_rate_tau_s: float = 10.0        # correlation time of the heading rate (with the
    #                                         psd: a stationary rate sigma of 6.7 deg/s)
    initial_heading_rate_std_dps: float = 10.0
    heading_min_speed_mps: float = 0.0      # > 0 for course-over-ground receivers
    speed_timeout_s: float = 0.5            # speed invalid this long after the last reading
    position_timeout_s: float = 10.0        # position invalid this long after the last
    #                                         accepted fix (the longest coast)
    max_position_std_m: float = 10.0        # position invalid while its largest 1-sigma
    #                                         axis exceeds this
    max_lateness_s: float = 0.2             # replay window; older readings are dropped
    min_speed_std_mps: float = 0.01         # reported speed variances are floored at this sigma
    min_heading_std_deg: float = 0.1        # ... heading variances at this sigma
    min_position_std_m: float = 0.01        # ... position variances at this sigma
    position_psd_m2ps: float = 0.002        # white velocity noise on east and north (model error)
    wheel_scale_initial: float = 0.0        # known tyre-size error (0.01 reads 1 % fast)
    wheel_scale_initial_std: float = 0.05   # its uncertainty; 0 fixes the scale (no estimation)
    wheel_scale_psd_1ps: float = 1.0e-8     # random walk of the scale (tyre wear, pressure)
    position_gate_nis: float = 13.82        # chi-square 2 dof, 99.9 %: reject fixes beyond
    position_reset_after_s: float = 1.0     # a gated fix this long after the last accepted
    #                                         one re-initialises the position
    use_can_yaw_rate: bool = True           # fuse CanVehicleData.yaw_rate when it is valid
    can_yaw_rate_std_rps: float = 0.005     # CAN gives no variance for the yaw rate
    max_lateral_std_m: float = 1.5          # position invalid while the 1-sigma across the
    #                                         heading exceeds this (a dead-reckoned coast that
    #                                         can no longer tell the lane)

    def __post_init__(self) -> None:
        for name in ("jerk_psd_m2ps5", "initial_accel_std_mps2", "can_accel_std_mps2",
                     "heading_rate_psd_deg2ps3", "heading_rate_tau_s",
                     "initial_heading_rate_std_dps", "speed_timeout_s", "position_timeout_s",
                     "max_position_std_m", "max_lateness_s", "min_speed_std_mps", "min_heading_std_deg",
                     "min_position_std_m", "position_gate_nis", "position_reset_after_s",
                     "can_yaw_rate_std_rps", "max_lateral_std_m"):
            value = getattr(self, name)
            if not _positive(value):
                raise FusionConfigError(
                    f"HostEstimatorConfig.{name}: must be a number > 0, got {value!r}")
        for name in ("heading_min_speed_mps", "position_psd_m2ps", "wheel_scale_initial_std",
                     "wheel_scale_psd_1ps"):
            value = getattr(self, name)
            if not _non_negative(value):
                raise FusionConfigError(
                    f"HostEstimatorConfig.{name}: must be a number >= 0, got {value!r}")
        value = self.wheel_scale_initial
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or not -0.5 <= value <= 0.5:
            raise FusionConfigError(
                f"HostEstimatorConfig.wheel_scale_initial: must be a number in [-0.5, 0.5], "
                f"got {value!r}")
        for name in ("use_can_accel", "use_can_yaw_rate"):
            if not isinstance(getattr(self, name), bool):
                raise FusionConfigError(f"HostEstimatorConfig.{name}: must be true or false, "
                                        f"got {getattr(self, name)!r}")


# ------------------------------------------------------------------ observations
def _check_scalar(kind: str, value: float, variance: float) -> None:
    if not (math.isfinite(value) and math.isfinite(variance) and variance > 0.0):
        raise FusionInputError(
            f"{kind}: need a finite value and a variance > 0, got {value!r}, {variance!r}")


@dataclass(frozen=True, slots=True)
class WheelSpeedObservation:
    """CAN wheel speed (m/s, variance m^2/s^2): ``(1 + wheel_scale) * speed``."""

    speed_mps: float
    variance: float

    def __post_init__(self) -> None:
        _check_scalar("WheelSpeedObservation", self.speed_mps, self.variance)


@dataclass(frozen=True, slots=True)
class SpeedObservation:
    """An unbiased ground speed (GNSS), m/s and m^2/s^2."""

    speed_mps: float
    variance: float

    def __post_init__(self) -> None:
        _check_scalar("SpeedObservation", self.speed_mps, self.variance)


@dataclass(frozen=True, slots=True)
class AccelObservation:
    """Longitudinal acceleration (CAN), m/s^2 and m^2/s^4."""

    accel_mps2: float
    variance: float

    def __post_init__(self) -> None:
        _check_scalar("AccelObservation", self.accel_mps2, self.variance)


@dataclass(frozen=True, slots=True)
class HeadingObservation:
    """Heading, radians clockwise from north, variance rad^2."""

    heading_rad: float
    variance: float

    def __post_init__(self) -> None:
        _check_scalar("HeadingObservation", self.heading_rad, self.variance)


@dataclass(frozen=True, slots=True)
class YawRateObservation:
    """Yaw rate (CAN), radians per second counter-clockwise (left) positive, variance rad^2/s^2."""

    yaw_rate_rps: float
    variance: float

    def __post_init__(self) -> None:
        _check_scalar("YawRateObservation", self.yaw_rate_rps, self.variance)


@dataclass(frozen=True, slots=True)
class PositionObservation:
    """A position fix in the map frame: ``enu_m`` (east, north, up) and its 3x3 covariance
    (m^2); the horizontal block must be positive definite and the up variance > 0."""

    enu_m: np.ndarray
    covariance: np.ndarray

    def __post_init__(self) -> None:
        enu = np.asarray(self.enu_m, dtype=float)
        cov = np.asarray(self.covariance, dtype=float)
        if enu.shape != (3,) or cov.shape != (3, 3) \
                or not (np.all(np.isfinite(enu)) and np.all(np.isfinite(cov))):
            raise FusionInputError(
                "PositionObservation: need a finite ENU point and 3x3 covariance")
        if not (cov[0, 0] > 0.0 and cov[0, 0] * cov[1, 1] - cov[0, 1] * cov[1, 0] > 0.0
                and cov[2, 2] > 0.0):
            raise FusionInputError("PositionObservation.covariance: horizontal block not "
                                   "positive definite or up variance not > 0")
        object.__setattr__(self, "enu_m", enu)
        object.__setattr__(self, "covariance", cov)


Observation = (WheelSpeedObservation | SpeedObservation | AccelObservation
               | HeadingObservation | YawRateObservation | PositionObservation)
OBSERVATION_TYPES = (WheelSpeedObservation, SpeedObservation, AccelObservation,
                      HeadingObservation, YawRateObservation, PositionObservation)
