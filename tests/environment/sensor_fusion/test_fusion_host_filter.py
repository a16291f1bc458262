"""Host position filter: convergence, honest covariance, dropouts, outliers, jumps, wheel
scale, out-of-order readings.  Synthetic drives from sensor_fusion.testing, seeded."""

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from carma.environment.geometry.geodesy import GeoPoint, LocalFrame
from carma.environment.sensor_fusion import testing as synth
from carma.environment.sensor_fusion.errors import FusionConfigError, FusionInputError, UnitError
from carma.environment.sensor_fusion.host_filter import (
    HeadingObservation,
    HostEstimatorConfig,
    HostFilter,
    PositionObservation,
    SpeedObservation,
    WheelSpeedObservation,
)
from carma.environment.sensor_fusion.host_state import HostEstimate, HostStateEstimator
from carma.environment.sensor_fusion.inputs import CanReading

ORIGIN = GeoPoint(38.9548, -77.1498, 100.0)
FRAME = LocalFrame(ORIGIN)
NORTHBOUND = synth.HostDrive(speed_mps=25.0, heading_deg=0.0)
CAN_PERIOD_S = 0.05     # 20 Hz; GNSS at every second CAN frame (10 Hz)


@dataclass
class Run:
    """What a drive produced: estimates at each CAN epoch, and the estimator."""

    drive: synth.HostDrive
    estimator: HostStateEstimator
    times: list[float] = field(default_factory=list)
    estimates: list[HostEstimate] = field(default_factory=list)

    def errors(self, t_from: float = 0.0, t_to: float = math.inf) -> np.ndarray:
        """(along, across) position errors of the estimates in [t_from, t_to]."""
        out = []
        for t, est in zip(self.times, self.estimates):
            if t_from <= t <= t_to:
                along = self.drive.along_unit(t)
                across = np.array([along[1], -along[0]])
                err = np.array([est.x_m, est.y_m]) - self.drive.position(t)
                out.append((err @ along, err @ across))
        return np.array(out)

    def at(self, t: float) -> HostEstimate:
        return self.estimates[int(np.argmin(np.abs(np.array(self.times) - t)))]


def drive(duration_s, *, truth=NORTHBOUND, config=None, seed=7, position_std_m=0.5,
          scale_error=0.0, gnss_off=(), can_off=(), offsets=None, query_ahead_s=0.05):
    """Feed CAN at 20 Hz and GNSS at 10 Hz in time order; estimate ``query_ahead_s``
    after each CAN epoch (as the node does, after the latest reading).

    ``gnss_off`` / ``can_off`` are (start, end) windows without that sensor; ``offsets``
    maps a predicate on time to an east/north offset added to the fix."""
    gnss_rng, can_rng = np.random.default_rng(seed), np.random.default_rng(seed + 1000)
    est = HostStateEstimator(config, map_origin=ORIGIN)
    run = Run(truth, est)
    for k in range(int(round(duration_s / CAN_PERIOD_S)) + 1):
        t = round(k * CAN_PERIOD_S, 6)
        can = synth.can_reading(t, truth, can_rng, scale_error=scale_error)
        if not any(a <= t < b for a, b in can_off):
            est.update_can(can)
        if k % 2 == 0:
            offset = (0.0, 0.0)
            for when, off in (offsets or {}).items():
                if when(t):
                    offset = off
            fix = synth.gnss_reading(t, truth, FRAME, gnss_rng, position_std_m=position_std_m,
                                     offset_m=offset)
            if not any(a <= t < b for a, b in gnss_off):
                est.update_gnss(fix)
        run.times.append(t + query_ahead_s)
        run.estimates.append(est.estimate(t + query_ahead_s))
    return run


def rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


# ------------------------------------------------------------------ convergence
@pytest.mark.parametrize("position_std_m", [0.5, 1.0])
def test_position_converges_well_below_the_gnss_noise(position_std_m):
    run = drive(40.0, position_std_m=position_std_m)
    errors = run.errors(t_from=10.0)
    assert rms(errors[:, 0]) < 0.25 * position_std_m
    assert rms(errors[:, 1]) < 0.4 * position_std_m


def test_reported_covariance_matches_the_actual_error():
    run = drive(60.0)
    nees = []
    for t, est in zip(run.times, run.estimates):
        if t >= 10.0:
            err = np.array([est.x_m, est.y_m]) - run.drive.position(t)
            nees.append(float(err @ np.linalg.solve(est.position_covariance[:2, :2], err)))
    assert 1.0 < np.mean(nees) < 3.0           # chi-square, 2 degrees of freedom: mean 2


def test_position_follows_a_turning_drive():
    circle = synth.HostDrive(speed_mps=15.0, heading_deg=90.0, turn_rate_dps=6.0)
    run = drive(30.0, truth=circle)
    errors = run.errors(t_from=5.0)
    assert rms(np.hypot(errors[:, 0], errors[:, 1])) < 0.25
    rates = [e.yaw_rate_rps for t, e in zip(run.times, run.estimates) if t >= 10.0]
    assert float(np.mean(rates)) == pytest.approx(-math.radians(6.0), abs=math.radians(0.5))


def test_position_follows_an_accelerating_drive():
    speeding_up = synth.HostDrive(speed_mps=5.0, heading_deg=45.0, accel_mps2=1.5)
    run = drive(15.0, truth=speeding_up)
    errors = run.errors(t_from=5.0)
    assert rms(errors[:, 0]) < 0.2
    assert abs(float(np.mean(errors[:, 0]))) < 0.15    # seed 7 draws -0.10 m


# ------------------------------------------------------------------ dropouts
def test_position_coasts_through_a_dropout_and_its_covariance_grows():
    run = drive(23.0, gnss_off=[(20.0, 23.0)])
    times = (20.0, 20.5, 21.0, 21.5, 22.0, 22.5, 23.0)
    traces = [float(np.trace(run.at(t).position_covariance[:2, :2])) for t in times]
    assert all(b > a for a, b in zip(traces, traces[1:]))
    assert run.at(23.0).position_valid
    coast = run.errors(t_from=20.0)
    assert np.max(np.abs(coast[:, 0])) < 0.3         # CAN keeps the along-track position
    assert run.estimator.stats.position_resets == 0


def test_covariance_stays_honest_while_coasting():
    run = drive(23.0, gnss_off=[(20.0, 23.0)])
    for t, est in zip(run.times, run.estimates):
        if t >= 20.0:
            err = np.array([est.x_m, est.y_m]) - run.drive.position(t)
            assert float(err @ np.linalg.solve(est.position_covariance[:2, :2], err)) < 11.8


def test_position_is_invalid_after_the_coasting_limit():
    config = HostEstimatorConfig(position_timeout_s=2.0, max_position_std_m=1000.0)
    run = drive(25.0, config=config, gnss_off=[(20.0, 25.0)])
    assert run.at(21.8).position_valid      # last fix at 19.9 s
    assert not run.at(22.0).position_valid   # 2.1 s later


def test_position_is_invalid_once_its_uncertainty_exceeds_the_limit():
    config = HostEstimatorConfig(max_position_std_m=1.0)
    run = drive(19.9, config=config, gnss_off=[(10.0, 20.0)], can_off=[(10.0, 20.0)])
    est = run.estimator

    def std(t):
        return math.sqrt(max(np.linalg.eigvalsh(est.estimate(t).position_covariance[:2, :2])))

    assert std(10.0) < 1.0 and est.estimate(10.0).position_valid
    assert std(19.9) > 1.0 and not est.estimate(19.9).position_valid


def test_no_fix_messages_count_and_the_filter_coasts():
    est = HostStateEstimator(map_origin=ORIGIN)
    rng = np.random.default_rng(1)
    est.update_gnss(synth.gnss_reading(0.0, NORTHBOUND, FRAME, rng))
    est.update_can(synth.can_reading(0.0, NORTHBOUND, rng))
    for k in range(1, 11):
        no_fix = synth.gnss_reading(0.1 * k, NORTHBOUND, FRAME, rng)
        est.update_gnss(type(no_fix)(**{**{f: getattr(no_fix, f) for f in no_fix.__slots__},
                                        "status": no_fix.STATUS_NO_FIX}))
        est.update_can(synth.can_reading(0.1 * k, NORTHBOUND, rng))
    assert est.stats.gnss_no_fix == 10
    assert est.estimate(1.0).y_m == pytest.approx(25.0, abs=1.5)


# ------------------------------------------------------------------ outliers and jumps
@pytest.mark.parametrize("offset_m", [(15.0, 0.0), (0.0, -8.0), (4.0, 4.0)])
def test_an_outlying_fix_is_rejected(offset_m):
    clean = drive(25.0)
    spoiled = drive(25.0, offsets={lambda t: abs(t - 20.0) < 1e-6: offset_m})
    assert spoiled.estimator.stats.fixes_rejected == clean.estimator.stats.fixes_rejected + 1
    assert spoiled.estimator.stats.position_resets == 0
    # losing one good fix moves the estimate by about 0.02 m; fusing a 5.7 m outlier
    # with the converged gain (~0.03) would move it by 0.17 m
    shift = [math.hypot(b.x_m - a.x_m, b.y_m - a.y_m)
             for a, b in zip(clean.estimates, spoiled.estimates)]
    assert max(shift) < 0.05


def test_a_short_burst_of_outliers_is_coasted_through():
    run = drive(25.0, offsets={lambda t: 20.0 <= t < 20.5: (0.0, 12.0)})
    assert run.estimator.stats.fixes_rejected >= 5
    assert run.estimator.stats.position_resets == 0
    assert rms(run.errors(t_from=20.0)[:, 0]) < 0.3


def test_a_jump_after_a_long_dropout_reinitialises_at_the_fix():
    jumped = (20.0, 0.0)    # e.g. the receiver changed datum while out of view
    run = drive(25.0, gnss_off=[(15.0, 18.0)], offsets={lambda t: t >= 18.0: jumped})
    assert run.estimator.stats.position_resets == 1
    est = run.at(18.05)
    truth = run.drive.position(18.05) + np.array(jumped)
    assert math.hypot(est.x_m - truth[0], est.y_m - truth[1]) < 2.0
    assert est.position_covariance[0, 0] == pytest.approx(0.25, rel=0.5)  # one fix's worth


def test_a_persistent_jump_reinitialises_after_the_reset_time():
    config = HostEstimatorConfig(position_reset_after_s=1.0)
    run = drive(25.0, config=config, offsets={lambda t: t >= 20.0: (0.0, -10.0)})
    stats = run.estimator.stats
    assert stats.position_resets == 1
    assert 9 <= stats.fixes_rejected <= 12           # the fixes of the first second
    est = run.at(23.0)
    truth = run.drive.position(23.0) + np.array([0.0, -10.0])
    assert math.hypot(est.x_m - truth[0], est.y_m - truth[1]) < 0.5


# ------------------------------------------------------------------ wheel scale
@pytest.mark.parametrize("scale_error", [-0.05, 0.03, 0.10])
def test_wheel_scale_error_does_not_bias_position_or_speed(scale_error):
    run = drive(60.0, scale_error=scale_error)
    errors = run.errors(t_from=20.0)
    assert abs(float(np.mean(errors[:, 0]))) < 0.05
    speeds = [e.speed_mps - run.drive.speed(t) for t, e in zip(run.times, run.estimates)
              if t >= 20.0]
    assert abs(float(np.mean(speeds))) < 0.01
    assert run.estimates[-1].wheel_scale == pytest.approx(scale_error, abs=0.002)


def test_learned_wheel_scale_keeps_a_long_coast_on_track():
    run = drive(40.0, scale_error=0.05, gnss_off=[(35.0, 40.0)])
    along, _ = run.errors(t_from=39.9, t_to=40.0)[-1]
    assert abs(along) < 0.5          # unlearned, 5 % of 25 m/s for 5 s would be 6 m


def test_without_scale_estimation_a_tyre_error_biases_the_speed():
    """The control for the tests above: the fault they guard against is real."""
    config = HostEstimatorConfig(wheel_scale_initial_std=0.0)
    run = drive(30.0, config=config, scale_error=0.05)
    speeds = [e.speed_mps - run.drive.speed(t) for t, e in zip(run.times, run.estimates)
              if t >= 10.0]
    assert float(np.mean(speeds)) > 0.5


def test_a_known_wheel_scale_is_applied():
    config = HostEstimatorConfig(wheel_scale_initial=0.05, wheel_scale_initial_std=0.0,
                                 use_can_accel=False)
    est = HostStateEstimator(config, map_origin=ORIGIN)
    rng = np.random.default_rng(3)
    est.update_can(synth.can_reading(0.0, NORTHBOUND, rng, scale_error=0.05, speed_std_mps=1e-6))
    assert est.estimate(0.0).speed_mps == pytest.approx(25.0, abs=1e-4)


# ------------------------------------------------------------------ time order
def test_a_late_fix_gives_the_same_result_as_in_order_arrival():
    """GNSS fixes arrive 0.1 s after their epoch, after two later CAN frames."""
    truth = synth.HostDrive(speed_mps=20.0, heading_deg=30.0, turn_rate_dps=3.0)
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    in_order = HostStateEstimator(map_origin=ORIGIN)
    delayed = HostStateEstimator(map_origin=ORIGIN)
    pending = []
    for k in range(200):
        t = round(k * CAN_PERIOD_S, 6)
        can_a, can_b = (synth.can_reading(t, truth, r) for r in (rng_a, rng_b))
        in_order.update_can(can_a)
        delayed.update_can(can_b)
        while pending and pending[0].stamp_s <= t - 0.1 + 1e-9:
            delayed.update_gnss(pending.pop(0))
        if k % 2 == 0:
            in_order.update_gnss(synth.gnss_reading(t, truth, FRAME, rng_a))
            pending.append(synth.gnss_reading(t, truth, FRAME, rng_b))
    for fix in pending:
        delayed.update_gnss(fix)
    a, b = in_order.estimate(10.0), delayed.estimate(10.0)
    assert delayed.filter.replays > 50
    assert (b.x_m, b.y_m, b.speed_mps, b.heading_deg) == pytest.approx(
        (a.x_m, a.y_m, a.speed_mps, a.heading_deg), abs=1e-9)
    np.testing.assert_allclose(b.position_covariance, a.position_covariance, atol=1e-12)


def test_an_estimate_in_the_recent_past_comes_from_the_history():
    est = HostStateEstimator(map_origin=ORIGIN)
    rng = np.random.default_rng(11)
    then = None
    for k in range(101):
        t = round(k * CAN_PERIOD_S, 6)
        est.update_can(synth.can_reading(t, NORTHBOUND, rng))
        if k % 2 == 0:
            est.update_gnss(synth.gnss_reading(t, NORTHBOUND, FRAME, rng))
        if k == 97:
            then = est.estimate(4.87)
    later = est.estimate(4.87)                  # two CAN frames and a fix later
    assert (later.x_m, later.y_m, later.speed_mps) == pytest.approx(
        (then.x_m, then.y_m, then.speed_mps), abs=1e-12)


def test_a_reading_older_than_the_replay_window_is_dropped():
    est = HostStateEstimator(HostEstimatorConfig(max_lateness_s=0.2), map_origin=ORIGIN)
    rng = np.random.default_rng(2)
    est.update_gnss(synth.gnss_reading(1.0, NORTHBOUND, FRAME, rng))
    est.update_gnss(synth.gnss_reading(0.7, NORTHBOUND, FRAME, rng, offset_m=(50.0, 0.0)))
    assert est.stats.late_dropped == 1
    assert est.stats.gnss_fixes == 1


# ------------------------------------------------------------------ config
@pytest.mark.parametrize(("key", "value"), [
    ("position_gate_nis", 0.0),
    ("position_reset_after_s", math.nan),
    ("max_position_std_m", -1.0),
    ("position_psd_m2ps", -0.1),
    ("wheel_scale_initial_std", -0.01),
    ("wheel_scale_initial", 0.7),
    ("wheel_scale_psd_1ps", math.inf),
    ("can_yaw_rate_std_rps", 0.0),
    ("max_lateral_std_m", -1.0),
    ("use_can_yaw_rate", 1),
])
def test_bad_filter_parameter_is_rejected_naming_it(key, value):
    with pytest.raises(FusionConfigError, match=f"HostEstimatorConfig.{key}"):
        HostEstimatorConfig(**{key: value})


def test_unknown_observation_type_is_a_programming_error():
    with pytest.raises(TypeError, match="unknown observation"):
        HostFilter().ingest(0.0, [object()])


@pytest.mark.parametrize(("make", "message"), [
    (lambda: WheelSpeedObservation(math.nan, 0.01), "WheelSpeedObservation"),
    (lambda: SpeedObservation(10.0, 0.0), "SpeedObservation"),
    (lambda: HeadingObservation(0.1, -1.0), "HeadingObservation"),
    (lambda: PositionObservation(np.zeros(3), np.diag([0.25, 0.0, 1.0])),
     "PositionObservation.covariance"),
    (lambda: PositionObservation(np.zeros(2), np.eye(3)), "PositionObservation"),
])
def test_malformed_observation_is_rejected_naming_it(make, message):
    with pytest.raises(FusionInputError, match=message):
        make()


def test_reading_without_a_finite_stamp_is_rejected():
    with pytest.raises(FusionInputError, match="stamp"):
        HostFilter().ingest(math.inf, [SpeedObservation(1.0, 0.01)])


# ------------------------------------------------------------------ dead reckoning (CAN yaw rate)
@pytest.mark.parametrize("seed", [101, 104, 110])
def test_dead_reckoning_drifts_well_under_a_metre_across_in_5_s_at_25_mps(seed):
    run = drive(26.0, gnss_off=[(20.0, 25.0)], seed=seed)
    coast = run.errors(t_from=20.0, t_to=25.0)
    assert np.max(np.abs(coast[:, 1])) < 0.6          # across track
    assert np.max(np.abs(coast[:, 0])) < 0.3          # along track
    assert all(e.position_valid for t, e in zip(run.times, run.estimates) if 20.0 <= t <= 25.0)


def test_without_a_yaw_rate_the_same_gap_drifts_metres(monkeypatch):
    original = synth.can_reading
    monkeypatch.setattr(synth, "can_reading", lambda *a, **k: original(*a, yaw_rate_std_rps=None, **k))
    run = drive(26.0, gnss_off=[(20.0, 25.0)], seed=109)
    assert np.max(np.abs(run.errors(t_from=20.0, t_to=25.0)[:, 1])) > 3.0


def test_dead_reckoning_follows_a_turn_through_the_gap():
    circle = synth.HostDrive(speed_mps=15.0, heading_deg=90.0, turn_rate_dps=6.0)
    run = drive(26.0, truth=circle, gnss_off=[(20.0, 25.0)])
    coast = run.errors(t_from=20.0, t_to=25.0)
    assert np.max(np.hypot(coast[:, 0], coast[:, 1])) < 0.3


def test_a_short_gnss_gap_keeps_the_position_valid_and_the_fix_corrects_it():
    run = drive(25.0, gnss_off=[(20.0, 20.6)])
    assert all(e.position_valid for e in run.estimates[int(5.0 / CAN_PERIOD_S):])
    assert rms(run.errors(t_from=22.0)[:, 1]) < 0.3
    assert run.estimator.stats.position_resets == 0


def test_position_invalid_once_the_lateral_sigma_passes_the_bound_and_restored_by_a_fix():
    config = HostEstimatorConfig(position_timeout_s=60.0, max_position_std_m=100.0, max_lateral_std_m=1.5)
    run = drive(52.0, config=config, gnss_off=[(20.0, 50.0)], seed=101)
    est = run.estimator
    invalid = [t for t, e in zip(run.times, run.estimates) if 20.0 < t < 50.0 and not e.position_valid]
    assert invalid, "a 30 s coast must end in an invalid position"
    first = invalid[0]
    assert 25.0 < first < 50.0
    def lateral_std(t):          # northbound: across track is east
        return math.sqrt(run.at(t).position_covariance[0, 0])

    assert lateral_std(first) > 1.5 and lateral_std(first - CAN_PERIOD_S) <= 1.5
    assert est.stats.position_resets == 0
    assert all(not e.position_valid for t, e in zip(run.times, run.estimates) if first <= t < 50.0)
    assert run.at(50.2).position_valid                     # the fix is back
    assert abs(run.errors(t_from=51.0)[-1, 1]) < 0.5


def test_yaw_rate_in_deg_per_s_is_normalised():
    est = HostStateEstimator(map_origin=ORIGIN)
    est.update_gnss(synth.gnss_reading(0.0, NORTHBOUND, FRAME, np.random.default_rng(1)))
    reading = synth.can_reading(0.0, NORTHBOUND, np.random.default_rng(2), yaw_rate_std_rps=None)
    for k in range(1, 21):
        t = k * CAN_PERIOD_S
        est.update_can(CanReading(**{**{f: getattr(reading, f) for f in reading.__slots__},
                                     "stamp_s": t, "yaw_rate": 5.0, "yaw_rate_unit": "deg/s",
                                     "yaw_rate_valid": True}))
    assert est.estimate(1.0).yaw_rate_rps == pytest.approx(math.radians(5.0), abs=math.radians(0.2))


def test_invalid_yaw_rate_is_ignored_and_a_bad_unit_named():
    est = HostStateEstimator(map_origin=ORIGIN)
    est.update_gnss(synth.gnss_reading(0.0, NORTHBOUND, FRAME, np.random.default_rng(1)))
    base = {"stamp_s": 0.05, "wheel_speed": 25.0, "wheel_speed_unit": "m/s", "wheel_speed_variance": 1e-4}
    est.update_can(CanReading(**base, yaw_rate=1.0, yaw_rate_valid=False))
    assert abs(est.estimate(0.05).yaw_rate_rps) < 0.05
    with pytest.raises(UnitError, match="CanVehicleData.yaw_rate: unit 'm/s' measures speed"):
        est.update_can(CanReading(**{**base, "stamp_s": 0.1}, yaw_rate=1.0, yaw_rate_unit="m/s",
                                  yaw_rate_valid=True))


def test_one_component_update_gives_the_same_floats_as_the_general_update():
    from carma.environment.sensor_fusion.host_filter import FilterState, HostFilter

    rng = np.random.default_rng(5)
    for _ in range(300):
        a = rng.normal(size=(7, 7))
        p = a @ a.T + 0.01 * np.eye(7)
        x = rng.normal(size=7)
        k = int(rng.integers(7))
        residual, variance = float(rng.normal()), float(rng.uniform(0.01, 2.0))
        general, direct = FilterState(x=x.copy(), p=p.copy()), FilterState(x=x.copy(), p=p.copy())
        h = np.zeros(7)
        h[k] = 1.0
        HostFilter._update(general, h, residual, variance)
        HostFilter._update_component(direct, k, residual, variance)
        assert direct.x.tolist() == general.x.tolist()
        assert direct.p.tolist() == general.p.tolist()
