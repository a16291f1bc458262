"""Plain input records for the fusion core, free of any runtime or message dependency.

Each record mirrors one driver or V2X message (field names match the ``.msg`` files)
and has a ``from_msg`` constructor that reads those fields by name, so the node passes
messages straight through and tests build records by hand.  Values stay in the device's
units here; the estimators normalise them (see :mod:`.units`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from carma.environment.sensor_fusion.errors import FusionInputError
from carma.environment.sensor_fusion.units import require_finite, require_variance

__all__ = [
    "CLASS_UNKNOWN",
    "CLASS_VEHICLE",
    "CLASS_PEDESTRIAN",
    "CLASS_CYCLIST",
    "CLASS_STATIC",
    "HostPose",
    "RadarMount",
    "RadarDetection",
    "RadarScan",
    "BsmReport",
    "GnssReading",
    "CanReading",
    "stamp_to_s",
]

# Object classes, equal to carma_msgs/ExternalObject CLASS_* constants.
CLASS_UNKNOWN = 0
CLASS_VEHICLE = 1
CLASS_PEDESTRIAN = 2
CLASS_CYCLIST = 3
CLASS_STATIC = 4
_CLASSES = (CLASS_UNKNOWN, CLASS_VEHICLE, CLASS_PEDESTRIAN, CLASS_CYCLIST, CLASS_STATIC)


def stamp_to_s(stamp: Any) -> float:
    """Seconds from a ``builtin_interfaces/Time``-like object (``sec``, ``nanosec``)."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def _zeros2() -> np.ndarray:
    return np.zeros((2, 2))


@dataclass(frozen=True, slots=True)
class HostPose:
    """The host vehicle in the map frame at ``stamp_s``; places radar detections.

    ``yaw_rad`` is ENU yaw (counter-clockwise from east).  The variances describe the
    host estimate's uncertainty and are propagated into radar measurement noise.
    """

    stamp_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    yaw_rate_rps: float = 0.0
    position_covariance: np.ndarray = field(default_factory=_zeros2)
    yaw_variance_rad2: float = 0.0
    speed_variance: float = 0.0

    def __post_init__(self) -> None:
        for name in ("stamp_s", "x_m", "y_m", "yaw_rad", "speed_mps", "yaw_rate_rps"):
            require_finite(getattr(self, name), f"HostPose.{name}")
        require_variance(self.yaw_variance_rad2, "HostPose.yaw_variance_rad2", allow_zero=True)
        require_variance(self.speed_variance, "HostPose.speed_variance", allow_zero=True)
        cov = np.asarray(self.position_covariance, dtype=float)
        if cov.shape != (2, 2) or not np.all(np.isfinite(cov)) or cov[0, 0] < 0 or cov[1, 1] < 0:
            raise FusionInputError("HostPose.position_covariance: need a finite 2x2 covariance")
        object.__setattr__(self, "position_covariance", cov)


@dataclass(frozen=True, slots=True)
class RadarMount:
    """Where a radar sits on the host, in base_link (x forward, y left), yaw CCW."""

    x_m: float = 2.0
    y_m: float = 0.0
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "yaw_rad"):
            require_finite(getattr(self, name), f"RadarMount.{name}")


@dataclass(frozen=True, slots=True)
class RadarDetection:
    """One radar object in the sensor frame (mirrors carma_msgs/RadarObject).

    ``range_m`` is to the reflecting point nearest the sensor (a lead vehicle's rear
    face); the tracker moves it to the object's centre using the object's size.
    Variances below the floors in :mod:`.measurement` are raised to them (no sensor is
    exact, and a zero variance would make the filter singular).
    """

    range_m: float
    azimuth_rad: float
    range_rate_mps: float
    range_variance: float
    azimuth_variance: float
    range_rate_variance: float
    length_m: float = 0.0
    width_m: float = 0.0
    object_class: int = CLASS_UNKNOWN
    device_id: int = 0

    def validate(self, where: str = "RadarObject") -> None:
        """Raise :class:`FusionInputError` naming the first bad field."""
        for name in ("range_m", "azimuth_rad", "range_rate_mps", "length_m", "width_m"):
            require_finite(getattr(self, name), f"{where}.{name}")
        if self.range_m < 0.0:
            raise FusionInputError(f"{where}.range_m: negative range {self.range_m}")
        if self.length_m < 0.0 or self.width_m < 0.0:
            raise FusionInputError(f"{where}: negative size {self.length_m} x {self.width_m}")
        for name in ("range_variance", "azimuth_variance", "range_rate_variance"):
            require_variance(getattr(self, name), f"{where}.{name}", allow_zero=True)
        if self.object_class not in _CLASSES:
            raise FusionInputError(f"{where}.object_class: unknown class {self.object_class}")

    @classmethod
    def from_msg(cls, msg: Any) -> RadarDetection:
        return cls(
            range_m=msg.range_m, azimuth_rad=msg.azimuth_rad, range_rate_mps=msg.range_rate_mps,
            range_variance=msg.range_variance, azimuth_variance=msg.azimuth_variance,
            range_rate_variance=msg.range_rate_variance, length_m=msg.length_m,
            width_m=msg.width_m, object_class=int(msg.object_class), device_id=int(msg.id),
        )


@dataclass(frozen=True, slots=True)
class RadarScan:
    """One radar frame: detections at ``stamp_s`` and what the radar could see."""

    stamp_s: float
    detections: Sequence[RadarDetection]
    max_range_m: float
    fov_rad: float
    near_range_m: float = 0.0   # a wide near-range mode up to this range (0: none)
    near_fov_rad: float = 0.0   # its full field of view

    def validate(self) -> None:
        require_finite(self.stamp_s, "RadarObjectList.header.stamp")
        max_range = require_finite(self.max_range_m, "RadarObjectList.max_range_m")
        fov = require_finite(self.fov_rad, "RadarObjectList.fov_rad")
        if max_range <= 0.0:
            raise FusionInputError(f"RadarObjectList.max_range_m: must be > 0, got {max_range}")
        if not 0.0 < fov <= 2.0 * math.pi:
            raise FusionInputError(f"RadarObjectList.fov_rad: must be in (0, 2 pi], got {fov}")
        near_range = require_finite(self.near_range_m, "RadarObjectList.near_range_m")
        near_fov = require_finite(self.near_fov_rad, "RadarObjectList.near_fov_rad")
        if near_range < 0.0:
            raise FusionInputError(f"RadarObjectList.near_range_m: must be >= 0, got {near_range}")
        if not 0.0 <= near_fov <= 2.0 * math.pi:
            raise FusionInputError(f"RadarObjectList.near_fov_rad: must be in [0, 2 pi], got {near_fov}")
        for i, det in enumerate(self.detections):
            det.validate(f"RadarObjectList.objects[{i}]")

    def covers(self, range_m: float, azimuth_rad: float) -> bool:
        """True when a point at this range and azimuth (sensor frame) was in view: inside the
        far field of view, or inside the wide near-range one."""
        if range_m > self.max_range_m:
            return False
        if abs(azimuth_rad) <= 0.5 * self.fov_rad:
            return True
        return range_m <= self.near_range_m and abs(azimuth_rad) <= 0.5 * self.near_fov_rad

    @classmethod
    def from_msg(cls, msg: Any) -> RadarScan:
        return cls(
            stamp_s=stamp_to_s(msg.header.stamp),
            detections=tuple(RadarDetection.from_msg(o) for o in msg.objects),
            max_range_m=msg.max_range_m, fov_rad=msg.fov_rad,
            near_range_m=msg.near_range_m, near_fov_rad=msg.near_fov_rad,
        )


_BSM_OPTIONAL_FIELDS = ("elevation_m", "speed_mps", "heading_deg", "accel_mps2", "length_m",
                        "width_m", "position_semi_major_m", "position_semi_minor_m",
                        "position_orientation_deg")


def _finite_float(value: object) -> bool:
    """The common case of a check, without building its error message: a finite float."""
    return type(value) is float and math.isfinite(value)


@dataclass(slots=True)
class BsmReport:
    """A neighbour's Basic Safety Message, decoded to SI; ``None`` means "not known".

    ``bsm_id`` is the temporary id as a hex string.  The position is the vehicle's
    reference point, taken as its centre.  ``position_semi_major_m`` and ``_minor_m``
    are one-sigma axes of the sender's position error ellipse and
    ``position_orientation_deg`` the major axis' heading (clockwise from north).

    Made per received BSM (not frozen: that costs several microseconds per BSM); treat
    it as read-only.
    """

    bsm_id: str
    stamp_s: float
    latitude_deg: float
    longitude_deg: float
    elevation_m: float | None = None
    speed_mps: float | None = None
    heading_deg: float | None = None
    accel_mps2: float | None = None
    length_m: float | None = None
    width_m: float | None = None
    position_semi_major_m: float | None = None
    position_semi_minor_m: float | None = None
    position_orientation_deg: float | None = None

    def validate(self) -> None:
        if not isinstance(self.bsm_id, str) or not self.bsm_id:
            raise FusionInputError(f"BSM.bsm_id: need a non-empty hex string, got {self.bsm_id!r}")
        try:
            int(self.bsm_id, 16)
        except ValueError as exc:
            raise FusionInputError(f"BSM.bsm_id: not hex ({self.bsm_id!r})") from exc
        where = f"BSM[{self.bsm_id}]"
        for name, value in (("stamp_s", self.stamp_s), ("latitude_deg", self.latitude_deg),
                            ("longitude_deg", self.longitude_deg)):
            if not _finite_float(value):
                require_finite(value, f"{where}.{name}")     # raises, naming the field
        lat, lon = float(self.latitude_deg), float(self.longitude_deg)
        if not -90.0 <= lat <= 90.0:
            raise FusionInputError(f"{where}.latitude_deg: out of range ({lat})")
        if not -180.0 <= lon <= 180.0:
            raise FusionInputError(f"{where}.longitude_deg: out of range ({lon})")
        optional = (self.elevation_m, self.speed_mps, self.heading_deg, self.accel_mps2,
                    self.length_m, self.width_m, self.position_semi_major_m,
                    self.position_semi_minor_m, self.position_orientation_deg)
        isfinite = math.isfinite
        for value in optional:
            if value is not None and not (type(value) is float and isfinite(value)):
                for name, item in zip(_BSM_OPTIONAL_FIELDS, optional):   # name the field
                    if item is not None and not _finite_float(item):
                        require_finite(item, f"{where}.{name}")
                break
        for name, value in (("speed_mps", self.speed_mps), ("length_m", self.length_m),
                            ("width_m", self.width_m)):
            if value is not None and value < 0.0:
                raise FusionInputError(f"{where}.{name}: negative ({value})")
        axes = (self.position_semi_major_m, self.position_semi_minor_m)
        if (axes[0] is None) != (axes[1] is None):
            raise FusionInputError(f"{where}: give both position semi-axes or neither")
        if axes[0] is not None and (axes[0] <= 0.0 or axes[1] <= 0.0):
            raise FusionInputError(f"{where}: position semi-axes must be > 0, got {axes}")


def _check_covariance9(values: Any, field_name: str) -> np.ndarray:
    cov = np.asarray(values, dtype=float).reshape(-1)
    if cov.shape != (9,) or not np.all(np.isfinite(cov)):
        raise FusionInputError(f"{field_name}: need 9 finite values (3x3 ENU, row-major)")
    cov = cov.reshape(3, 3)
    if cov[0, 0] < 0.0 or cov[1, 1] < 0.0 or cov[2, 2] < 0.0:
        raise FusionInputError(f"{field_name}: variances must be >= 0")
    return 0.5 * (cov + cov.T)


@dataclass(frozen=True, slots=True)
class GnssReading:
    """A position fix (mirrors carma_msgs/GnssFix); speed in ``speed_unit``."""

    STATUS_NO_FIX = 0
    STATUS_FIX = 1

    stamp_s: float
    status: int
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    position_covariance: Sequence[float]
    heading_deg: float
    heading_variance_deg2: float
    speed: float
    speed_unit: str
    speed_variance: float

    def position_covariance_enu(self) -> np.ndarray:
        """The 3x3 ENU covariance (m^2), validated."""
        return _check_covariance9(self.position_covariance, "GnssFix.position_covariance")

    def validate_position(self) -> None:
        require_finite(self.stamp_s, "GnssFix.header.stamp")
        lat = require_finite(self.latitude_deg, "GnssFix.latitude_deg")
        lon = require_finite(self.longitude_deg, "GnssFix.longitude_deg")
        require_finite(self.altitude_m, "GnssFix.altitude_m")
        if not -90.0 <= lat <= 90.0:
            raise FusionInputError(f"GnssFix.latitude_deg: out of range ({lat})")
        if not -180.0 <= lon <= 180.0:
            raise FusionInputError(f"GnssFix.longitude_deg: out of range ({lon})")
        self.position_covariance_enu()

    @classmethod
    def from_msg(cls, msg: Any) -> GnssReading:
        return cls(
            stamp_s=stamp_to_s(msg.header.stamp), status=int(msg.status),
            latitude_deg=msg.latitude_deg, longitude_deg=msg.longitude_deg,
            altitude_m=msg.altitude_m, position_covariance=tuple(msg.position_covariance),
            heading_deg=msg.heading_deg, heading_variance_deg2=msg.heading_variance_deg2,
            speed=msg.speed, speed_unit=msg.speed_unit, speed_variance=msg.speed_variance,
        )


@dataclass(frozen=True, slots=True)
class CanReading:
    """Vehicle data from the CAN bus (mirrors carma_msgs/CanVehicleData), in bus units."""

    stamp_s: float
    wheel_speed: float
    wheel_speed_unit: str
    wheel_speed_variance: float
    accel: float = 0.0
    accel_unit: str = "m/s^2"
    brake_position: float = 0.0
    throttle_position: float = 0.0
    acc_switch_on: bool = False
    driver_override: bool = False
    yaw_rate: float = 0.0              # counter-clockwise (left) positive, in yaw_rate_unit
    yaw_rate_unit: str = "rad/s"
    yaw_rate_valid: bool = False

    @classmethod
    def from_msg(cls, msg: Any) -> CanReading:
        return cls(
            stamp_s=stamp_to_s(msg.header.stamp), wheel_speed=msg.wheel_speed,
            wheel_speed_unit=msg.wheel_speed_unit, wheel_speed_variance=msg.wheel_speed_variance,
            accel=msg.accel, accel_unit=msg.accel_unit, brake_position=msg.brake_position,
            throttle_position=msg.throttle_position, acc_switch_on=bool(msg.acc_switch_on),
            driver_override=bool(msg.driver_override), yaw_rate=msg.yaw_rate,
            yaw_rate_unit=msg.yaw_rate_unit or "rad/s", yaw_rate_valid=bool(msg.yaw_rate_valid),
        )
