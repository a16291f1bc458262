"""Merge metrics (carma.report.merge) from hand-made world states and events.

A CARMA vehicle starts in the ramp lane, is held at the meter, changes lanes in front of a
closing mainline car; the record says when it merged, how long it was held, the smallest
time to collision during the merge, and whether the platooning report shows it joined.
"""

from __future__ import annotations

import pytest

from carma import msgs
from carma.msgs import carma_msgs, std_msgs
from carma.report.merge import MergeMetrics, ramp_lanes
from carma.sim.road_catalog import get_road


def world(t: float, rows: list[tuple[str, int, int, float, float]]):
    """rows: (id, kind, lane, downtrack_m, speed_mps)."""
    return carma_msgs.SimWorldState(
        header=std_msgs.Header(stamp=msgs.stamp(t)),
        vehicles=[carma_msgs.SimVehicleTruth(vehicle_id=v, lane_index=lane, speed_mps=speed, length_m=5.0)
                  for v, _, lane, _, speed in rows],
        kinds=[kind for _, kind, _, _, _ in rows], downtrack_m=[s for _, _, _, s, _ in rows])


def event(t: float, kind: str, *ids: str):
    return carma_msgs.SimEvent(header=std_msgs.Header(stamp=msgs.stamp(t)), kind_name=kind, vehicle_ids=list(ids))


def test_ramp_lanes_of_the_shipped_ramp_roads():
    assert ramp_lanes(get_road("freeway_ihp")) == {0: 1400.0}
    assert ramp_lanes(get_road("freeway_onramp")) == {0: 700.0}
    assert ramp_lanes(get_road("freeway_long")) == {}


def test_a_held_then_merged_vehicle():
    m = MergeMetrics({0: 1400.0}, {"veh4": 0}, time_origin_s=100.0)
    t = 100.0
    for _ in range(30):  # 3 s held at the meter, a mainline car passes
        t += 0.1
        m.on_world_state(world(t, [("veh4", 2, 0, 800.0, 0.0), ("car", 0, 1, 700.0, 27.0)]))
    m.on_event(event(t, "lane_change_started", "veh4"))
    # during the change a mainline car 40 m behind closes at 5 m/s: TTC (40 - 5) / 5 = 7 s
    m.on_world_state(world(t + 0.1, [("veh4", 2, 0, 1100.0, 22.0), ("car", 0, 1, 1060.0, 27.0)]))
    m.on_world_state(world(t + 0.2, [("veh4", 2, 1, 1102.0, 22.0), ("car", 0, 1, 1072.0, 27.0)]))
    (rec,) = m.finish()["merges"]
    assert rec["vehicle"] == "veh4" and rec["success"]
    assert rec["time_s"] == pytest.approx(t + 0.2 - 100.0)
    assert rec["held_s"] == pytest.approx(2.9, abs=0.11)
    assert rec["min_time_to_collision_s"] == pytest.approx((1102.0 - 5.0 - 1072.0) / 5.0)
    report = {"vehicles": {"veh4": {"platooning": {"time_in_state_s": {"leader": 3.0, "follower": 12.0}}}}}
    m.merge_into(report, m.finish())
    assert report["merges"][0]["joined_platoon"] and report["vehicles"]["veh4"]["merge"]["joined_platoon"]


def test_vehicles_not_on_a_ramp_are_not_merges_and_a_collision_is_a_failure():
    m = MergeMetrics({0: 1400.0}, {"veh4": 0})
    m.on_world_state(world(1.0, [("veh0", 2, 0, 300.0, 25.0), ("veh4", 2, 0, 800.0, 10.0)]))
    m.on_event(event(1.5, "collision", "veh4", "car"))
    m.on_world_state(world(2.0, [("veh0", 2, 0, 325.0, 25.0), ("veh4", 2, 1, 1120.0, 20.0)]))
    (rec,) = m.finish()["merges"]
    assert rec["vehicle"] == "veh4" and not rec["success"] and rec["min_time_to_collision_s"] is None


def test_never_merged():
    m = MergeMetrics({0: 1400.0}, {"veh4": 0})
    m.on_world_state(world(1.0, [("veh4", 2, 0, 800.0, 0.0)]))
    (rec,) = m.finish()["merges"]
    assert not rec["success"] and rec["time_s"] is None and rec["joined_platoon"] is False
