"""Simulated radar: field of view, range limits, missed detections, clutter, ids, geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.errors import DriverConfigError
from carma.drivers.sim.radar import RadarConfig, RadarModel, RadarTarget, SimRadarDriver, nearest_point
from carma.msgs import carma_msgs, header

EXACT = dict(mount_x_m=0.0, range_sigma_m=0.0, azimuth_sigma_deg=0.0, range_rate_sigma_mps=0.0,
             detection_probability=1.0, clutter_rate=0.0)


def model(**overrides) -> RadarModel:
    return RadarModel(RadarConfig(**{**EXACT, **overrides}), np.random.default_rng(4))


def car(x: float, y: float, vx: float = 0.0, vy: float = 0.0, id_: int = 1, heading: float = 0.0) -> RadarTarget:
    return RadarTarget(id_, x, y, vx, vy, length_m=4.0, width_m=2.0, heading_rad=heading, object_class=1)


@pytest.mark.parametrize("x,y,seen", [
    (50.0, 0.0, True),                          # dead ahead
    (50.0, 50.0 * math.tan(math.radians(9.5)), True),    # just inside +10 deg (nearest point)
    (50.0, 50.0 * math.tan(math.radians(12.0)), False),  # outside the 20 deg FOV
    (50.0, -50.0 * math.tan(math.radians(12.0)), False),
    (-20.0, 0.0, False),                        # behind
])
def test_field_of_view(x: float, y: float, seen: bool) -> None:
    m = model(fov_deg=20.0, near_range_m=0.0)   # the far beam only
    target = RadarTarget(1, x, y, 0.0, 0.0)  # point target
    assert bool(m.scan([target], 0.0, 0.0)) is seen


@pytest.mark.parametrize("x,y,seen", [
    (8.0, 3.7, True),                           # the next lane 8 m ahead: 25 deg, near beam
    (8.0, 8.0 * math.tan(math.radians(44.0)), True),
    (8.0, 8.0 * math.tan(math.radians(46.0)), False),   # outside +-45 deg
    (50.0, 50.0 * math.tan(math.radians(30.0)), True),  # 57.7 m, 30 deg: near beam
    (80.0, 80.0 * math.tan(math.radians(20.0)), False),  # beyond the near range, outside the far beam
    (80.0, 80.0 * math.tan(math.radians(9.0)), True),
])
def test_wide_near_range_field_of_view(x: float, y: float, seen: bool) -> None:
    m = model(fov_deg=20.0, near_fov_deg=90.0, near_range_m=70.0)
    assert bool(m.scan([RadarTarget(1, x, y, 0.0, 0.0)], 0.0, 0.0)) is seen


def test_near_range_mode_is_reported_in_the_config_checks() -> None:
    with pytest.raises(DriverConfigError, match="near_range_m"):
        RadarConfig(near_range_m=200.0, max_range_m=150.0)
    with pytest.raises(DriverConfigError, match="near_fov_deg"):
        RadarConfig(near_fov_deg=400.0)


@pytest.mark.parametrize("x,seen", [(0.3, False), (1.0, True), (149.0, True), (151.0, False)])
def test_range_limits(x: float, seen: bool) -> None:
    m = model(min_range_m=0.5, max_range_m=150.0)
    assert bool(m.scan([RadarTarget(1, x, 0.0, 0.0, 0.0)], 0.0, 0.0)) is seen


def test_range_is_to_the_rear_face_of_a_lead_vehicle() -> None:
    d = model().scan([car(30.0, 0.0)], 0.0, 0.0)[0]
    assert d.range_m == pytest.approx(28.0) and d.azimuth_rad == pytest.approx(0.0)


def test_mount_offset_moves_the_sensor() -> None:
    d = model(mount_x_m=2.0).scan([car(30.0, 0.0)], 0.0, 0.0)[0]
    assert d.range_m == pytest.approx(26.0)


def test_default_mount_is_the_front_bumper() -> None:
    m = RadarModel(RadarConfig(**{**EXACT, "mount_x_m": None}), np.random.default_rng(1), host_length_m=5.0)
    assert m.scan([car(30.0, 0.0)], 0.0, 0.0)[0].range_m == pytest.approx(25.5)  # 30 - 2 - 2.5


def test_azimuth_is_positive_to_the_left() -> None:
    d = model().scan([RadarTarget(1, 40.0, 3.0, 0.0, 0.0)], 0.0, 0.0)[0]
    assert d.azimuth_rad == pytest.approx(math.atan2(3.0, 40.0))


@pytest.mark.parametrize("vx,expected_sign", [(-3.0, -1), (2.0, 1)])
def test_range_rate_negative_when_closing(vx: float, expected_sign: int) -> None:
    d = model().scan([car(30.0, 0.0, vx=vx)], 0.0, 0.0)[0]
    assert math.copysign(1, d.range_rate_mps) == expected_sign
    assert abs(d.range_rate_mps) == pytest.approx(abs(vx))


def test_nearest_point_of_rotated_box() -> None:
    # A 4 x 2 box rotated 90 deg, centred 10 m ahead: its nearest face is 1 m closer.
    assert nearest_point(10.0, 0.0, 4.0, 2.0, math.pi / 2) == pytest.approx((9.0, 0.0))


@pytest.mark.parametrize("pd", [0.5, 0.8, 0.95])
def test_missed_detection_rate_matches_probability(pd: float) -> None:
    m = model(detection_probability=pd)
    scans = 4000
    hits = sum(len(m.scan([car(40.0, 0.0)], 0.0, k * 0.1)) for k in range(scans))
    se = math.sqrt(pd * (1 - pd) / scans)
    assert abs(hits / scans - pd) <= 4 * se


@pytest.mark.parametrize("rate", [0.2, 1.5])
def test_clutter_count_matches_rate_and_stays_in_coverage(rate: float) -> None:
    m = model(clutter_rate=rate, fov_deg=30.0, max_range_m=100.0)
    scans = 3000
    returns = [d for k in range(scans) for d in m.scan([], 20.0, k * 0.1)]
    assert len(returns) / scans == pytest.approx(rate, abs=4 * math.sqrt(rate / scans))
    assert all(d.truth_id is None for d in returns)
    assert all(abs(d.azimuth_rad) <= math.radians(45.0 if d.range_m <= 60.0 else 15.0)
               and 0.5 <= d.range_m <= 100.0 for d in returns)
    assert any(abs(d.azimuth_rad) > math.radians(15.0) for d in returns)   # the near beam has clutter too
    assert all(abs(d.azimuth_rad) <= math.radians(15.0) for d in returns if d.range_m > 60.0)
    # Clutter is stationary: it closes at the host's speed.
    assert all(d.range_rate_mps == pytest.approx(-20.0 * math.cos(d.azimuth_rad)) for d in returns)


def test_clutter_ids_do_not_reveal_clutter() -> None:
    m = model(clutter_rate=2.0)
    ids = [d.id for k in range(50) for d in m.scan([car(40.0, 0.0, id_=99)], 0.0, k * 0.1)]
    real = [d.id for d in m.scan([car(40.0, 0.0, id_=99)], 0.0, 5.0) if d.truth_id == 99]
    assert real and max(ids) > real[0]  # same counter, interleaved


@pytest.mark.parametrize("sigma_r,sigma_az_deg,sigma_rr", [(0.25, 0.25, 0.12), (1.0, 1.0, 0.5)])
def test_measurement_noise_matches_config(sigma_r: float, sigma_az_deg: float, sigma_rr: float) -> None:
    m = model(range_sigma_m=sigma_r, azimuth_sigma_deg=sigma_az_deg, range_rate_sigma_mps=sigma_rr)
    ds = [m.scan([RadarTarget(1, 60.0, 0.0, -1.0, 0.0)], 0.0, k * 0.1)[0] for k in range(4000)]
    assert np.std([d.range_m for d in ds]) == pytest.approx(sigma_r, rel=0.06)
    assert np.std([d.azimuth_rad for d in ds]) == pytest.approx(math.radians(sigma_az_deg), rel=0.06)
    assert np.std([d.range_rate_mps for d in ds]) == pytest.approx(sigma_rr, rel=0.06)
    assert ds[0].range_variance == pytest.approx(sigma_r**2)
    assert ds[0].azimuth_variance == pytest.approx(math.radians(sigma_az_deg) ** 2)


def test_track_id_is_stable_while_seen_and_renewed_after_drop() -> None:
    m = model(track_drop_s=1.0)
    ids = [m.scan([car(40.0, 0.0, id_=5)], 0.0, k * 0.1)[0].id for k in range(10)]
    assert len(set(ids)) == 1
    later = m.scan([car(40.0, 0.0, id_=5)], 0.0, 5.0)[0].id
    assert later != ids[0]


@pytest.mark.parametrize("size,klass", [(True, True), (False, False)])
def test_size_and_class_reported_when_configured(size: bool, klass: bool) -> None:
    d = model(report_size=size, report_class=klass).scan([car(40.0, 0.0)], 0.0, 0.0)[0]
    assert (d.length_m, d.width_m) == ((4.0, 2.0) if size else (0.0, 0.0))
    assert d.object_class == (1 if klass else 0)


def test_returns_sorted_by_range() -> None:
    d = model().scan([car(80.0, 0.0, id_=1), car(20.0, 0.0, id_=2), car(50.0, 1.0, id_=3)], 0.0, 0.0)
    assert [x.truth_id for x in d] == [2, 3, 1]


@pytest.mark.parametrize("kwargs,match", [({"fov_deg": 0.0}, "fov_deg"),
                                          ({"min_range_m": 200.0}, "min_range_m"),
                                          ({"detection_probability": 1.2}, "detection_probability")])
def test_bad_radar_config(kwargs, match: str) -> None:
    with pytest.raises(DriverConfigError, match=match):
        RadarConfig(**kwargs)


class Bus(Node):
    def on_configure(self) -> None:
        self.lists: list = []
        self.sur = self.create_publisher(carma_msgs.SimObjectList, "/veh1/sim/surroundings")
        self.truth = self.create_publisher(carma_msgs.SimVehicleTruth, "/veh1/sim/truth")
        self.create_subscription(carma_msgs.RadarObjectList, "/veh1/drivers/radar/objects", self.lists.append)
        self.create_timer(0.1, self.tick)

    def tick(self) -> None:
        now = self.now()
        self.truth.publish(carma_msgs.SimVehicleTruth(header=header(now), vehicle_id="veh1", speed_mps=20.0,
                                                      length_m=4.5))
        self.sur.publish(carma_msgs.SimObjectList(header=header(now), vehicle_id="veh1", objects=[
            carma_msgs.SimObject(id=1, x_m=44.5, y_m=0.0, vx_mps=-2.0, length_m=4.5, width_m=1.8, object_class=1),
            carma_msgs.SimObject(id=2, x_m=30.0, y_m=30.0, length_m=4.5, width_m=1.8),   # outside the FOV
            carma_msgs.SimObject(id=3, x_m=400.0, y_m=0.0, length_m=4.5, width_m=1.8),   # beyond range
        ]))


def test_node_publishes_what_the_radar_sees() -> None:
    ctx = Context.simulated(seed=1)
    bus = ctx.add_node(Bus, "bus", "/test")
    ctx.add_node(SimRadarDriver, "radar", "/veh1/drivers",
                 {"seed": 3, "radar": {**EXACT, "mount_x_m": None, "fov_deg": 20.0, "max_range_m": 150.0}})
    ctx.spin_for(2.0)
    last = bus.lists[-1]
    assert last.max_range_m == 150.0 and last.fov_rad == pytest.approx(math.radians(20.0))
    assert last.near_range_m == 60.0 and last.near_fov_rad == pytest.approx(math.radians(90.0))
    assert len(last.objects) == 1
    obj = last.objects[0]
    assert (obj.range_m, obj.range_rate_mps, obj.object_class) == (pytest.approx(40.0), pytest.approx(-2.0), 1)
