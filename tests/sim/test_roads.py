"""Roads in geodetic coordinates, their shipped route files, and signal plans."""

import math

import numpy as np
import pytest
from conftest import carma, human, state

from carma.environment.route.files import load_route_file, load_route_text
from carma.sim.errors import RoadError
from carma.sim.road_catalog import ROADS, get_road, shipped_routes
from carma.sim.roads import (
    ROUTES_DIR,
    SIGNAL_GREEN,
    SIGNAL_RED,
    SIGNAL_YELLOW,
    route_document,
    route_file_text,
)

SHIPPED = [(road.name, lane) for road, lane in shipped_routes()]


@pytest.mark.parametrize("road_name, lane", SHIPPED)
def test_shipped_route_file_matches_road_definition(road_name, lane):
    road = ROADS[road_name]
    name = route_document(road, lane)["name"]
    path = ROUTES_DIR / f"{name}.yaml"
    assert path.read_text(encoding="utf-8") == route_file_text(road, lane), (
        f"{path} is stale: run python -m carma.sim.make_routes")


@pytest.mark.parametrize("road_name, lane", SHIPPED)
def test_route_file_loads_with_the_route_package(road_name, lane):
    road = ROADS[road_name]
    route = load_route_text(route_file_text(road, lane), f"<{road_name}>")
    assert route.length_m == pytest.approx(road.route_end_m or road.length_m, abs=3.0)


@pytest.mark.parametrize("road_name, lane, s_m", [
    ("freeway_straight", 0, 500.0), ("freeway_straight", 1, 1500.0), ("freeway_straight", 2, 2500.0),
    ("freeway_onramp", 1, 300.0), ("freeway_onramp", 2, 1200.0), ("arterial_signal", 0, 400.0),
    ("arterial_signal", 1, 700.0),
])
def test_world_truth_located_on_the_route_gives_lane_and_downtrack(make_world, road_name, lane, s_m):
    road = ROADS[road_name]
    route = load_route_file(ROUTES_DIR / f"{road_name}.yaml")
    w = make_world(road_name)
    w.add_vehicle(human("v", lane, s_m, 0.0))
    t = state(w, "v")
    pos = route.locate(t.latitude_deg, t.longitude_deg)
    assert pos.lane_index == t.lane_index
    assert pos.downtrack_m == pytest.approx(s_m - t.length_m / 2.0, abs=0.05)
    assert abs(pos.crosstrack_m - (t.lane_index - route.segment_at(pos.downtrack_m).reference_lane)
               * road.lane_width_m) < 0.05


def test_lane_rank_counts_only_lanes_present(make_world):
    road = ROADS["freeway_onramp"]
    s = np.array([100.0, 500.0, 800.0])
    assert road.lane_rank(np.full(3, 1), s).tolist() == [0, 1, 0]  # ramp joins at 400, ends at 700
    assert road.lane_rank(np.full(3, 0), s).tolist()[:2] == [0, 0]


def test_lane_centres_are_one_lane_width_apart_in_the_map_plane():
    road = ROADS["freeway_straight"]
    e0, n0, _, _ = road.to_enu(1000.0, road.lane_center_offset_m(np.array(0), np.array(1000.0)))
    e1, n1, _, _ = road.to_enu(1000.0, road.lane_center_offset_m(np.array(1), np.array(1000.0)))
    assert math.hypot(e1 - e0, n1 - n0) == pytest.approx(3.7)


@pytest.mark.parametrize("road_name, heading_deg", [("freeway_straight", 60.0),
                                                     ("freeway_onramp", 95.0),
                                                     ("arterial_signal", 350.0),
                                                     ("test_track", 90.0)])
def test_road_heading_from_geodetic_definition(make_world, road_name, heading_deg):
    w = make_world(road_name)
    w.add_vehicle(human("v", 1, 800.0, 0.0))
    assert state(w, "v").heading_deg == pytest.approx(heading_deg, abs=0.05)


def test_geodetic_round_trip_through_the_road_frame():
    road = ROADS["freeway_straight"]
    lat, lon, alt = road.to_geodetic(1234.5, 5.55)
    e, n, _ = road.frame.to_enu(lat, lon, alt)
    e_ref, n_ref, _, _ = road.to_enu(1234.5, 5.55)
    assert math.hypot(e - e_ref, n - n_ref) < 0.01
    assert float(alt) == pytest.approx(90.0)


def test_onramp_lane_is_physically_separate_before_it_joins():
    road = ROADS["freeway_onramp"]
    d_start = float(road.lane_center_offset_m(np.array(0), np.array(0.0)))
    d_join = float(road.lane_center_offset_m(np.array(0), np.array(400.0)))
    assert d_start == pytest.approx(0.5 * 3.7 - 30.0)
    assert d_join == pytest.approx(0.5 * 3.7)


def test_unknown_road_and_lane_rejected():
    with pytest.raises(RoadError, match="unknown road 'nowhere'"):
        get_road("nowhere")
    with pytest.raises(RoadError, match="no lane 5"):
        ROADS["arterial_signal"].lane(5)


@pytest.mark.parametrize("t_s, approach_state, time_to_change_s", [
    (0.0, SIGNAL_GREEN, 30.0), (29.0, SIGNAL_GREEN, 1.0), (31.0, SIGNAL_YELLOW, 3.0),
    (35.0, SIGNAL_RED, 27.0), (61.9, SIGNAL_RED, 0.1), (62.0, SIGNAL_GREEN, 30.0),
    (124.0 + 10.0, SIGNAL_GREEN, 20.0),
])
def test_fixed_time_signal_plan(t_s, approach_state, time_to_change_s):
    plan = ROADS["arterial_signal"].signals[0]
    states = {gid: (st, ttc) for gid, st, ttc in plan.states_at(t_s)}
    assert states[2][0] == approach_state
    assert states[2][1] == pytest.approx(time_to_change_s)


def test_human_traffic_stops_at_red_and_goes_on_green(make_world):
    w = make_world("arterial_signal")
    w.add_vehicle(human("car", 0, 50.0, 10.0, desired_mps=10.0))  # reaches the line in the red
    trace = []
    for _ in range(800):
        w.step()
        trace.append(state(w, "car"))
    red = [t for t in trace if 34.0 < t.time_s < 62.0]  # approach red from 34 s to 62 s
    assert max(t.s_m for t in red) <= 600.0  # never past the stop line in the red
    assert min(t.speed_mps for t in red) < 1.0  # it came (almost) to a stop
    assert trace[-1].s_m > 600.0  # left on green


def test_robotic_vehicle_is_not_stopped_by_the_world_at_red(make_world):
    w = make_world("arterial_signal")
    w.add_vehicle(carma("veh1", 0, 50.0, 15.0))  # at the line at about 36.7 s, just after red
    while w.time_s < 40.0:
        w.set_actuator_command("veh1", 1, 15.0)
        w.step()
    assert state(w, "veh1").s_m > 600.0  # the platform, not the world, must obey the signal


@pytest.mark.parametrize("route_name, lane", [("freeway_onramp_lane0", 0), ("freeway_onramp", 1),
                                               ("freeway_onramp", 2), ("freeway_onramp_lane0", 1)])
def test_onramp_routes_are_lane_relative_through_the_merge_zone(route_name, lane):
    # Every lane centre on the roadbed is inside the route's bounds and in the right lane,
    # including on the segment where the lane-0 route crosses to lane 1 (400-550 m).
    road = get_road("freeway_onramp")
    route = load_route_file(ROUTES_DIR / f"{route_name}.yaml")
    wrong = []
    for s in np.arange(400.0, 1990.0, 5.0):
        if not road.lanes[lane].start_m <= s < road.lanes[lane].end_m:
            continue
        lat, lon, _ = road.to_geodetic(s, road.lane_center_offset_m(lane, s))
        pos = route.locate(float(lat), float(lon))
        if not pos.in_bounds or pos.lane_index != int(road.lane_rank(lane, s)):
            wrong.append((float(s), round(pos.crosstrack_m, 2), pos.lane_index))
    assert wrong == []


@pytest.mark.parametrize("route_name", ["freeway_onramp_lane0", "freeway_onramp"])
def test_onramp_routes_know_where_the_acceleration_lane_ends(route_name):
    road = get_road("freeway_onramp")
    route = load_route_file(ROUTES_DIR / f"{route_name}.yaml")
    lat, lon, _ = road.to_geodetic(450.0, road.lane_center_offset_m(0, 450.0))
    pos = route.locate(float(lat), float(lon))
    assert pos.lane_index == 0
    assert route.lane_end_m(pos.downtrack_m, 0) == pytest.approx(pos.downtrack_m + 250.0, abs=2.0)
    assert route.lane_end_m(pos.downtrack_m, 1) is None  # the mainline runs on


def test_test_track_allows_the_cars_top_speed():
    # The rear-end matrix runs host speeds up to 35 m/s (the car's max_speed_mps) there.
    from carma.environment.route import load_route_file
    from carma.sim.roads import ROUTES_DIR

    road = ROADS["test_track"]
    assert len(road.lanes) == 3 and road.length_m == pytest.approx(3000.0, abs=0.01)
    assert all(ln.speed_limit_mps >= 35.0 for ln in road.lanes)
    route = load_route_file(ROUTES_DIR / "test_track.yaml")
    assert route.segments[-1].end_downtrack_m == pytest.approx(3000.0, abs=0.1)
    assert min(w.speed_limit_mps for w in route.waypoints) >= 35.0
    assert {w.lane_count for w in route.waypoints} == {3}
