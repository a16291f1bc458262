"""The follower's mode logic: CACC, closing on a long gap, ACC fallback on stale data or a cut-in."""

from __future__ import annotations

import pytest

from carma.plugins.platooning.control import CaccParams, GapPolicy, PlatoonControlError, PredecessorData
from carma.plugins.platooning.follower import FollowerConfig, FollowerController, FollowMode

POLICY = GapPolicy(0.6, 2.0)
V = 25.0
DESIRED = POLICY.desired_gap_m(V)


def fresh(now: float, speed: float = V, accel: float = 0.0, cmd: float | None = V) -> PredecessorData:
    return PredecessorData(speed, accel, now - 0.1, cmd)


def test_at_the_policy_gap_the_law_holds_the_speed() -> None:
    f = FollowerController()
    for k in range(50):
        now = 10.0 + 0.1 * k
        out = f.step(now, V, 0.0, DESIRED, fresh(now), 29.0, gap_rate_mps=0.0)
    assert out.mode is FollowMode.CACC and not out.uses_acc
    assert out.speed_mps == pytest.approx(V, abs=1e-6) and out.accel_mps2 == pytest.approx(0.0, abs=1e-6)
    assert out.desired_gap_m == pytest.approx(DESIRED) and out.spacing_error_m == pytest.approx(0.0, abs=1e-9)


def test_a_long_gap_is_closed_gently_then_the_full_law_takes_over() -> None:
    f = FollowerController()
    out = f.step(10.0, V, 0.0, DESIRED + 25.0, fresh(10.0), 29.0, gap_rate_mps=0.0)
    assert out.mode is FollowMode.CLOSING
    for k in range(1, 30):
        now = 10.0 + 0.1 * k
        out = f.step(now, V, out.accel_mps2, DESIRED + 25.0, fresh(now), 29.0, gap_rate_mps=0.0)
        assert out.speed_mps <= V + 3.0 + 1e-9        # closing speed window above the followed vehicle
        assert out.accel_mps2 <= 1.5 + 1e-9            # and its gentle acceleration limit
    assert out.speed_mps == pytest.approx(V + 1.5 / 1.0, abs=0.05)  # accelerating at the 1.5 m/s^2 limit
    out = f.step(13.0, V, 0.0, DESIRED + 0.5, fresh(13.0), 29.0, gap_rate_mps=0.0)
    assert out.mode is FollowMode.CACC
    # a moderate error (after a guard intervention) stays with the full law; a large one
    # (a member left ahead) goes back to closing, not the 2.5 m/s^2 law
    assert f.step(13.1, V, 0.0, DESIRED + 9.0, fresh(13.1), 29.0, gap_rate_mps=0.0).mode is FollowMode.CACC
    out = f.step(13.2, V, 0.0, DESIRED + 16.0, fresh(13.2), 29.0, gap_rate_mps=0.0)
    assert out.mode is FollowMode.CLOSING


def test_stale_data_fall_back_to_acc_and_return_only_after_a_fresh_second() -> None:
    f = FollowerController()
    f.step(10.0, V, 0.0, DESIRED, fresh(10.0), 29.0, gap_rate_mps=0.0)
    old = PredecessorData(V, 0.0, 10.0, V)
    assert f.step(10.7, V, 0.0, DESIRED, old, 29.0, gap_rate_mps=0.0).mode is FollowMode.CACC  # 0.7 s: bridged
    out = f.step(10.8, V, 0.0, DESIRED, old, 29.0, gap_rate_mps=0.0)  # 0.8 s old > 0.7 s
    assert out.mode is FollowMode.FALLBACK and out.uses_acc and out.speed_mps == 29.0 and out.accel_mps2 is None
    assert "0.80 s old" in out.reason and f.fallback_reason == out.reason
    for k in range(1, 10):  # fresh again, but for less than rejoin_fresh_s
        now = 10.8 + 0.1 * k
        out = f.step(now, V, 0.0, DESIRED, fresh(now), 29.0, gap_rate_mps=0.0)
        assert out.mode is FollowMode.FALLBACK
    out = f.step(11.9, V, 0.0, DESIRED, fresh(11.9), 29.0, gap_rate_mps=0.0)
    assert out.mode is FollowMode.CACC and not out.uses_acc
    assert f.step(12.0, V, 0.0, DESIRED, None, 29.0).mode is FollowMode.FALLBACK  # no data at all


def test_a_vehicle_in_the_gap_means_acc() -> None:
    f = FollowerController()
    f.step(10.0, V, 0.0, DESIRED, fresh(10.0), 29.0, gap_rate_mps=0.0)
    out = f.step(10.1, V, 0.0, 8.0, fresh(10.1), 29.0, gap_rate_mps=0.0, radar_consistent=False)
    assert out.mode is FollowMode.FALLBACK and "another vehicle" in out.reason


def test_braking_is_not_limited_by_the_closing_window() -> None:
    f = FollowerController()
    f.step(10.0, V, 0.0, DESIRED + 20.0, fresh(10.0), 29.0, gap_rate_mps=0.0)
    # the vehicle followed brakes hard: the command follows its commanded speed down
    out = f.step(10.1, V, 0.0, DESIRED + 19.0, fresh(10.1, speed=24.0, accel=-2.5, cmd=20.0), 29.0,
                 gap_rate_mps=-1.0)
    assert out.speed_mps <= 20.0 + 3.0 + 1e-9


@pytest.mark.parametrize("kwargs, match", [
    ({"closing_speed_mps": 0.0}, "closing_speed_mps"),
    ({"closing_exit_m": 16.0}, "closing_exit_m"),
    ({"rejoin_fresh_s": -1.0}, "rejoin_fresh_s"),
])
def test_bad_config_is_refused(kwargs, match) -> None:
    with pytest.raises(PlatoonControlError, match=match):
        FollowerConfig(**kwargs)


def test_closing_law_keeps_the_main_laws_gains() -> None:
    config = FollowerConfig(cacc=CaccParams(kp_per_s2=0.3))
    closing = config.closing_params()
    assert closing.kp_per_s2 == 0.3 and closing.speed_window_mps == 3.0 and closing.max_accel_mps2 == 1.5
