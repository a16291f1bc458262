"""HostStateEstimator: speed fusion by variance, units, heading, position, validity."""

import math

import pytest

from carma.environment.geometry.geodesy import GeoPoint, LocalFrame
from carma.environment.sensor_fusion.errors import FusionConfigError, FusionInputError, UnitError
from carma.environment.sensor_fusion.host_state import HostEstimatorConfig, HostStateEstimator
from carma.environment.sensor_fusion.inputs import CanReading, GnssReading

ORIGIN = GeoPoint(38.9548, -77.1498, 100.0)
FRAME = LocalFrame(ORIGIN)


def gnss(t, east_m=0.0, north_m=0.0, *, speed=20.0, unit="m/s", speed_var=0.04,
         heading_deg=90.0, heading_var=1.0, pos_var=0.25, status=GnssReading.STATUS_FIX):
    lat, lon, alt = FRAME.to_geodetic(east_m, north_m, 0.0)
    return GnssReading(
        stamp_s=t, status=status, latitude_deg=float(lat), longitude_deg=float(lon),
        altitude_m=float(alt), position_covariance=(pos_var, 0, 0, 0, pos_var, 0, 0, 0, 1.0),
        heading_deg=heading_deg, heading_variance_deg2=heading_var, speed=speed,
        speed_unit=unit, speed_variance=speed_var,
    )


def can(t, speed=20.0, unit="m/s", var=0.01, accel=0.0, accel_unit="m/s^2"):
    return CanReading(stamp_s=t, wheel_speed=speed, wheel_speed_unit=unit,
                      wheel_speed_variance=var, accel=accel, accel_unit=accel_unit)


# Wheel scale known (not estimated): speeds then fuse by plain inverse-variance weighting.
NO_ACCEL = HostEstimatorConfig(use_can_accel=False, wheel_scale_initial_std=0.0)


def test_simultaneous_can_and_gnss_speeds_are_inverse_variance_weighted():
    est = HostStateEstimator(NO_ACCEL, map_origin=ORIGIN)
    est.update_can(can(0.0, speed=10.0, var=0.01))
    est.update_gnss(gnss(0.0, speed=11.0, speed_var=0.04))
    out = est.estimate(0.0)
    w_can, w_gnss = 1 / 0.01, 1 / 0.04
    assert out.speed_mps == pytest.approx((10.0 * w_can + 11.0 * w_gnss) / (w_can + w_gnss))
    assert out.speed_variance == pytest.approx(1.0 / (w_can + w_gnss))


def test_steady_state_speed_sits_at_the_variance_weighted_mean_of_biased_sensors():
    est = HostStateEstimator(NO_ACCEL, map_origin=ORIGIN)
    for k in range(100):
        t = 0.1 * k
        est.update_can(can(t, speed=20.0, var=0.01))
        est.update_gnss(gnss(t, east_m=20.0 * t, speed=21.0, speed_var=0.09))
    expected = (20.0 / 0.01 + 21.0 / 0.09) / (1 / 0.01 + 1 / 0.09)
    out = est.estimate(9.9)
    assert out.speed_mps == pytest.approx(expected, abs=1e-3)
    assert out.speed_variance < 0.01


@pytest.mark.parametrize(("first", "second"), [("can", "gnss"), ("gnss", "can")])
def test_fusion_result_does_not_depend_on_which_sensor_arrives_first(first, second):
    est = HostStateEstimator(NO_ACCEL, map_origin=ORIGIN)
    readings = {"can": lambda: est.update_can(can(0.0, speed=10.0, var=0.01)),
                "gnss": lambda: est.update_gnss(gnss(0.0, speed=11.0, speed_var=0.04))}
    readings[first]()
    readings[second]()
    assert est.estimate(0.0).speed_mps == pytest.approx(10.2)


def test_wheel_speed_in_ft_s_and_gnss_speed_in_mi_h_fuse_to_m_s():
    est = HostStateEstimator(NO_ACCEL, map_origin=ORIGIN)
    true_mps = 26.8224  # 60 mi/h = 88 ft/s
    est.update_can(can(0.0, speed=88.0, unit="ft/s", var=0.1))
    est.update_gnss(gnss(0.0, speed=60.0, unit="mi/h", speed_var=0.1))
    out = est.estimate(0.0)
    assert out.speed_mps == pytest.approx(true_mps, rel=1e-9)
    # variances are converted too: 0.1 ft^2/s^2 and 0.1 mi^2/h^2 in m^2/s^2
    v_can, v_gnss = 0.1 * 0.3048 ** 2, 0.1 * 0.44704 ** 2
    assert out.speed_variance == pytest.approx(1.0 / (1 / v_can + 1 / v_gnss), rel=1e-9)


def test_can_acceleration_in_g_is_normalised():
    est = HostStateEstimator(HostEstimatorConfig(can_accel_std_mps2=0.01), map_origin=ORIGIN)
    for k in range(20):
        est.update_can(can(0.05 * k, speed=10.0 + 0.05 * k * 9.80665 * 0.1, accel=0.1,
                           accel_unit="g"))
    assert est.estimate(0.95).accel_mps2 == pytest.approx(0.980665, abs=0.02)


def test_unknown_speed_unit_names_the_message_field():
    est = HostStateEstimator(map_origin=ORIGIN)
    with pytest.raises(UnitError, match="CanVehicleData.wheel_speed: unknown unit 'furlongs'"):
        est.update_can(can(0.0, unit="furlongs"))


def test_speed_unit_of_the_wrong_kind_is_rejected():
    est = HostStateEstimator(map_origin=ORIGIN)
    with pytest.raises(UnitError, match="GnssFix.speed: unit 'm/s\\^2' measures acceleration"):
        est.update_gnss(gnss(0.0, unit="m/s^2"))


def test_position_is_the_fix_in_the_map_frame_dead_reckoned_to_now():
    est = HostStateEstimator(NO_ACCEL, map_origin=ORIGIN)
    est.update_gnss(gnss(1.0, east_m=100.0, north_m=50.0, speed=20.0, heading_deg=90.0))
    out = est.estimate(1.05)
    assert out.position_valid
    assert out.x_m == pytest.approx(101.0, abs=1e-6)     # 20 m/s east for 50 ms
    assert out.y_m == pytest.approx(50.0, abs=1e-6)
    lat, lon, _ = FRAME.to_geodetic(101.0, 50.0, 0.0)
    assert out.latitude_deg == pytest.approx(float(lat), abs=1e-9)
    assert out.longitude_deg == pytest.approx(float(lon), abs=1e-9)
    assert out.position_covariance[0, 0] > 0.25


def test_map_origin_defaults_to_the_first_fix():
    est = HostStateEstimator()
    assert est.frame is None
    est.update_gnss(gnss(0.0, east_m=30.0, north_m=-40.0))
    assert est.frame is not None
    out = est.estimate(0.0)
    assert (out.x_m, out.y_m) == pytest.approx((0.0, 0.0), abs=1e-6)


def test_no_fix_is_ignored_and_position_expires():
    # no CAN here: without speed and yaw rate the lateral bound would end the coast first
    est = HostStateEstimator(HostEstimatorConfig(position_timeout_s=1.0, max_lateral_std_m=100.0),
                             map_origin=ORIGIN)
    est.update_gnss(gnss(0.0))
    est.update_gnss(gnss(0.5, east_m=999.0, status=GnssReading.STATUS_NO_FIX))
    assert est.stats.gnss_no_fix == 1
    assert est.estimate(1.0).position_valid
    assert not est.estimate(1.01).position_valid


def test_speed_becomes_invalid_without_readings():
    est = HostStateEstimator(HostEstimatorConfig(speed_timeout_s=0.5), map_origin=ORIGIN)
    assert not est.estimate(0.0).speed_valid
    est.update_can(can(0.0))
    assert est.estimate(0.5).speed_valid
    assert not est.estimate(0.51).speed_valid


def test_heading_filter_wraps_through_north():
    est = HostStateEstimator(NO_ACCEL, map_origin=ORIGIN)
    for k, heading in enumerate([358.0, 359.0, 0.0, 1.0, 2.0]):
        est.update_gnss(gnss(0.1 * k, heading_deg=heading, heading_var=0.01))
    out = est.estimate(0.4)
    assert min(abs(out.heading_deg - 2.0), abs(out.heading_deg - 362.0)) < 0.5
    assert out.yaw_rate_rps == pytest.approx(-math.radians(10.0), abs=math.radians(3.0))


def test_heading_is_not_taken_from_gnss_when_nearly_stopped():
    est = HostStateEstimator(HostEstimatorConfig(heading_min_speed_mps=1.0), map_origin=ORIGIN)
    est.update_gnss(gnss(0.0, speed=10.0, heading_deg=45.0))
    est.update_gnss(gnss(0.1, speed=0.2, heading_deg=200.0))
    est.update_gnss(gnss(0.2, speed=0.1, heading_deg=200.0))
    assert est.estimate(0.2).heading_deg == pytest.approx(45.0, abs=1.0)


def test_pose_for_the_tracker_needs_position_and_speed():
    est = HostStateEstimator(map_origin=ORIGIN)
    assert est.pose(0.0) is None
    est.update_gnss(gnss(0.0, east_m=5.0, heading_deg=0.0))
    pose = est.pose(0.0)
    assert pose is not None
    assert pose.yaw_rad == pytest.approx(math.pi / 2)   # north is +y in ENU
    assert pose.x_m == pytest.approx(5.0, abs=1e-6)


def test_zero_reported_variance_is_floored_not_singular():
    est = HostStateEstimator(NO_ACCEL, map_origin=ORIGIN)
    est.update_can(can(0.0, speed=10.0, var=0.0))
    est.update_gnss(gnss(0.0, speed=10.0, speed_var=0.0))
    out = est.estimate(0.0)
    assert out.speed_mps == pytest.approx(10.0)
    assert out.speed_variance > 0.0


def test_late_reading_is_dropped():
    est = HostStateEstimator(HostEstimatorConfig(max_lateness_s=0.2), map_origin=ORIGIN)
    est.update_can(can(1.0, speed=10.0))
    est.update_can(can(0.5, speed=50.0))
    assert est.stats.late_dropped == 1
    assert est.estimate(1.0).speed_mps == pytest.approx(10.0)


@pytest.mark.parametrize(("reading", "message"), [
    (lambda: gnss(0.0, heading_var=-1.0), "GnssFix.heading_variance_deg2"),
    (lambda: gnss(0.0, speed=math.nan), "GnssFix.speed"),
    (lambda: gnss(0.0, status=7), "GnssFix.status"),
])
def test_bad_gnss_reading_is_rejected_naming_the_field(reading, message):
    est = HostStateEstimator(map_origin=ORIGIN)
    with pytest.raises(FusionInputError, match=message):
        est.update_gnss(reading())


def test_brake_position_out_of_range_is_rejected():
    est = HostStateEstimator(map_origin=ORIGIN)
    bad = CanReading(stamp_s=0.0, wheel_speed=1.0, wheel_speed_unit="m/s",
                     wheel_speed_variance=0.1, brake_position=1.5)
    with pytest.raises(FusionInputError, match="CanVehicleData.brake_position"):
        est.update_can(bad)


def test_bad_config_is_rejected_naming_the_key():
    with pytest.raises(FusionConfigError, match="HostEstimatorConfig.speed_timeout_s"):
        HostEstimatorConfig(speed_timeout_s=-1.0)


def test_pose_for_the_tracker_needs_a_heading():
    est = HostStateEstimator(HostEstimatorConfig(heading_min_speed_mps=1.0), map_origin=ORIGIN)
    est.update_gnss(gnss(0.0, speed=0.0))   # stationary: course over ground is not used
    assert est.estimate(0.0).position_valid
    assert est.pose(0.0) is None
