"""Simulated position driver: a GNSS/INS receiver on the simulated device bus.

Reads the vehicle's ground truth from ``/<vehicle>/sim/truth`` and publishes
``carma_msgs/GnssFix`` on ``/<vehicle>/drivers/gnss/fix`` at ``rate_hz``, after the
:class:`GnssNoiseModel`: white position noise (per axis, east/north/up), a constant bias,
an optional first-order Gauss-Markov bias drift, heading and speed noise, and random
loss of fix (published as ``STATUS_NO_FIX``, as a receiver does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from carma.drivers.errors import DriverConfigError
from carma.drivers.health import StreamSpec
from carma.drivers.sim.base import SimDriver, SimDriverParams
from carma.drivers.units import SPEED_UNITS, speed_from_mps
from carma.msgs import carma_msgs, header, to_seconds

__all__ = ["GnssNoiseConfig", "GnssSample", "GnssNoiseModel", "SimGnssDriver", "SimGnssParams",
           "enu_offset_to_geodetic"]

_WGS84_A_M = 6378137.0
_WGS84_E2 = 6.69437999014e-3


def enu_offset_to_geodetic(lat_deg: float, lon_deg: float, alt_m: float,
                           east_m: float, north_m: float, up_m: float) -> tuple[float, float, float]:
    """Shift a geodetic position by a small local ENU offset, through the local radii of curvature.

    Meant for GNSS errors (metres): the error is below 1 um at 5 m and grows with the
    Earth's curvature as d^2 / 2R (0.2 mm at 50 m)."""
    phi = math.radians(lat_deg)
    s2 = math.sin(phi) ** 2
    w = math.sqrt(1.0 - _WGS84_E2 * s2)
    meridian_m = _WGS84_A_M * (1.0 - _WGS84_E2) / w**3
    normal_m = _WGS84_A_M / w
    dlat = math.degrees(north_m / (meridian_m + alt_m))
    cos_phi = math.cos(phi)
    dlon = math.degrees(east_m / ((normal_m + alt_m) * cos_phi)) if abs(cos_phi) > 1e-12 else 0.0
    return lat_deg + dlat, lon_deg + dlon, alt_m + up_m


def _nonneg(default: float, unit: str, help_: str) -> Any:
    return field(default=default, metadata={"min": 0.0, "unit": unit, "help": help_})


@dataclass(frozen=True)
class GnssNoiseConfig:
    """GNSS error model.  Sigmas are 1-sigma per axis (not CEP or 2DRMS)."""

    horizontal_sigma_m: float = _nonneg(0.5, "m", "white noise, east and north each")
    vertical_sigma_m: float = _nonneg(1.0, "m", "white noise, up")
    bias_east_m: float = field(default=0.0, metadata={"unit": "m", "help": "constant bias"})
    bias_north_m: float = field(default=0.0, metadata={"unit": "m"})
    bias_up_m: float = field(default=0.0, metadata={"unit": "m"})
    bias_drift_sigma_m: float = _nonneg(0.0, "m", "stationary sigma of the Gauss-Markov bias, per axis")
    bias_drift_tau_s: float = field(default=60.0, metadata={"min": 1e-3, "unit": "s",
                                    "help": "correlation time of the bias drift"})
    heading_sigma_deg: float = _nonneg(0.5, "deg", "white noise on heading")
    speed_sigma_mps: float = _nonneg(0.05, "m/s", "white noise on ground speed")
    dropout_probability: float = field(default=0.0, metadata={"min": 0.0, "max": 1.0,
                                       "help": "probability that one fix is lost"})

    def __post_init__(self) -> None:
        for name in ("horizontal_sigma_m", "vertical_sigma_m", "bias_drift_sigma_m",
                     "heading_sigma_deg", "speed_sigma_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise DriverConfigError(f"gnss noise: {name} must be >= 0, got {value!r}")
        if not (math.isfinite(self.bias_drift_tau_s) and self.bias_drift_tau_s > 0.0):
            raise DriverConfigError(f"gnss noise: bias_drift_tau_s must be > 0, got {self.bias_drift_tau_s!r}")
        if not 0.0 <= self.dropout_probability <= 1.0:
            raise DriverConfigError(
                f"gnss noise: dropout_probability must be in [0, 1], got {self.dropout_probability!r}")

    @property
    def reported_covariance_enu_m2(self) -> tuple[float, ...]:
        """Row-major 3x3 ENU covariance the receiver reports (white noise plus bias drift).

        The constant bias is by definition unknown to the receiver and not included."""
        h = self.horizontal_sigma_m**2 + self.bias_drift_sigma_m**2
        v = self.vertical_sigma_m**2 + self.bias_drift_sigma_m**2
        return (h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, v)


@dataclass(frozen=True, slots=True)
class GnssSample:
    """One receiver output: position with covariance, heading, ground speed."""

    has_fix: bool
    latitude_deg: float = 0.0
    longitude_deg: float = 0.0
    altitude_m: float = 0.0
    position_covariance: tuple[float, ...] = (0.0,) * 9
    heading_deg: float = 0.0
    heading_variance_deg2: float = 0.0
    speed_mps: float = 0.0
    speed_variance: float = 0.0
    error_enu_m: tuple[float, float, float] = (0.0, 0.0, 0.0)


class GnssNoiseModel:
    """Turns true position/heading/speed into receiver outputs (pure, seeded, time passed in)."""

    def __init__(self, config: GnssNoiseConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._drift = np.zeros(3)
        self._last_s: float | None = None
        if config.bias_drift_sigma_m > 0.0:
            self._drift = rng.normal(0.0, config.bias_drift_sigma_m, 3)

    def _advance_drift(self, now: float) -> None:
        c = self.config
        if c.bias_drift_sigma_m <= 0.0:
            return
        dt = 0.0 if self._last_s is None else max(0.0, now - self._last_s)
        if dt > 0.0:
            phi = math.exp(-dt / c.bias_drift_tau_s)
            q = c.bias_drift_sigma_m * math.sqrt(1.0 - phi * phi)
            self._drift = phi * self._drift + self._rng.normal(0.0, q, 3)

    def sample(self, latitude_deg: float, longitude_deg: float, altitude_m: float,
               heading_deg: float, speed_mps: float, now: float) -> GnssSample:
        """The receiver's output for the true state at ``now``."""
        c = self.config
        self._advance_drift(now)
        self._last_s = now
        if c.dropout_probability > 0.0 and self._rng.random() < c.dropout_probability:
            return GnssSample(has_fix=False)
        white = self._rng.normal(0.0, 1.0, 3) * (c.horizontal_sigma_m, c.horizontal_sigma_m, c.vertical_sigma_m)
        error = white + self._drift + (c.bias_east_m, c.bias_north_m, c.bias_up_m)
        lat, lon, alt = enu_offset_to_geodetic(latitude_deg, longitude_deg, altitude_m,
                                               float(error[0]), float(error[1]), float(error[2]))
        heading = (heading_deg + self._rng.normal(0.0, c.heading_sigma_deg)) % 360.0 \
            if c.heading_sigma_deg > 0.0 else heading_deg % 360.0
        speed = speed_mps + self._rng.normal(0.0, c.speed_sigma_mps) if c.speed_sigma_mps > 0.0 else speed_mps
        return GnssSample(
            has_fix=True, latitude_deg=lat, longitude_deg=lon, altitude_m=alt,
            position_covariance=c.reported_covariance_enu_m2,
            heading_deg=heading, heading_variance_deg2=c.heading_sigma_deg**2,
            speed_mps=max(0.0, speed), speed_variance=c.speed_sigma_mps**2,
            error_enu_m=(float(error[0]), float(error[1]), float(error[2])),
        )


@dataclass
class SimGnssParams(SimDriverParams):
    rate_hz: float = field(default=10.0, metadata={"min": 0.1, "max": 100.0, "unit": "Hz"})
    truth_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "unit": "Hz",
                                 "help": "expected rate of /<vehicle>/sim/truth (device data rate)"})
    speed_unit: str = field(default="m/s", metadata={"choices": tuple(SPEED_UNITS)})
    noise: GnssNoiseConfig = field(default_factory=GnssNoiseConfig)
    fix_topic: str = "gnss/fix"


class SimGnssDriver(SimDriver):
    """Position driver (capability ``position``) for the simulated vehicle."""

    Params = SimGnssParams
    capabilities = ("position",)
    default_device_name = "gnss"

    def declared_streams(self) -> tuple[StreamSpec, ...]:
        return (StreamSpec("truth", self.params.truth_rate_hz),)

    def setup_device(self) -> None:
        p = self.params
        self._model = GnssNoiseModel(p.noise, self.noise_rng)
        self._truth: Any = None
        self._truth_s = -math.inf
        self._unit_factor = SPEED_UNITS[p.speed_unit]
        self._fix_pub = self.create_api_publisher(carma_msgs.GnssFix, p.fix_topic)
        self.create_device_subscription(carma_msgs.SimVehicleTruth, self.sim_topic("truth"),
                                        self._on_truth, stream="truth")
        self.create_timer(1.0 / p.rate_hz, self._publish_fix)

    def post_device(self) -> str:
        return f"receiver on {self.sim_topic('truth')}"

    def _on_truth(self, truth: Any) -> None:
        self._truth = truth
        self._truth_s = self.now()

    def _publish_fix(self) -> None:
        now = self.now()
        # A receiver outputs only while it computes solutions: no fresh device data, no fix.
        if not self.device_delivers or self._truth is None or now - self._truth_s > 2.0 / self.params.truth_rate_hz + 1e-9:
            return
        t = self._truth
        # A receiver stamps a solution with its measurement epoch: the truth it came from.
        epoch = to_seconds(t.header.stamp)
        s = self._model.sample(t.latitude_deg, t.longitude_deg, t.altitude_m, t.heading_deg, t.speed_mps, now)
        if not s.has_fix:
            self._fix_pub.publish(carma_msgs.GnssFix(header=header(epoch, "gnss"),
                                                     status=carma_msgs.GnssFix.STATUS_NO_FIX,
                                                     speed_unit=self.params.speed_unit))
            return
        k = self._unit_factor
        self._fix_pub.publish(carma_msgs.GnssFix(
            header=header(epoch, "gnss"), status=carma_msgs.GnssFix.STATUS_FIX,
            latitude_deg=s.latitude_deg, longitude_deg=s.longitude_deg, altitude_m=s.altitude_m,
            position_covariance=np.asarray(s.position_covariance, dtype=np.float64),
            heading_deg=s.heading_deg, heading_variance_deg2=s.heading_variance_deg2,
            speed=speed_from_mps(s.speed_mps, self.params.speed_unit),
            speed_unit=self.params.speed_unit, speed_variance=s.speed_variance * k * k,
        ))
