"""Shipped scenarios, world only: physical outcomes."""

import pytest

from carma.sim.scenario import build_world, load_scenario


def _run(world, until_s, probe=None):
    out = []
    while world.time_s < until_s - 1e-9:
        world.step()
        if probe is not None:
            out.append(probe(world))
    return out


_PROFILE = """
name: profile
description: the reference's standard disturbance on a human-driven vehicle
road: freeway_long
duration_s: 200.0
step_s: 0.1
vehicles:
  - {id: leader, type: human, lane: 0, downtrack_m: 260, speed_mps: 25, driver: {desired_speed_mps: 25},
     dynamics: {actuator_lag_s: 0.0}}
events:
  - {type: speed_disturbance, vehicle: leader, at_s: 60, target_speed_mps: 20, change_rate_mps2: 2.0,
     hold_s: 20, return_rate_mps2: 1.0, return_speed_mps: 25}
"""


def test_a_human_leader_follows_the_standard_disturbance_profile(tmp_path):
    path = tmp_path / "profile.yaml"
    path.write_text(_PROFILE)
    world = build_world(load_scenario(path), seed=1)
    speeds = dict(_run(world, 200.0, lambda w: (round(w.time_s, 1), w.truth(["leader"])[0].speed_mps)))
    assert speeds[59.0] == pytest.approx(25.0, abs=0.05)
    assert speeds[61.0] == pytest.approx(23.0, abs=0.3)  # braking at 2 m/s^2
    assert speeds[70.0] == pytest.approx(20.0, abs=0.05)
    assert speeds[85.0] == pytest.approx(22.5, abs=0.3)  # back up at 1 m/s^2 from 82.5 s
    assert speeds[150.0] == pytest.approx(25.0, abs=0.05)
    assert world.collision_count == 0


def test_onramp_carma_vehicle_driven_by_its_human_merges_before_the_lane_ends():
    world = build_world(load_scenario("onramp_merge"), seed=2)
    trace = _run(world, 60.0, lambda w: w.truth(["veh1"])[0] if "veh1" in w.vehicle_ids else None)
    trace = [t for t in trace if t is not None]
    assert max(t.s_m for t in trace if t.road_lane == 0) < 700.0
    assert trace[-1].road_lane == 1
    assert world.collision_count == 0


def test_bench_scenario_keeps_about_one_hundred_vehicles():
    world = build_world(load_scenario("bench_traffic_100"), seed=1)
    counts = _run(world, 60.0, lambda w: len(w.vehicle_ids))
    assert 80 <= min(counts) and max(counts) <= 125
    assert world.collision_count == 0
