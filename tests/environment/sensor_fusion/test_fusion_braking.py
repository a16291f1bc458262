"""A braking leader seen by radar and BSM: the fused speed follows the truth.

Issue 11 / 3 (safety): with a constant-velocity track, the speed read at ``now`` is the
speed of the last measurement, which in the platform is 0.1-0.2 s old (sensor latency
plus the publish order), so a leader braking at 2 m/s^2 was reported 0.3-0.6 m/s too
fast.  The tracker now drives its predictions with the BSM's longitudinal acceleration.
"""

import dataclasses
import math

import numpy as np
import pytest

from carma.environment.geometry.geodesy import GeoPoint, LocalFrame
from carma.environment.sensor_fusion import cv_filter
from carma.environment.sensor_fusion import testing as synth
from carma.environment.sensor_fusion.measurement import V2xNoise, v2x_observation
from carma.environment.sensor_fusion.tracker import MultiObjectTracker, TrackerConfig

FRAME = LocalFrame(GeoPoint(38.9548, -77.1498, 100.0))
HOST_SPEED_MPS = 25.0
V0_MPS = 25.0
GAP0_M = 22.0              # centre to centre at t = 0
BRAKE_START_S, BRAKE_END_S = 3.0, 5.0
DECEL_MPS2 = 2.5
LATENCY_S = 0.1            # stamp to delivery, radar and BSM alike (the simulated platform's)
RADAR_DT_S, BSM_DT_S, READ_DT_S = 0.05, 0.1, 0.1
# The residual is the range-rate noise (0.12 m/s a scan: about 0.1 m/s on the fused speed),
# not lag: over 20 seeds the RMS is 0.10 m/s, the mean 0.002 m/s, the largest error 0.31 m/s.
SPEED_RMS_BOUND_MPS = 0.15
SPEED_MAX_BOUND_MPS = 0.35


def leader_truth(t_s: float) -> tuple[float, float, float]:
    """``(x_m, speed_mps, accel_mps2)`` of the leader: cruise, brake at DECEL_MPS2, cruise."""
    t1 = min(max(t_s - BRAKE_START_S, 0.0), BRAKE_END_S - BRAKE_START_S)
    x = GAP0_M + V0_MPS * t_s - 0.5 * DECEL_MPS2 * t1 * t1 - DECEL_MPS2 * t1 * max(t_s - BRAKE_END_S, 0.0)
    braking = BRAKE_START_S <= t_s < BRAKE_END_S
    return x, V0_MPS - DECEL_MPS2 * t1, -DECEL_MPS2 if braking else 0.0


def leader_at(t_s: float) -> synth.TruthTarget:
    """The leader's instantaneous state as the (constant-velocity) synthetic target."""
    x, v, _ = leader_truth(t_s)
    return synth.TruthTarget("lead", x - v * t_s, 0.0, v, 0.0, bsm_id="0000abcd")


def fused_speed_errors(seed: int, config: TrackerConfig, *, bsm_accel: bool = True,
                       t_end_s: float = BRAKE_END_S) -> list[tuple[float, float]]:
    """``(t, fused - true speed)`` read every READ_DT_S while measurements arrive
    LATENCY_S after their stamps (radar 20 Hz, range-rate sigma 0.12 m/s as the simulated
    radar; BSMs 10 Hz from the sender's own estimate, speed within 0.05 m/s)."""
    rng = np.random.default_rng(seed)
    tracker = MultiObjectTracker(config)
    noise = synth.RadarNoise(range_std_m=0.15, range_rate_std_mps=0.12)
    inputs = []
    for k in range(int(round(t_end_s / RADAR_DT_S)) + 1):
        t = k * RADAR_DT_S
        inputs.append((t + LATENCY_S, 0, t))
        if k % int(round(BSM_DT_S / RADAR_DT_S)) == 0:
            inputs.append((t + LATENCY_S, 1, t))
    inputs.sort()
    errors = []
    i = 0
    for k in range(1, int(round(t_end_s / READ_DT_S)) + 1):
        now = k * READ_DT_S
        # the platform reads first, then handles what arrived this tick (the node's order)
        objs = tracker.objects(now)
        if objs:
            errors.append((now, objs[0].speed_mps - leader_truth(now)[1]))
        while i < len(inputs) and inputs[i][0] <= now + 1e-9:
            _, kind, t = inputs[i]
            i += 1
            if kind == 0:
                host = synth.host_pose(t, speed_mps=HOST_SPEED_MPS)
                tracker.update_radar(synth.radar_scan(t, [leader_at(t)], host, rng, noise=noise), host)
            else:
                report = synth.bsm(t, leader_at(t), FRAME, rng, position_std_m=1.0, speed_std_mps=0.05)
                if bsm_accel:
                    report = dataclasses.replace(report,
                                                 accel_mps2=leader_truth(t)[2] + rng.normal(0.0, 0.1))
                tracker.update_v2x(v2x_observation(report, FRAME, V2xNoise()))
    return errors


def braking_errors(errors: list[tuple[float, float]]) -> np.ndarray:
    """The errors from 0.2 s after the brake onset (measurements are 0.1-0.2 s old when
    read: before that nothing measured has braked) to its end."""
    return np.array([e for t, e in errors if BRAKE_START_S + 0.2 <= t <= BRAKE_END_S])


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_fused_speed_of_a_braking_leader_stays_near_the_truth(seed):
    err = braking_errors(fused_speed_errors(seed, TrackerConfig()))
    assert len(err) >= 15
    rms = float(np.sqrt(np.mean(err ** 2)))
    assert rms <= SPEED_RMS_BOUND_MPS, f"seed {seed}: speed error RMS {rms:.3f} m/s"
    assert float(np.max(np.abs(err))) <= SPEED_MAX_BOUND_MPS, f"seed {seed}: max {np.max(np.abs(err)):.3f}"
    # no systematic lag: a braking leader must not be reported faster than it is
    assert float(np.mean(err)) <= 0.05


def test_without_the_bsm_acceleration_the_constant_velocity_track_lags():
    """The scenario above is one that shows the defect: a pure constant-velocity track
    (BSM accelerations unused) reports the braking leader too fast by about a * latency."""
    for config, accel in ((TrackerConfig(v2x_accel_hold_s=0.0), True), (TrackerConfig(), False)):
        err = np.concatenate([braking_errors(fused_speed_errors(seed, config, bsm_accel=accel))
                              for seed in (1, 2, 3, 4)])
        assert float(np.mean(err)) > 0.25
        assert float(np.sqrt(np.mean(err ** 2))) > SPEED_RMS_BOUND_MPS


def test_acceleration_expires_after_the_hold():
    """BSMs stop mid-braking: the track applies the last acceleration for
    ``v2x_accel_hold_s`` after that BSM's time, then coasts at constant velocity."""
    cfg = TrackerConfig(v2x_accel_hold_s=0.5)
    tracker = MultiObjectTracker(cfg)
    rng = np.random.default_rng(7)
    for k in range(20):
        t = k * 0.1
        target = synth.TruthTarget("lead", 20.0, 0.0, V0_MPS, 0.0, bsm_id="0000abcd")
        report = dataclasses.replace(synth.bsm(t, target, FRAME, rng, speed_std_mps=0.05),
                                     accel_mps2=-2.0)
        tracker.update_v2x(v2x_observation(report, FRAME, V2xNoise()))
    (track_obj,) = tracker.objects(1.9)
    v_last = track_obj.speed_mps
    # 0.5 s of -2 m/s^2 after the last BSM (t = 1.9), then none
    assert tracker.objects(2.4)[0].speed_mps == pytest.approx(v_last - 1.0, abs=1e-9)
    assert tracker.objects(3.4)[0].speed_mps == pytest.approx(v_last - 1.0, abs=1e-9)


def test_predict_with_a_known_acceleration_is_exact_kinematics():
    x = (1.0, 2.0, 20.0, 0.0)
    c = cv_filter.pack(np.eye(4))
    yaw = math.radians(30.0)
    a = -3.0
    cs, sn = math.cos(yaw), math.sin(yaw)
    x = (1.0, 2.0, 20.0 * cs, 20.0 * sn)
    # forward, the whole interval
    xf, cf = cv_filter.predict(x, c, 0.4, 3.0, 3.0, yaw, a)
    assert xf[2] == pytest.approx(x[2] + a * 0.4 * cs)
    assert xf[0] == pytest.approx(x[0] + x[2] * 0.4 + 0.5 * a * 0.16 * cs)
    assert xf[1] == pytest.approx(x[1] + x[3] * 0.4 + 0.5 * a * 0.16 * sn)
    assert cf == cv_filter.predict(x, c, 0.4, 3.0, 3.0, yaw)[1]      # covariance unchanged
    # backward and forward again return to the start
    xb, _ = cv_filter.predict(xf, c, -0.4, 3.0, 3.0, yaw, a)
    assert xb == pytest.approx(x)
    # the input for the first 0.1 s only, then constant velocity
    xp, _ = cv_filter.predict(x, c, 0.4, 3.0, 3.0, yaw, a, 0.1)
    assert xp[2] == pytest.approx(x[2] + a * 0.1 * cs)
    assert xp[0] == pytest.approx(x[0] + x[2] * 0.4 + (0.5 * a * 0.01 + a * 0.1 * 0.3) * cs)


def test_v2x_observation_carries_the_bsm_acceleration():
    target = synth.TruthTarget("lead", 20.0, 0.0, V0_MPS, 0.0, bsm_id="0000abcd")
    report = synth.bsm(1.0, target, FRAME, np.random.default_rng(1))
    assert v2x_observation(report, FRAME, V2xNoise()).accel_mps2 is None
    report = dataclasses.replace(report, accel_mps2=-2.5)
    assert v2x_observation(report, FRAME, V2xNoise()).accel_mps2 == -2.5


def test_negative_hold_is_rejected():
    from carma.environment.sensor_fusion.errors import FusionConfigError
    with pytest.raises(FusionConfigError, match="v2x_accel_hold_s"):
        TrackerConfig(v2x_accel_hold_s=-0.1)


def test_braking_input_stops_at_standstill():
    """A BSM's deceleration held past the stop does not make the track reverse."""
    c = cv_filter.pack(np.eye(4))
    x = (0.0, 0.0, 1.0, 0.0)                 # 1 m/s east, braking at 4 m/s^2: stops in 0.25 s
    xs, _ = cv_filter.predict(x, c, 0.5, 3.0, 3.0, 0.0, -4.0)
    assert xs[2] == pytest.approx(0.0, abs=1e-12)
    assert xs[0] == pytest.approx(1.0 * 0.25 - 0.5 * 4.0 * 0.25 ** 2)   # 0.125 m, then stopped
    # retrodicting an accelerating vehicle back past its start does not reverse it either
    xb, _ = cv_filter.predict(x, c, -0.5, 3.0, 3.0, 0.0, 4.0)
    assert xb[2] == pytest.approx(0.0, abs=1e-12)
    assert xb[0] == pytest.approx(-(1.0 * 0.25 - 0.5 * 4.0 * 0.25 ** 2))
