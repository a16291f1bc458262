"""IDM car following and MOBIL lane changes."""

import math

import numpy as np
import pytest
from conftest import human, run, state

from carma.sim.events import SpeedDisturbance
from carma.sim.traffic import FREE_GAP_M, LaneIndex, MobilParams, idm_accel


@pytest.mark.parametrize("v, v0, expected", [
    (0.0, 30.0, 1.0),
    (15.0, 30.0, 1.0 * (1 - 0.5 ** 4)),
    (30.0, 30.0, 0.0),
    (33.0, 30.0, 1.0 * (1 - 1.1 ** 4)),
])
def test_idm_free_road_term(v, v0, expected):
    a = idm_accel(v, v0, FREE_GAP_M, 0.0, 1.5, 1.0, 1.67, 2.0)
    assert a == pytest.approx(expected)


def test_idm_equilibrium_gap_gives_zero_acceleration():
    v, v0, T, s0 = 20.0, 30.0, 1.5, 2.0
    s_star = s0 + v * T
    s_eq = s_star / math.sqrt(1 - (v / v0) ** 4)
    assert idm_accel(v, v0, s_eq, v, T, 1.0, 1.67, s0) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("speed_mps", [10.0, 20.0, 30.0])
def test_idm_stops_behind_stopped_car_at_about_s0(make_world, speed_mps):
    w = make_world()
    w.add_vehicle(human("stopped", 1, 900.0, 0.0))
    w.schedule(SpeedDisturbance("stopped", 0.0, 0.0, hold_s=1.0e4))  # held at rest
    w.add_vehicle(human("follower", 1, 900.0 - 4.8 - 250.0, speed_mps, desired_mps=30.0,
                        min_gap_m=2.0))
    run(w, 120.0)
    f, s = state(w, "follower"), state(w, "stopped")
    gap = s.s_m - s.length_m - f.s_m
    assert f.speed_mps == pytest.approx(0.0, abs=1e-3)
    assert gap == pytest.approx(2.0, abs=0.3)
    assert w.collision_count == 0


def test_lane_index_leaders_and_neighbours():
    s = np.array([10.0, 50.0, 30.0, 80.0])
    lane = np.array([0, 0, 1, 1])
    lane2 = np.array([-1, -1, 0, -1])  # vehicle 2 is changing between lanes 1 and 0
    idx = LaneIndex(s, lane, lane2)
    leaders = idx.leaders()
    assert leaders[:, 0].tolist() == [2, -1]
    assert leaders[:, 1].tolist() == [-1, -1]
    assert sorted(leaders[:, 2].tolist()) == [1, 3]  # a leader in each lane it occupies
    assert leaders[:, 3].tolist() == [-1, -1]
    lead, foll = idx.neighbours(np.array([0, 1]), np.array([40.0, 40.0]))
    assert lead.tolist() == [1, 3]
    assert foll.tolist() == [2, 2]


MOBIL = MobilParams(politeness=0.25, safe_decel_mps2=4.0, threshold_mps2=0.2,
                    keep_right_bias_mps2=0.0, cooldown_s=100.0)


def test_mobil_changes_lane_behind_slow_leader_when_left_lane_free(make_world):
    w = make_world()
    w.add_vehicle(human("slow", 0, 500.0, 15.0, desired_mps=15.0))
    w.add_vehicle(human("fast", 0, 450.0, 25.0, desired_mps=30.0, mobil=MOBIL))
    run(w, 10.0)
    assert state(w, "fast").road_lane == 1
    assert w.collision_count == 0


def test_mobil_waits_while_target_lane_unsafe(make_world):
    w = make_world()
    w.add_vehicle(human("slow", 0, 500.0, 15.0, desired_mps=15.0))
    w.add_vehicle(human("fast", 0, 450.0, 25.0, desired_mps=30.0, mobil=MOBIL))
    # a fast car right behind in the target lane: changing would force it to brake hard
    w.add_vehicle(human("overtaker", 1, 445.0, 35.0, desired_mps=35.0))
    w.step()
    assert state(w, "fast").road_lane == 0
    events = [e for e in w.drain_events() if e.kind == "lane_change_started"]
    assert events == []


def test_mobil_unsafe_then_changes_after_the_gap_opens(make_world):
    w = make_world()
    w.add_vehicle(human("slow", 0, 500.0, 15.0, desired_mps=15.0))
    w.add_vehicle(human("fast", 0, 450.0, 25.0, desired_mps=30.0, mobil=MOBIL))
    w.add_vehicle(human("overtaker", 1, 445.0, 35.0, desired_mps=35.0))
    started = []
    for _ in range(150):
        w.step()
        started += [e for e in w.drain_events() if e.kind == "lane_change_started"]
    assert [e.vehicle_ids for e in started] == [("fast",)]
    over = state(w, "overtaker")
    assert over.s_m > state(w, "fast").s_m  # it let the overtaker pass first
    assert w.collision_count == 0


def test_mobil_stays_without_incentive(make_world):
    w = make_world()
    w.add_vehicle(human("alone", 1, 450.0, 25.0, desired_mps=25.0,
                        mobil=MobilParams(keep_right_bias_mps2=0.0)))
    run(w, 10.0)
    assert state(w, "alone").road_lane == 1


def test_mobil_keep_right_bias_moves_a_free_car_right(make_world):
    w = make_world()
    w.add_vehicle(human("alone", 2, 450.0, 25.0, desired_mps=25.0,
                        mobil=MobilParams(keep_right_bias_mps2=0.3, cooldown_s=1.0)))
    run(w, 20.0)
    assert state(w, "alone").road_lane == 0


def test_no_lane_change_into_an_enter_forbidden_lane(make_world):
    w = make_world("freeway_onramp")
    w.add_vehicle(human("slow", 1, 550.0, 10.0, desired_mps=10.0))
    w.add_vehicle(human("blocker", 2, 520.0, 10.0, desired_mps=10.0))
    w.add_vehicle(human("fast", 1, 500.0, 25.0, desired_mps=30.0, mobil=MOBIL))
    run(w, 5.0)
    assert state(w, "fast").road_lane == 1  # lane 0 (acceleration lane) may not be entered


def test_merging_traffic_leaves_the_acceleration_lane_before_it_ends(make_world):
    w = make_world("freeway_onramp")
    w.add_vehicle(human("merger", 0, 300.0, 20.0, desired_mps=25.0, mobil=MOBIL))
    run(w, 30.0)
    assert state(w, "merger").road_lane == 1
    assert state(w, "merger").s_m > 700.0
