"""Simulated GNSS: noise statistics match the configuration; the node and injected faults."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.errors import DriverConfigError
from carma.drivers.sim.gnss import GnssNoiseConfig, GnssNoiseModel, SimGnssDriver, enu_offset_to_geodetic
from carma.msgs import carma_msgs, header

LAT, LON, ALT = 38.95, -77.15, 80.0
N = 5000


def errors_enu(config: GnssNoiseConfig, n: int = N, dt: float = 0.1, seed: int = 3) -> np.ndarray:
    """Position errors measured independently (pymap3d) from the model's lat/lon/alt output."""
    model = GnssNoiseModel(config, np.random.default_rng(seed))
    out = []
    for k in range(n):
        s = model.sample(LAT, LON, ALT, 90.0, 20.0, k * dt)
        if s.has_fix:
            out.append(pymap3d.geodetic2enu(s.latitude_deg, s.longitude_deg, s.altitude_m, LAT, LON, ALT))
    return np.array(out)


@pytest.mark.parametrize("h_sigma,v_sigma", [(0.5, 1.0), (2.0, 3.0), (0.05, 0.1)])
def test_position_noise_sigma_matches_config(h_sigma: float, v_sigma: float) -> None:
    err = errors_enu(GnssNoiseConfig(horizontal_sigma_m=h_sigma, vertical_sigma_m=v_sigma))
    np.testing.assert_allclose(err.std(axis=0), [h_sigma, h_sigma, v_sigma], rtol=0.05)


@pytest.mark.parametrize("h_sigma", [0.5, 2.0])
def test_position_noise_is_zero_mean_without_bias(h_sigma: float) -> None:
    err = errors_enu(GnssNoiseConfig(horizontal_sigma_m=h_sigma, vertical_sigma_m=h_sigma))
    assert np.all(np.abs(err.mean(axis=0)) < 4 * h_sigma / math.sqrt(N))


def test_constant_bias_shifts_the_mean() -> None:
    cfg = GnssNoiseConfig(horizontal_sigma_m=0.5, vertical_sigma_m=0.5,
                          bias_east_m=1.5, bias_north_m=-0.7, bias_up_m=2.0)
    err = errors_enu(cfg)
    np.testing.assert_allclose(err.mean(axis=0), [1.5, -0.7, 2.0], atol=4 * 0.5 / math.sqrt(N))


def test_bias_drift_has_configured_sigma_and_correlation_time() -> None:
    cfg = GnssNoiseConfig(horizontal_sigma_m=0.0, vertical_sigma_m=0.0, heading_sigma_deg=0.0,
                          speed_sigma_mps=0.0, bias_drift_sigma_m=1.0, bias_drift_tau_s=5.0)
    err = errors_enu(cfg, n=40000, dt=0.1)
    east = err[:, 0]
    assert east.std() == pytest.approx(1.0, rel=0.15)
    lag = 50  # one correlation time at 10 Hz
    rho = np.corrcoef(east[:-lag], east[lag:])[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.1)


@pytest.mark.parametrize("p", [0.0, 0.2, 0.5])
def test_dropout_fraction_matches_probability(p: float) -> None:
    model = GnssNoiseModel(GnssNoiseConfig(dropout_probability=p), np.random.default_rng(5))
    lost = sum(not model.sample(LAT, LON, ALT, 0.0, 10.0, k * 0.1).has_fix for k in range(N))
    se = math.sqrt(p * (1 - p) / N)
    assert abs(lost / N - p) <= 4 * se + 1e-12


def test_heading_and_speed_noise_match_config() -> None:
    model = GnssNoiseModel(GnssNoiseConfig(heading_sigma_deg=2.0, speed_sigma_mps=0.3), np.random.default_rng(9))
    samples = [model.sample(LAT, LON, ALT, 180.0, 20.0, k * 0.1) for k in range(N)]
    heading = np.array([s.heading_deg for s in samples])
    speed = np.array([s.speed_mps for s in samples])
    assert heading.std() == pytest.approx(2.0, rel=0.05) and abs(heading.mean() - 180.0) < 0.1
    assert speed.std() == pytest.approx(0.3, rel=0.05) and abs(speed.mean() - 20.0) < 0.02


def test_heading_wraps_into_0_360() -> None:
    model = GnssNoiseModel(GnssNoiseConfig(heading_sigma_deg=5.0), np.random.default_rng(1))
    headings = [model.sample(LAT, LON, ALT, 359.0, 20.0, k * 0.1).heading_deg for k in range(500)]
    assert min(headings) >= 0.0 and max(headings) < 360.0 and min(headings) < 10.0


def test_reported_covariance_is_the_configured_noise() -> None:
    cfg = GnssNoiseConfig(horizontal_sigma_m=0.5, vertical_sigma_m=1.0, bias_drift_sigma_m=0.2)
    s = GnssNoiseModel(cfg, np.random.default_rng(1)).sample(LAT, LON, ALT, 0.0, 1.0, 0.0)
    np.testing.assert_allclose(np.reshape(s.position_covariance, (3, 3)),
                               np.diag([0.29, 0.29, 1.04]), rtol=1e-12)
    assert s.heading_variance_deg2 == pytest.approx(0.25) and s.speed_variance == pytest.approx(0.0025)


def test_same_seed_same_samples() -> None:
    a = GnssNoiseModel(GnssNoiseConfig(), np.random.default_rng(42))
    b = GnssNoiseModel(GnssNoiseConfig(), np.random.default_rng(42))
    assert [a.sample(LAT, LON, ALT, 0, 1, t) for t in range(20)] == [b.sample(LAT, LON, ALT, 0, 1, t) for t in range(20)]


@pytest.mark.parametrize("east,north,up", [(5.0, 0.0, 0.0), (0.0, -3.0, 3.0), (-30.0, 40.0, -1.0)])
def test_enu_offset_matches_pymap3d(east: float, north: float, up: float) -> None:
    lat, lon, alt = enu_offset_to_geodetic(LAT, LON, ALT, east, north, up)
    e, n, u = pymap3d.geodetic2enu(lat, lon, alt, LAT, LON, ALT)
    assert (e, n, u) == pytest.approx((east, north, up), abs=1e-3)


@pytest.mark.parametrize("field_,value", [("horizontal_sigma_m", -1.0), ("dropout_probability", 1.5),
                                          ("bias_drift_tau_s", 0.0)])
def test_bad_noise_config_is_rejected(field_: str, value: float) -> None:
    with pytest.raises(DriverConfigError, match=field_):
        GnssNoiseConfig(**{field_: value})


# ------------------------------------------------------------------ the node
class Bus(Node):
    def on_configure(self) -> None:
        self.fixes: list = []
        self.statuses: list = []
        self.on = True
        self.truth = self.create_publisher(carma_msgs.SimVehicleTruth, "/veh1/sim/truth")
        self.faults = self.create_publisher(carma_msgs.SimFault, "/veh1/sim/faults")
        self.create_subscription(carma_msgs.GnssFix, "/veh1/drivers/gnss/fix", self.fixes.append)
        self.create_subscription(carma_msgs.DriverStatus, "/veh1/drivers/discovery", self.statuses.append)
        self.create_timer(0.1, self.tick)

    def tick(self) -> None:
        if self.on:
            self.truth.publish(carma_msgs.SimVehicleTruth(header=header(self.now()), vehicle_id="veh1",
                                                          latitude_deg=LAT, longitude_deg=LON, altitude_m=ALT,
                                                          heading_deg=30.0, speed_mps=20.0))


def rig(params=None):
    ctx = Context.simulated(seed=1)
    bus = ctx.add_node(Bus, "bus", "/test")
    drv = ctx.add_node(SimGnssDriver, "gnss", "/veh1/drivers", {"seed": 2, **(params or {})})
    return ctx, bus, drv


def test_node_publishes_fixes_at_configured_rate() -> None:
    ctx, bus, _ = rig({"rate_hz": 5.0})
    ctx.spin_for(10.0)
    assert 48 <= len(bus.fixes) <= 50
    assert all(f.status == carma_msgs.GnssFix.STATUS_FIX for f in bus.fixes)


@pytest.mark.parametrize("unit,factor", [("m/s", 1.0), ("kn", 3600 / 1852), ("km/h", 3.6)])
def test_node_reports_speed_in_device_unit(unit: str, factor: float) -> None:
    ctx, bus, _ = rig({"speed_unit": unit, "noise": {"speed_sigma_mps": 0.0}})
    ctx.spin_for(1.0)
    assert bus.fixes[-1].speed_unit == unit
    assert bus.fixes[-1].speed == pytest.approx(20.0 * factor)


def test_node_noise_is_seeded_by_parameter() -> None:
    runs = []
    for _ in range(2):
        ctx, bus, _ = rig({"seed": 11})
        ctx.spin_for(1.0)
        runs.append([f.latitude_deg for f in bus.fixes])
    assert runs[0] == runs[1] and len(set(runs[0])) == len(runs[0])


def test_noise_dropouts_publish_no_fix() -> None:
    ctx, bus, _ = rig({"noise": {"dropout_probability": 1.0}})
    ctx.spin_for(1.0)
    assert bus.fixes and all(f.status == carma_msgs.GnssFix.STATUS_NO_FIX for f in bus.fixes)


def _status(bus) -> int:
    return [s for s in bus.statuses if s.name == "/veh1/drivers/gnss"][-1].status


@pytest.mark.parametrize("kind,expected", [("dropout", carma_msgs.DriverStatus.FAULT),
                                           ("fault", carma_msgs.DriverStatus.FAULT),
                                           ("off", carma_msgs.DriverStatus.OFF)])
def test_injected_sim_fault_silences_and_reports(kind: str, expected: int) -> None:
    ctx, bus, _ = rig()
    ctx.spin_for(2.0)
    bus.faults.publish(carma_msgs.SimFault(vehicle_id="veh1", device="gnss", kind=kind, duration_s=3.0))
    ctx.spin_for(0.6)
    before = len(bus.fixes)
    ctx.spin_for(1.5)
    assert len(bus.fixes) == before
    assert _status(bus) == expected
    ctx.spin_for(2.0)  # fault over at t = 5
    assert len(bus.fixes) > before and _status(bus) == carma_msgs.DriverStatus.OPERATIONAL


def test_sim_fault_for_another_device_is_ignored() -> None:
    ctx, bus, _ = rig()
    ctx.spin_for(1.0)
    bus.faults.publish(carma_msgs.SimFault(vehicle_id="veh1", device="radar", kind="off", duration_s=0.0))
    ctx.spin_for(2.0)
    assert _status(bus) == carma_msgs.DriverStatus.OPERATIONAL


def test_sim_fault_duration_zero_lasts_until_the_end() -> None:
    ctx, bus, _ = rig()
    ctx.spin_for(1.0)
    bus.faults.publish(carma_msgs.SimFault(vehicle_id="veh1", device="gnss", kind="fault", duration_s=0.0))
    ctx.spin_for(30.0)
    assert _status(bus) == carma_msgs.DriverStatus.FAULT
