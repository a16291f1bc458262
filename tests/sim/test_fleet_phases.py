"""The typed fleet and the step phases on their own (no World)."""

import math

import numpy as np
import pytest

from carma.sim import phases
from carma.sim.errors import SimError
from carma.sim.fleet import FLEET_COLUMNS, Fleet
from carma.sim.road_catalog import ROADS
from carma.sim.traffic import LaneIndex


def _row(**over):
    """Column values of a plain car (IDM defaults, no MOBIL)."""
    values = {name: (np.nan if name == "v0_mps" else 0) for name, _, _ in FLEET_COLUMNS}
    values.update(length_m=4.8, width_m=1.9, accel_max_mps2=2.5, decel_max_mps2=7.5,
                  jerk_mps3=math.inf, tau_s=0.0, v0_factor=1.0, headway_s=1.5,
                  idm_accel_mps2=1.0, idm_decel_mps2=1.67, min_gap_m=2.0, idm_delta=4.0,
                  safe_decel_mps2=4.0, lc_duration_s=1.0, lc_to=-1, mobil=False,
                  crashed=False, robotic=False)
    values.update(over)
    return values


def test_fleet_grows_by_doubling_and_keeps_every_row():
    f = Fleet(capacity=2)
    for k in range(9):
        f.append(f"v{k}", **_row(s_m=10.0 * k, uid=k + 1, lane=k % 2))
    assert len(f) == 9 and f.capacity == 16
    assert f.s_m.tolist() == [10.0 * k for k in range(9)]
    assert f.uid.dtype == np.int64 and f.mobil.dtype == bool
    assert f.row("v4") == 4 and "v8" in f and f.row("nope") is None


def test_fleet_keep_preserves_order_and_row_lookup():
    f = Fleet()
    for k in range(5):
        f.append(f"v{k}", **_row(s_m=float(k), uid=k + 1))
    f.keep(np.array([True, False, True, False, True]))
    assert f.names == ["v0", "v2", "v4"] and f.s_m.tolist() == [0.0, 2.0, 4.0]
    assert f.row("v4") == 2 and f.row("v1") is None
    f.append("v5", **_row(s_m=5.0, uid=6))  # reuses the freed rows
    assert f.names[-1] == "v5" and f.s_m.tolist() == [0.0, 2.0, 4.0, 5.0]


def test_fleet_columns_are_written_in_place_never_rebound():
    f = Fleet()
    f.append("a", **_row())
    f.v_mps[:] = 3.0
    assert f.v_mps[0] == 3.0
    with pytest.raises(SimError, match="v_mps is a column view"):
        f.v_mps = np.array([1.0])


def test_fleet_append_names_missing_and_unknown_columns():
    f = Fleet()
    values = _row()
    del values["brake"]
    with pytest.raises(SimError, match=r"missing columns \['brake'\]"):
        f.append("a", **values)
    with pytest.raises(SimError, match=r"unknown \['speed'\]"):
        f.append("a", **_row(), speed=1.0)
    f.append("a", **_row())
    with pytest.raises(SimError, match="already present"):
        f.append("a", **_row())
    with pytest.raises(SimError, match="mask of shape"):
        f.keep(np.array([True, False]))


def test_integrate_follows_the_exact_first_order_lag():
    road = ROADS["freeway_straight"]
    f = Fleet()
    d = float(road.lane_center_offset_m(np.array([1]), np.array([500.0]))[0])
    f.append("a", **_row(s_m=500.0, d_m=d, v_mps=20.0, tau_s=0.5, lane=1, lc_from=1))
    completed = phases.integrate(f, road, np.array([2.0]), 0.1)
    assert completed == []
    assert f.a_mps2[0] == pytest.approx(2.0 * (1.0 - math.exp(-0.2)))
    mean = 2.0 - 2.0 * (0.5 / 0.1) * (1.0 - math.exp(-0.2))
    assert f.v_mps[0] == pytest.approx(20.0 + 0.1 * mean)
    assert f.a_cmd_mps2[0] == 2.0 and f.time_in_s[0] == pytest.approx(0.1)


def test_integrate_stops_at_rest_and_reports_completed_lane_changes():
    road = ROADS["freeway_straight"]
    f = Fleet()
    d = float(road.lane_center_offset_m(np.array([1]), np.array([500.0]))[0])
    f.append("a", **_row(s_m=500.0, d_m=d, v_mps=0.5, lane=1, lc_from=1, lc_to=2,
                         lc_progress=0.99, lc_duration_s=4.0))
    completed = phases.integrate(f, road, np.array([-7.5]), 0.1)
    assert f.v_mps[0] == 0.0 and f.a_mps2[0] == 0.0
    assert f.s_m[0] == pytest.approx(500.0 + 0.5 ** 2 / (2 * 7.5))
    assert completed == [(0, 2)] and f.lc_to[0] == -1 and f.lane[0] == 2


def test_car_following_brakes_for_a_slow_leader_and_mobil_passes_it():
    road = ROADS["freeway_straight"]
    lanes = phases.LaneTable.of(road)
    f = Fleet()
    for k, (s, v) in enumerate(((500.0, 30.0), (530.0, 10.0))):
        d = float(road.lane_center_offset_m(np.array([0]), np.array([s]))[0])
        f.append(f"v{k}", **_row(s_m=s, d_m=d, v_mps=v, uid=k + 1, mobil=True, politeness=0.25,
                                 threshold_mps2=0.2, keep_right_mps2=0.1, mobil_lc_duration_s=3.0))
    index = LaneIndex(f.s_m, f.lane, f.second_lane())
    acc, leaders = phases.car_following(f, lanes, [], index)
    assert leaders[0].tolist() == [1, -1] and acc[0] < -3.0
    starts = phases.mobil_lane_changes(f, lanes, [], index, leaders, acc, 0.0)
    assert starts == [(0, 1)]  # the follower moves left; the slow leader has no reason to


def _blocked_pairs(road, pairs):
    f = Fleet()
    for k, (lane, s, v) in enumerate(pairs):
        d = float(road.lane_center_offset_m(np.array([lane]), np.array([s]))[0])
        f.append(f"v{k}", **_row(s_m=s, d_m=d, v_mps=v, uid=k + 1, lane=lane, lc_from=lane,
                                 mobil=True, politeness=0.0, threshold_mps2=0.2,
                                 mobil_lc_duration_s=3.0))
    return f


def _mobil_starts(road, f):
    lanes = phases.LaneTable.of(road)
    index = LaneIndex(f.s_m, f.lane, f.second_lane())
    acc, leaders = phases.car_following(f, lanes, [], index)
    return phases.mobil_lane_changes(f, lanes, [], index, leaders, acc, 0.0)


def test_mobil_lets_only_the_larger_gain_into_one_gap():
    road = ROADS["freeway_straight"]
    right = ((0, 500.0, 30.0), (0, 525.0, 5.0))  # blocked in lane 0
    left = ((2, 501.0, 30.0), (2, 520.0, 5.0))  # blocked in lane 2, nearer its leader
    assert _mobil_starts(road, _blocked_pairs(road, right)) == [(0, 1)]
    assert _mobil_starts(road, _blocked_pairs(road, left)) == [(0, 1)]
    both = _mobil_starts(road, _blocked_pairs(road, right + left))
    assert both == [(2, 1)]  # side by side, the larger gain (the more blocked one) goes


def test_human_drivers_answer_a_takeover_request_after_their_reaction_time():
    from carma.sim.human import ACTION_TAKE_CONTROL, MODE_SPEED, HumanDrivers
    from carma.sim.rng import RngStreams
    from carma.sim.vehicles import HumanDriverParams, VehicleDynamics

    events = []
    humans = HumanDrivers(RngStreams(1), lambda *e: events.append(e))
    f = Fleet()
    f.append("veh1", **_row(s_m=500.0, v_mps=20.0, uid=1, lane=1, lc_from=1))
    humans.add("veh1", HumanDriverParams(takeover_reaction_s=1.2), VehicleDynamics(), True)
    humans.set_command("veh1", f, MODE_SPEED, 25.0, 0.0, time_s=0.0)
    acc = humans.apply_controls(f, np.array([[-1], [-1]]), np.array([0.0]), time_s=0.0)
    assert f.robotic[0] and acc[0] == pytest.approx(2.5)  # 1/s x 5 m/s, within the plant's limit
    humans.instruct("veh1", f, ACTION_TAKE_CONTROL, time_s=0.0)
    humans.instruct("veh1", f, ACTION_TAKE_CONTROL, time_s=1.0)  # a repeat does not delay it
    humans.run_takeovers(f, time_s=1.1)
    assert events == []
    humans.run_takeovers(f, time_s=1.2)
    assert events == [("driver_override", ("veh1",), "operator asked to take control",
                       {"was_engaged": True})]
    humans.set_command("veh1", f, MODE_SPEED, 25.0, 0.0, time_s=1.2)
    humans.apply_controls(f, np.array([[-1], [-1]]), np.array([0.0]), time_s=1.3)
    assert not f.robotic[0] and humans.overriding("veh1", 1.3)  # latched until disabled
    with pytest.raises(SimError, match="unknown mode 7"):
        humans.set_command("veh1", f, 7, 0.0, 0.0, time_s=1.3)
