"""Simulated forward radar (capability ``sensor``).

Reads the ground-truth surroundings from ``/<vehicle>/sim/surroundings`` (objects in the
host body frame, x forward, y left) and publishes ``carma_msgs/RadarObjectList`` on
``/<vehicle>/drivers/radar/objects`` after the :class:`RadarModel`:

* the sensor sits at ``mount_x_m``, ``mount_y_m`` from the host centre -- the vehicle's
  ``radar_offset_m``, which is also what sensor fusion uses, so the two cannot disagree --
  or, when the driver runs without a vehicle configuration, at the front bumper; the
  sensor frame is x forward, y left;
* field of view (full angle, centred on the sensor +x axis) and range limits, applied
  to the object's nearest point (a lead vehicle's rear face); like automotive forward
  radars (a wide near-range beam and a narrow far-range one) it also sees ``near_fov_deg``
  up to ``near_range_m``, so a car in the next lane a few metres ahead stays in view
  (default +-45 deg to 60 m, +-10 deg to 150 m; ``near_range_m: 0`` turns the mode off);
* Gaussian noise on range, azimuth and range rate, reported as the variances;
* missed detections (``detection_probability`` per object per scan);
* clutter: a Poisson number of false returns per scan, uniform over the field of view,
  with the range rate of stationary objects (so they look like roadside clutter);
* device track ids, stable while an object keeps being seen and forgotten after
  ``track_drop_s``; clutter gets fresh ids from the same counter, so an id says nothing
  about whether a return is real.

Occlusion is not modelled: an object behind another is still seen.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from carma.drivers.errors import DriverConfigError
from carma.drivers.health import StreamSpec
from carma.drivers.sim.base import SimDriver, SimDriverParams
from carma.msgs import carma_msgs, header, to_seconds

__all__ = ["RadarConfig", "RadarTarget", "RadarDetection", "RadarModel", "nearest_point",
           "SimRadarDriver", "SimRadarParams"]

_CLASS_UNKNOWN = 0
_UINT32_MAX = 2**32 - 1


@dataclass(frozen=True)
class RadarConfig:
    fov_deg: float = field(default=20.0, metadata={"min": 0.1, "max": 360.0, "unit": "deg",
                           "help": "full field of view (far range)"})
    near_fov_deg: float = field(default=90.0, metadata={"min": 0.0, "max": 360.0, "unit": "deg",
                                "help": "full field of view of the wide near-range mode"})
    near_range_m: float = field(default=60.0, metadata={"min": 0.0, "unit": "m",
                                "help": "range of the wide near-range mode (0: none)"})
    max_range_m: float = field(default=150.0, metadata={"min": 0.1, "unit": "m"})
    min_range_m: float = field(default=0.5, metadata={"min": 0.0, "unit": "m"})
    mount_x_m: float | None = field(default=None, metadata={"unit": "m", "help": (
        "sensor position ahead of the host centre (the body-frame origin of /<vehicle>/sim/surroundings); "
        "the platform passes the vehicle's radar_offset_m[0], the same value sensor fusion places "
        "detections with; default (driver run alone): the front bumper, half the host length from truth")})
    mount_y_m: float = field(default=0.0, metadata={"unit": "m"})
    range_sigma_m: float = field(default=0.25, metadata={"min": 0.0, "unit": "m"})
    azimuth_sigma_deg: float = field(default=0.25, metadata={"min": 0.0, "unit": "deg"})
    range_rate_sigma_mps: float = field(default=0.12, metadata={"min": 0.0, "unit": "m/s"})
    detection_probability: float = field(default=0.95, metadata={"min": 0.0, "max": 1.0})
    clutter_rate: float = field(default=0.1, metadata={"min": 0.0, "help": "mean false returns per scan"})
    report_size: bool = True
    report_class: bool = True
    track_drop_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s"})

    def __post_init__(self) -> None:
        for name in ("fov_deg", "max_range_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise DriverConfigError(f"radar: {name} must be > 0, got {value!r}")
        for name in ("near_fov_deg", "near_range_m", "min_range_m", "range_sigma_m", "azimuth_sigma_deg", "range_rate_sigma_mps",
                     "clutter_rate", "track_drop_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise DriverConfigError(f"radar: {name} must be >= 0, got {value!r}")
        for name in ("fov_deg", "near_fov_deg"):
            if getattr(self, name) > 360.0:
                raise DriverConfigError(f"radar: {name} must be <= 360, got {getattr(self, name)!r}")
        if self.near_range_m > self.max_range_m:
            raise DriverConfigError(
                f"radar: near_range_m {self.near_range_m} must be at most max_range_m {self.max_range_m}")
        if self.min_range_m >= self.max_range_m:
            raise DriverConfigError(
                f"radar: min_range_m {self.min_range_m} must be below max_range_m {self.max_range_m}")
        if not 0.0 <= self.detection_probability <= 1.0:
            raise DriverConfigError(
                f"radar: detection_probability must be in [0, 1], got {self.detection_probability!r}")

    @property
    def half_fov_rad(self) -> float:
        return math.radians(self.fov_deg) / 2.0

    @property
    def near_half_fov_rad(self) -> float:
        """Half the near-range field of view (0 without the mode)."""
        return math.radians(self.near_fov_deg) / 2.0 if self.near_range_m > 0.0 else 0.0

    def half_fov_at(self, range_m: float) -> float:
        """Half the field of view at ``range_m``: the wider of the modes that reach it."""
        if range_m <= self.near_range_m:
            return max(self.half_fov_rad, self.near_half_fov_rad)
        return self.half_fov_rad


@dataclass(frozen=True, slots=True)
class RadarTarget:
    """A true object as the world describes it (host body frame, relative velocity)."""

    id: int
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    length_m: float = 0.0
    width_m: float = 0.0
    heading_rad: float = 0.0
    object_class: int = _CLASS_UNKNOWN


@dataclass(frozen=True, slots=True)
class RadarDetection:
    """One reported return.  ``truth_id`` is the world id (None for clutter); never published."""

    id: int
    range_m: float
    azimuth_rad: float
    range_rate_mps: float
    range_variance: float
    azimuth_variance: float
    range_rate_variance: float
    length_m: float
    width_m: float
    object_class: int
    truth_id: int | None


def nearest_point(cx: float, cy: float, length_m: float, width_m: float, heading_rad: float) -> tuple[float, float]:
    """The point of an oriented rectangle (centre, size, heading) nearest the origin."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    # Origin in the object's frame.
    ox, oy = -(c * cx + s * cy), -(-s * cx + c * cy)
    qx = min(max(ox, -length_m / 2.0), length_m / 2.0)
    qy = min(max(oy, -width_m / 2.0), width_m / 2.0)
    return cx + c * qx - s * qy, cy + s * qx + c * qy


class RadarModel:
    """Ground truth -> radar returns (pure, seeded, time passed in)."""

    def __init__(self, config: RadarConfig, rng: np.random.Generator, host_length_m: float = 0.0) -> None:
        self.config = config
        self._rng = rng
        #: Used for the default mount (front bumper) when ``config.mount_x_m`` is None.
        self.host_length_m = host_length_m
        self._tracks: dict[int, tuple[int, float]] = {}  # truth id -> (device id, last detected)
        self._next_id = 1

    def _new_id(self) -> int:
        value = self._next_id
        self._next_id = 1 if self._next_id >= _UINT32_MAX else self._next_id + 1
        return value

    @property
    def mount_x_m(self) -> float:
        """Sensor position ahead of the host centre."""
        c = self.config
        return c.mount_x_m if c.mount_x_m is not None else self.host_length_m / 2.0

    def visible(self, target: RadarTarget) -> tuple[float, float, float] | None:
        """(range, azimuth, range rate) without noise if ``target`` is inside the coverage."""
        return self._visible(target, self._coverage())

    def _coverage(self) -> tuple[float, float, float, float, float, float, float]:
        """(mount x, mount y, min range, max range, near range, half FOV within the near
        range, half FOV beyond it): the configuration's derived geometry, once per scan
        (``RadarConfig.half_fov_at`` gives the same two half angles)."""
        c = self.config
        far = c.half_fov_rad
        return (self.mount_x_m, c.mount_y_m, c.min_range_m, c.max_range_m, c.near_range_m,
                max(far, c.near_half_fov_rad), far)

    @staticmethod
    def _visible(target: RadarTarget, coverage: tuple[float, float, float, float, float, float, float]
                 ) -> tuple[float, float, float] | None:
        mount_x, mount_y, min_range, max_range, near_range, half_near, half_far = coverage
        px, py = nearest_point(target.x_m - mount_x, target.y_m - mount_y,
                               target.length_m, target.width_m, target.heading_rad)
        rng_m = math.hypot(px, py)
        if rng_m < min_range or rng_m > max_range:
            return None
        azimuth = math.atan2(py, px)
        if abs(azimuth) > (half_near if rng_m <= near_range else half_far):
            return None
        range_rate = (px * target.vx_mps + py * target.vy_mps) / rng_m
        return rng_m, azimuth, range_rate

    def scan(self, targets: Iterable[RadarTarget], host_speed_mps: float, now: float) -> list[RadarDetection]:
        """One scan: the returns sorted by range."""
        c = self.config
        r_var = c.range_sigma_m**2
        a_sig = math.radians(c.azimuth_sigma_deg)
        a_var = a_sig**2
        rr_var = c.range_rate_sigma_mps**2
        out: list[RadarDetection] = []
        coverage = self._coverage()
        visible = self._visible
        for target in targets:
            seen = visible(target, coverage)
            if seen is None:
                continue
            if self._rng.random() >= c.detection_probability:
                continue  # missed this scan; the track id is kept for track_drop_s
            rng_m, azimuth, range_rate = seen
            track = self._tracks.get(target.id)
            device_id = track[0] if track is not None and now - track[1] <= c.track_drop_s else self._new_id()
            self._tracks[target.id] = (device_id, now)
            out.append(RadarDetection(
                id=device_id,
                range_m=max(0.0, rng_m + self._rng.normal(0.0, c.range_sigma_m)) if r_var else rng_m,
                azimuth_rad=azimuth + self._rng.normal(0.0, a_sig) if a_var else azimuth,
                range_rate_mps=range_rate + self._rng.normal(0.0, c.range_rate_sigma_mps) if rr_var else range_rate,
                range_variance=max(r_var, 1e-6), azimuth_variance=max(a_var, 1e-8),
                range_rate_variance=max(rr_var, 1e-6),
                length_m=target.length_m if c.report_size else 0.0,
                width_m=target.width_m if c.report_size else 0.0,
                object_class=target.object_class if c.report_class else _CLASS_UNKNOWN,
                truth_id=target.id,
            ))
        for _ in range(int(self._rng.poisson(c.clutter_rate)) if c.clutter_rate > 0.0 else 0):
            rng_m = float(self._rng.uniform(c.min_range_m, c.max_range_m))
            half = c.half_fov_at(rng_m)
            azimuth = float(self._rng.uniform(-half, half))
            range_rate = -host_speed_mps * math.cos(azimuth) + (
                self._rng.normal(0.0, c.range_rate_sigma_mps) if rr_var else 0.0)
            out.append(RadarDetection(
                id=self._new_id(), range_m=rng_m, azimuth_rad=azimuth, range_rate_mps=range_rate,
                range_variance=max(r_var, 1e-6), azimuth_variance=max(a_var, 1e-8),
                range_rate_variance=max(rr_var, 1e-6), length_m=0.0, width_m=0.0,
                object_class=_CLASS_UNKNOWN, truth_id=None,
            ))
        for truth_id, (_, last) in list(self._tracks.items()):
            if now - last > c.track_drop_s:
                del self._tracks[truth_id]
        out.sort(key=lambda d: d.range_m)
        return out


@dataclass
class SimRadarParams(SimDriverParams):
    scan_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "max": 100.0, "unit": "Hz"})
    surroundings_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "unit": "Hz"})
    truth_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "unit": "Hz",
                                 "help": "host speed for clutter range rates; optional stream"})
    radar: RadarConfig = field(default_factory=RadarConfig)
    objects_topic: str = "radar/objects"


class SimRadarDriver(SimDriver):
    """Forward object radar (capability ``sensor``)."""

    Params = SimRadarParams
    capabilities = ("sensor",)
    default_device_name = "radar"

    def declared_streams(self) -> tuple[StreamSpec, ...]:
        p = self.params
        return (StreamSpec("surroundings", p.surroundings_rate_hz),
                StreamSpec("truth", p.truth_rate_hz, required=False))

    def setup_device(self) -> None:
        p = self.params
        self._model = RadarModel(p.radar, self.noise_rng)
        self._targets: list[RadarTarget] = []
        self._targets_s = -math.inf
        self._targets_epoch_s = -math.inf
        self._host_speed_mps = 0.0
        self._pub = self.create_api_publisher(carma_msgs.RadarObjectList, p.objects_topic)
        self.create_device_subscription(carma_msgs.SimObjectList, self.sim_topic("surroundings"),
                                        self._on_surroundings, stream="surroundings")
        self.create_device_subscription(carma_msgs.SimVehicleTruth, self.sim_topic("truth"),
                                        self._on_truth, stream="truth")
        self.create_timer(1.0 / p.scan_rate_hz, self._scan)

    def post_device(self) -> str:
        return f"radar head on {self.sim_topic('surroundings')}"

    def _on_surroundings(self, msg: Any) -> None:
        self._targets = [
            RadarTarget(int(o.id), float(o.x_m), float(o.y_m), float(o.vx_mps), float(o.vy_mps),
                        float(o.length_m), float(o.width_m), float(o.heading_rad), int(o.object_class))
            for o in msg.objects
        ]
        self._targets_s = self.now()
        self._targets_epoch_s = to_seconds(msg.header.stamp)

    def _on_truth(self, msg: Any) -> None:
        self._host_speed_mps = float(msg.speed_mps)
        self._model.host_length_m = float(msg.length_m)

    def _scan(self) -> None:
        now = self.now()
        if not self.device_delivers or now - self._targets_s > 2.0 / self.params.surroundings_rate_hz + 1e-9:
            return
        c = self.params.radar
        detections = self._model.scan(self._targets, self._host_speed_mps, now)
        self._pub.publish(carma_msgs.RadarObjectList(
            header=header(self._targets_epoch_s, "radar"),  # the scan's measurement epoch
            objects=[carma_msgs.RadarObject(
                id=d.id, range_m=d.range_m, azimuth_rad=d.azimuth_rad, range_rate_mps=d.range_rate_mps,
                range_variance=d.range_variance, azimuth_variance=d.azimuth_variance,
                range_rate_variance=d.range_rate_variance, length_m=d.length_m, width_m=d.width_m,
                object_class=d.object_class,
            ) for d in detections],
            max_range_m=c.max_range_m, fov_rad=math.radians(c.fov_deg),
            near_range_m=c.near_range_m if c.near_fov_deg > 0.0 else 0.0,
            near_fov_rad=math.radians(c.near_fov_deg) if c.near_range_m > 0.0 else 0.0,
        ))
