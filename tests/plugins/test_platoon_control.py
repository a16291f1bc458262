"""The platoon follower's gap policy, leader choice, CACC law and string stability."""

from __future__ import annotations

import importlib.util
import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from carma.plugins.platooning.control import (
    CaccInputs,
    CaccLaw,
    CaccParams,
    GapPolicy,
    LeaderMode,
    LeaderSelector,
    MemberView,
    PlatoonControlError,
    PredecessorData,
    closed_loop_poles,
    gap_to_member_m,
    peak_string_gain,
    predicted_accel_mps2,
    smallest_stable_time_gap_s,
    string_transfer,
)

_BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_string_stability.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_string_stability", _BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, mod)  # dataclasses look their module up while executing
    spec.loader.exec_module(mod)
    return mod


# ---------------------------------------------------------------- gap policy
def test_gap_policy_desired_gap_and_error():
    pol = GapPolicy(time_gap_s=0.6, standstill_m=2.0)
    assert pol.desired_gap_m(25.0) == pytest.approx(17.0)
    assert pol.desired_gap_m(25.0, gaps=3) == pytest.approx(51.0)
    assert pol.desired_gap_m(-1.0) == pytest.approx(2.0)  # never below standstill
    assert pol.spacing_error_m(20.0, 25.0) == pytest.approx(3.0)


@pytest.mark.parametrize("kwargs, word", [
    ({"time_gap_s": 0.0}, "time_gap_s"),
    ({"time_gap_s": math.nan}, "time_gap_s"),
    ({"standstill_m": -1.0}, "standstill_m"),
    ({"standstill_m": math.inf}, "standstill_m"),
])
def test_gap_policy_refuses_bad_parameters(kwargs, word):
    with pytest.raises(PlatoonControlError, match=word):
        GapPolicy(**kwargs)


def test_gap_policy_refuses_bad_gap_count():
    with pytest.raises(PlatoonControlError, match="gaps"):
        GapPolicy().desired_gap_m(20.0, gaps=0)


@pytest.mark.parametrize("kwargs, word", [
    ({"kp_per_s2": 0.0}, "kp_per_s2"), ({"kd_per_s": -0.1}, "kd_per_s"),
    ({"ff_lag_s": 0.0}, "ff_lag_s"), ({"ff_lead_s": -0.1}, "ff_lead_s"),
    ({"max_accel_mps2": math.nan}, "max_accel_mps2"), ({"max_data_age_s": 0.0}, "max_data_age_s"),
    ({"speed_window_mps": -5.0}, "speed_window_mps"), ({"speed_gain_per_s": 0.0}, "speed_gain_per_s"),
])
def test_cacc_params_refuse_bad_values(kwargs, word):
    with pytest.raises(PlatoonControlError, match=word):
        CaccParams(**kwargs)


def test_inputs_refuse_non_finite_and_bad_gaps():
    with pytest.raises(PlatoonControlError, match="gap_m"):
        CaccInputs(time_s=0.0, speed_mps=20.0, accel_mps2=0.0, gap_m=math.nan, predecessor=None)
    with pytest.raises(PlatoonControlError, match="gaps"):
        CaccInputs(time_s=0.0, speed_mps=20.0, accel_mps2=0.0, gap_m=10.0, predecessor=None, gaps=0)
    with pytest.raises(PlatoonControlError, match="accel_mps2"):
        PredecessorData(speed_mps=20.0, accel_mps2=math.inf, stamp_s=0.0)


# ---------------------------------------------------------------- the law
def _inputs(t, *, v=25.0, a=0.0, gap=17.0, pred=None, rate=0.0, upstream=None):
    return CaccInputs(time_s=t, speed_mps=v, accel_mps2=a, gap_m=gap, predecessor=pred, gap_rate_mps=rate,
                      upstream=upstream)


def test_steady_state_holds_speed():
    law = CaccLaw()
    for k in range(50):
        t = 0.1 * k
        out = law.step(_inputs(t, pred=PredecessorData(25.0, 0.0, t - 0.05)))
    assert out.speed_mps == pytest.approx(25.0, abs=1e-9)
    assert out.accel_mps2 == pytest.approx(0.0, abs=1e-9)
    assert not out.stale and not out.limited
    assert out.data_age_s == pytest.approx(0.05)


def test_acceleration_and_speed_limits():
    law = CaccLaw()
    out = None
    for k in range(40):  # far too far back: the law wants to close at full acceleration
        t = 0.1 * k
        out = law.step(_inputs(t, gap=200.0, pred=PredecessorData(25.0, 2.0, t)))
    assert out.accel_mps2 == pytest.approx(2.5)
    assert out.limited
    assert out.max_accel_mps2 == 2.5 and out.max_decel_mps2 == 2.5
    law = CaccLaw()
    for k in range(40):  # far too close: full braking, never more than the limit
        t = 0.1 * k
        out = law.step(_inputs(t, gap=3.0, pred=PredecessorData(25.0, -6.0, t)))
    assert out.accel_mps2 == pytest.approx(-2.5)
    # own speed 40 m/s behind a vehicle commanded to 20 m/s: command within 10 m/s of it
    law = CaccLaw()
    out = law.step(_inputs(0.0, v=40.0, gap=60.0, pred=PredecessorData(20.0, 0.0, 0.0, cmd_speed_mps=20.0)))
    assert out.speed_mps == pytest.approx(30.0)
    assert out.limited
    assert out.accel_mps2 == pytest.approx(-2.5)  # what the speed loop will do is what is sent
    # at rest behind a stopped vehicle, never a negative speed command
    out = CaccLaw().step(_inputs(0.0, v=0.0, gap=1.0, pred=PredecessorData(0.0, 0.0, 0.0)))
    assert out.speed_mps == 0.0 and out.accel_mps2 == 0.0


def test_no_wind_up_past_the_limit():
    law = CaccLaw()
    for k in range(100):
        law.step(_inputs(0.1 * k, gap=200.0, pred=PredecessorData(25.0, 0.0, 0.1 * k)))
    # the gap is right again: the command leaves the limit at once instead of unwinding
    out = law.step(_inputs(10.0, gap=17.0, pred=PredecessorData(25.0, 0.0, 10.0)))
    assert out.accel_mps2 < 2.5


def test_stale_data_flagged_and_not_used():
    fresh, old = CaccLaw(), CaccLaw()
    for k in range(10):
        t = 0.1 * k
        a = fresh.step(_inputs(t, pred=PredecessorData(25.0, -2.0, t - 0.1)))
        b = old.step(_inputs(t, pred=PredecessorData(25.0, -2.0, t - 0.8)))
    assert not a.stale and b.stale
    assert a.accel_mps2 < -0.5  # the sent braking is fed forward
    none = CaccLaw()
    for k in range(10):
        c = none.step(_inputs(0.1 * k, pred=None))
    assert c.stale and c.data_age_s is None
    assert b.accel_mps2 == pytest.approx(c.accel_mps2)  # old data change nothing: not extrapolated
    assert b.data_age_s == pytest.approx(0.8)


def test_lost_status_is_bridged_from_the_vehicle_ahead_of_the_followed_one():
    """The followed vehicle's STATUS stops while the one ahead of it brakes: the feed-forward
    moves toward that braking with the time gap's time constant instead of holding 0."""
    h = 0.6
    assert predicted_accel_mps2(0.0, 0.0, -2.0, h) == 0.0
    assert predicted_accel_mps2(0.0, h, -2.0, h) == pytest.approx(-2.0 * (1.0 - math.exp(-1.0)))
    assert predicted_accel_mps2(-1.0, 50.0, -2.0, h) == pytest.approx(-2.0)
    bridged, held = CaccLaw(GapPolicy(h, 2.0)), CaccLaw(GapPolicy(h, 2.0))
    last = PredecessorData(25.0, 0.0, 0.0)  # the followed vehicle's last STATUS, at t = 0
    for k in range(1, 7):
        t = 0.1 * k
        up = PredecessorData(25.0, -2.0, t - 0.05)  # the vehicle ahead of it brakes, heard fresh
        a = bridged.step(_inputs(t, pred=last, upstream=up))
        b = held.step(_inputs(t, pred=last))
    assert not a.stale and not b.stale
    assert a.accel_mps2 < b.accel_mps2 - 0.3  # the bridge brakes; holding the old value does not
    # within predict_after_s (no STATUS lost yet) the followed vehicle's own data are used as they are
    one, two = CaccLaw(), CaccLaw()
    x = one.step(_inputs(0.1, pred=PredecessorData(25.0, 0.0, 0.0), upstream=PredecessorData(25.0, -2.0, 0.09)))
    y = two.step(_inputs(0.1, pred=PredecessorData(25.0, 0.0, 0.0)))
    assert x.accel_mps2 == y.accel_mps2
    # an upstream older than the followed vehicle's own data is no better: not used
    old_up = PredecessorData(25.0, -2.0, -0.1)
    z = CaccLaw().step(_inputs(0.3, pred=PredecessorData(25.0, 0.0, 0.0), upstream=old_up))
    w = CaccLaw().step(_inputs(0.3, pred=PredecessorData(25.0, 0.0, 0.0)))
    assert z.accel_mps2 == w.accel_mps2


def test_stamp_from_the_future_is_stale():
    out = CaccLaw().step(_inputs(1.0, pred=PredecessorData(25.0, 0.0, 1.5)))
    assert out.stale


def test_time_must_advance():
    law = CaccLaw()
    law.step(_inputs(1.0))
    with pytest.raises(PlatoonControlError, match="time must advance"):
        law.step(_inputs(1.0))


def test_law_refuses_wrong_types():
    with pytest.raises(PlatoonControlError, match="GapPolicy"):
        CaccLaw(policy=0.6)
    with pytest.raises(PlatoonControlError, match="CaccInputs"):
        CaccLaw().step({"time_s": 0.0})


# ---------------------------------------------------------------- leader choice
def _platoon(gaps_m, speed=20.0, length=5.0):
    """Members front to back with the given gaps (leader first); returns (ahead, host dtd)."""
    dtd = 1000.0
    ahead = [MemberView("L", dtd, speed, length)]
    for i, g in enumerate(gaps_m[:-1]):
        dtd = dtd - length - g
        ahead.append(MemberView(f"m{i + 1}", dtd, speed, length))
    host = dtd - length - gaps_m[-1]
    return ahead, host


def test_lf_and_pf():
    ahead, host = _platoon([15.0, 15.0, 15.0])
    assert LeaderSelector(LeaderMode.LF).select(host, 20.0, ahead) == 0
    assert LeaderSelector(LeaderMode.PF).select(host, 20.0, ahead) == 2


def test_apf_hysteresis():
    sel = LeaderSelector(LeaderMode.APF)  # 10 m, 0.4 s / 0.7 s
    ahead, host = _platoon([16.0, 16.0, 16.0, 16.0])  # headways 0.8 s
    assert sel.select(host, 20.0, ahead) == 0
    ahead, host = _platoon([16.0, 7.9, 16.0, 16.0])  # pair (m1, m2): 7.9 m / 20 m/s = 0.395 s
    assert sel.select(host, 20.0, ahead) == 2  # the rear of the violating pair
    assert sel.following_id == "m2"
    ahead, host = _platoon([16.0, 12.0, 16.0, 16.0])  # 0.6 s: inside the band, keep m2
    assert sel.select(host, 20.0, ahead) == 2
    ahead, host = _platoon([16.0, 14.2, 16.0, 16.0])  # 0.71 s: all above 0.7 s -> leader
    assert sel.select(host, 20.0, ahead) == 0
    assert sel.following_id is None


def test_apf_min_gap_follows_predecessor():
    sel = LeaderSelector(LeaderMode.APF)
    ahead, host = _platoon([30.0, 30.0, 9.0])
    assert sel.select(host, 20.0, ahead) == 2


def test_apf_own_pair_violation_follows_predecessor():
    sel = LeaderSelector(LeaderMode.APF, min_gap_m=5.0)
    ahead, host = _platoon([16.0, 16.0, 7.0])  # host's own headway 0.35 s
    assert sel.select(host, 20.0, ahead) == 2


def test_apf_forgets_a_member_that_left():
    sel = LeaderSelector(LeaderMode.APF)
    ahead, host = _platoon([16.0, 7.9, 16.0, 16.0])
    assert sel.select(host, 20.0, ahead) == 2
    ahead = [m for m in ahead if m.vehicle_id != "m2"]
    assert sel.select(host, 20.0, ahead) in range(len(ahead))


@pytest.mark.parametrize("kwargs, word", [
    ({"min_gap_m": 0.0}, "min_gap_m"),
    ({"headway_lower_s": 0.7, "headway_upper_s": 0.4}, "headway_upper_s"),
    ({"mode": "APF"}, "mode"),
])
def test_selector_refuses_bad_parameters(kwargs, word):
    with pytest.raises(PlatoonControlError, match=word):
        LeaderSelector(**kwargs)


def test_selector_needs_members_ahead():
    with pytest.raises(PlatoonControlError, match="no members ahead"):
        LeaderSelector().select(0.0, 20.0, [])


def test_gap_to_member_removes_bodies():
    ahead, host = _platoon([10.0, 11.0, 12.0])
    assert gap_to_member_m(host, ahead, 2) == pytest.approx(12.0)
    assert gap_to_member_m(host, ahead, 0) == pytest.approx(10.0 + 11.0 + 12.0)  # the bodies between removed
    with pytest.raises(PlatoonControlError, match="index 3"):
        gap_to_member_m(host, ahead, 3)


# ---------------------------------------------------------------- string stability
@pytest.mark.parametrize("delay_s", [0.1, 0.15, 0.2])
@pytest.mark.parametrize("theta_s", [0.05, 0.1])
def test_gamma_at_most_one_at_chosen_parameters(delay_s, theta_s):
    assert peak_string_gain(time_gap_s=0.6, actuator_lag_s=0.5, comm_delay_s=delay_s,
                            actuation_delay_s=theta_s) <= 1.0 + 1e-6


def test_gamma_above_one_without_feedforward_and_without_lead():
    assert peak_string_gain(time_gap_s=0.6, actuator_lag_s=0.5, comm_delay_s=0.1,
                            feedforward=False) > 1.2
    plain = CaccParams(ff_lead_s=0.2, ff_lag_s=0.2)  # Ploeg's plain feed-forward
    assert peak_string_gain(time_gap_s=0.6, actuator_lag_s=0.5, comm_delay_s=0.2, params=plain) > 1.05


def test_gamma_is_one_at_dc_and_rolls_off():
    g = np.abs(string_transfer(np.array([1e-4, 50.0]), time_gap_s=0.6, actuator_lag_s=0.5, comm_delay_s=0.1))
    assert g[0] == pytest.approx(1.0, abs=1e-6)
    assert g[1] < 0.1


def test_lag_08_smallest_time_gap():
    h = smallest_stable_time_gap_s(actuator_lag_s=0.8, comm_delays_s=(0.1, 0.2), actuation_delay_s=0.1)
    assert h is not None and 0.3 <= h <= 0.6
    assert peak_string_gain(time_gap_s=h - 0.05, actuator_lag_s=0.8, comm_delay_s=0.2,
                            actuation_delay_s=0.1) > 1.0 + 1e-6


def test_follower_loop_internally_stable():
    for tau in (0.5, 0.8):
        assert closed_loop_poles(actuator_lag_s=tau, actuation_delay_s=0.1).real.max() < -0.05


def test_time_domain_errors_do_not_grow_along_the_string():
    bench = _bench()
    r = bench.simulate(vehicles=8, time_gap_s=0.6, lag_s=0.5, delay_s=0.2)
    peaks = r["peaks_m"]
    assert all(b <= a + 1e-3 for a, b in itertools.pairwise(peaks)), peaks
    assert peaks[0] < 1.5 and r["min_gap_m"] > 10.0
    acc = bench.simulate(vehicles=8, time_gap_s=0.6, lag_s=0.5, delay_s=0.2, feedforward=False)
    assert acc["peaks_m"][-1] > 2.0 * acc["peaks_m"][0]


def test_time_domain_with_loss_stays_bounded():
    bench = _bench()
    r = bench.simulate(vehicles=8, time_gap_s=0.6, lag_s=0.5, delay_s=0.1, loss=0.2, seed=1)
    peaks = r["peaks_m"]
    assert peaks[-1] <= max(peaks[0], 0.5), peaks
    assert r["min_gap_m"] > 10.0
