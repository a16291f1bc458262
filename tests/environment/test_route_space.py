"""Route space: downtrack/crosstrack, segments at joints, lanes, speed limits, overrides."""

import math

import numpy as np
import pytest

from carma.environment.route import (
    OverrideError,
    OverrideType,
    RouteError,
    RouteOverride,
    load_route_text,
)
from route_helpers import FRAME, arc_points, document, dump, l_route_points


def make_route(points=((0.0, 0.0), (100.0, 0.0), (200.0, 0.0)), **defaults):
    return load_route_text(dump(document(points, **defaults)))


def geo(east, north):
    lat, lon, _ = FRAME.to_geodetic(east, north, 0.0)
    return float(lat), float(lon)


# ---------------------------------------------------------------- locate
@pytest.mark.parametrize("east,north,downtrack,crosstrack,segment", [
    (50.0, 0.0, 50.0, 0.0, 0),
    (50.0, 1.5, 50.0, 1.5, 0),       # left is positive
    (50.0, -1.5, 50.0, -1.5, 0),
    (100.0, 0.0, 100.0, 0.0, 1),     # a waypoint starts the next segment
    (150.0, 3.0, 150.0, 3.0, 1),
    (-10.0, 0.5, -10.0, 0.5, 0),     # before the start
    (230.0, -0.5, 230.0, -0.5, 1),   # past the end
])
def test_locate_straight_route(east, north, downtrack, crosstrack, segment):
    pos = make_route().locate(*geo(east, north))
    assert pos.downtrack_m == pytest.approx(downtrack, abs=2e-3)
    assert pos.crosstrack_m == pytest.approx(crosstrack, abs=2e-3)
    assert pos.segment_index in ((segment,) if east != 100.0 else (0, 1))


@pytest.mark.parametrize("lateral_m", [-3.0, -1.0, 0.0, 1.0, 3.0])
def test_lateral_wander_does_not_change_downtrack(lateral_m):
    route = make_route(l_route_points())
    lat, lon = route.point_at(60.0, lateral_m)
    pos = route.locate(lat, lon)
    assert pos.downtrack_m == pytest.approx(60.0, abs=1e-6)
    assert pos.crosstrack_m == pytest.approx(lateral_m, abs=1e-6)


@pytest.mark.parametrize("east,north,downtrack,crosstrack,segment", [
    (100.0, 0.0, 100.0, 0.0, 0),                 # the joint
    (101.0, -1.0, 100.0, -math.sqrt(2.0), 0),    # outside the left turn: clamps at the joint
    (98.0, 1.0, 98.0, 1.0, 0),                   # inside, nearer the first segment
    (99.0, 3.0, 103.0, 1.0, 1),                  # inside, nearer the second segment
    (100.5, 20.0, 120.0, -0.5, 1),
])
def test_locate_at_segment_joint(east, north, downtrack, crosstrack, segment):
    pos = make_route(l_route_points()).locate(*geo(east, north))
    assert pos.downtrack_m == pytest.approx(downtrack, abs=1e-3)
    assert pos.crosstrack_m == pytest.approx(crosstrack, abs=1e-3)
    assert pos.segment_index == segment


def test_locate_enu_matches_locate():
    route = make_route(l_route_points())
    a = route.locate(*geo(40.0, 2.0))
    b = route.locate_enu(a.east_m, a.north_m)
    assert a == b


def test_non_finite_position_is_rejected():
    with pytest.raises(RouteError, match="non-finite"):
        make_route().locate(math.nan, -77.15)


@pytest.mark.parametrize("downtrack,crosstrack", [(0.0, 0.0), (45.0, 2.0), (150.0, -1.0)])
def test_point_at_round_trip_through_geodetic(downtrack, crosstrack):
    route = make_route(l_route_points())
    pos = route.locate(*route.point_at(downtrack, crosstrack))
    assert pos.downtrack_m == pytest.approx(downtrack, abs=1e-6)
    assert pos.crosstrack_m == pytest.approx(crosstrack, abs=1e-6)


@pytest.mark.parametrize("downtrack,heading", [(50.0, 90.0), (150.0, 0.0), (-5.0, 90.0), (500.0, 0.0)])
def test_heading_at(downtrack, heading):
    got = make_route(l_route_points()).heading_at(downtrack)
    assert abs((got - heading + 180.0) % 360.0 - 180.0) < 1e-6


def test_curve_downtrack_matches_arc_length():
    # R = 300 m, 20 m chords: the route length is the chord sum (0.02 % short of the arc).
    pts = arc_points(300.0, 90.0, 20.0)
    route = make_route(pts)
    n = len(pts) - 2
    chords = 100.0 + n * 2 * 300.0 * math.sin(math.radians(90.0) / n / 2)
    assert route.length_m == pytest.approx(chords, abs=2e-3)
    assert route.length_m == pytest.approx(100.0 + 300.0 * math.pi / 2, rel=3e-4)


# ---------------------------------------------------------------- segments and lanes
@pytest.mark.parametrize("downtrack,segment", [(-1.0, 0), (0.0, 0), (99.999, 0), (100.0, 1), (199.0, 1), (250.0, 1)])
def test_segment_at_joint_belongs_to_the_segment_it_starts(downtrack, segment):
    assert make_route().segment_at(downtrack).index == segment


def test_properties_hold_from_a_waypoint_to_the_next():
    doc = document()
    doc["waypoints"][1].update({"upper_speed_limit_mph": 30, "lane_count": 3, "required_lane": 2,
                                "disabled_guidance_algorithms": ["PLATOONING"]})
    route = load_route_text(dump(doc))
    assert route.speed_limit_at(99.0) == pytest.approx(50 * 0.44704)
    assert route.speed_limit_at(100.0) == pytest.approx(30 * 0.44704)
    assert route.lane_count_at(50.0) == 2 and route.lane_count_at(150.0) == 3
    assert route.required_lane_at(50.0) is None and route.required_lane_at(150.0) == 2
    assert not route.is_algorithm_disabled_at(50.0, "platooning")
    assert route.is_algorithm_disabled_at(150.0, "platooning")


@pytest.mark.parametrize("crosstrack,lane", [
    (-3.7, 0), (-1.85, 0), (-0.01, 0), (0.0, 1), (1.85, 1), (3.69, 1), (3.71, -1), (-3.71, -1),
])
def test_lane_index_roadbed_centreline(crosstrack, lane):
    # two 3.7 m lanes, waypoints on the roadbed centre: lane 0 is [-3.7, 0), lane 1 [0, 3.7)
    assert make_route().lane_index_at(50.0, crosstrack) == lane


@pytest.mark.parametrize("crosstrack,lane", [
    (-5.5, -1), (-5.3, 0), (-3.6, 0), (-1.8, 1), (0.0, 1), (1.8, 2), (3.6, 2), (5.6, -1),
])
def test_lane_index_reference_lane_centreline(crosstrack, lane):
    # three 3.6 m lanes, waypoints on the centre of lane 1: lane 1 is [-1.8, 1.8)
    route = make_route(lane_count=3, lane_width_m=3.6, reference_lane=1)
    assert route.lane_index_at(50.0, crosstrack) == lane


@pytest.mark.parametrize("reference_lane,lane,centre", [
    (None, 0, -1.85), (None, 1, 1.85), (0, 0, 0.0), (0, 1, 3.7), (1, 0, -3.7),
])
def test_lane_centre_crosstrack(reference_lane, lane, centre):
    extra = {} if reference_lane is None else {"reference_lane": reference_lane}
    seg = make_route(**extra).segment_at(10.0)
    assert seg.lane_center_crosstrack_m(lane) == pytest.approx(centre)
    assert seg.lane_index(centre) == lane


@pytest.mark.parametrize("crosstrack,in_bounds", [(0.0, True), (3.99, True), (4.01, False), (-4.01, False)])
def test_in_bounds(crosstrack, in_bounds):
    route = make_route()
    pos = route.locate(*route.point_at(50.0, crosstrack))
    assert pos.in_bounds is in_bounds


def test_speed_limit_ranges_merge_equal_neighbours():
    doc = document(points=((0.0, 0.0), (100.0, 0.0), (200.0, 0.0), (300.0, 0.0)))
    doc["waypoints"][2]["upper_speed_limit_mph"] = 30
    ranges = load_route_text(dump(doc)).speed_limits()
    assert [(round(r.start_downtrack_m), round(r.end_downtrack_m)) for r in ranges] == [(0, 200), (200, 300)]


# ---------------------------------------------------------------- overrides
def vsl(oid="vsl1", start=50.0, end=150.0, speed=10.0, expires=100.0, **kw):
    return RouteOverride(oid, OverrideType.VARIABLE_SPEED_LIMIT, start, end, expires, speed, **kw)


@pytest.mark.parametrize("downtrack,now,expected", [
    (40.0, 0.0, 50 * 0.44704),    # before the range
    (50.0, 0.0, 10.0),            # start is inclusive
    (149.9, 99.9, 10.0),
    (150.0, 0.0, 50 * 0.44704),   # end is exclusive
    (100.0, 100.0, 50 * 0.44704), # expired at its expiry time
    (100.0, None, 10.0),          # without a time every held override counts
])
def test_variable_speed_limit_in_range_until_expiry(downtrack, now, expected):
    route = make_route()
    route.add_override(vsl())
    assert route.speed_limit_at(downtrack, now) == pytest.approx(expected)


def test_override_never_raises_the_limit():
    route = make_route()
    route.add_override(vsl(speed=40.0))
    assert route.speed_limit_at(100.0, 0.0) == pytest.approx(50 * 0.44704)


def test_lowest_of_overlapping_overrides_wins():
    route = make_route()
    route.add_override(vsl("a", speed=15.0))
    route.add_override(RouteOverride("b", OverrideType.ADVISORY, 90.0, 110.0, 100.0, 8.0, message="curve"))
    assert route.speed_limit_at(100.0, 0.0) == pytest.approx(8.0)
    assert route.speed_limit_at(120.0, 0.0) == pytest.approx(15.0)
    assert [a.message for a in route.advisories_at(100.0, 0.0)] == ["curve"]


def test_same_id_replaces():
    route = make_route()
    route.add_override(vsl(speed=15.0))
    route.add_override(vsl(speed=12.0))
    assert len(route.overrides) == 1
    assert route.speed_limit_at(100.0, 0.0) == pytest.approx(12.0)


def test_expire_drops_only_expired():
    route = make_route()
    route.add_override(vsl("old", expires=10.0))
    route.add_override(vsl("new", expires=20.0, speed=12.0))
    gone = route.expire_overrides(15.0)
    assert [o.override_id for o in gone] == ["old"]
    assert [o.override_id for o in route.overrides] == ["new"]
    assert route.speed_limit_at(100.0) == pytest.approx(12.0)


def test_lane_closure_adds_to_file_closures():
    doc = document()
    doc["waypoints"][0]["closed_lanes"] = [1]
    route = load_route_text(dump(doc))
    route.add_override(RouteOverride("lc", OverrideType.LANE_CLOSURE, 20.0, 60.0, 50.0, closed_lanes=frozenset({0})))
    assert route.closed_lanes_at(10.0, 0.0) == frozenset({1})
    assert route.closed_lanes_at(30.0, 0.0) == frozenset({0, 1})
    assert route.closed_lanes_at(30.0, 50.0) == frozenset({1})
    assert route.closed_lanes_at(150.0, 0.0) == frozenset()


def test_override_for_another_route_is_refused():
    with pytest.raises(RouteError, match="is for route 'other'"):
        make_route().add_override(vsl(route_name="other"))


def test_remove_override():
    route = make_route()
    route.add_override(vsl())
    assert route.remove_override("vsl1") and not route.remove_override("vsl1")
    assert route.speed_limit_at(100.0, 0.0) == pytest.approx(50 * 0.44704)


@pytest.mark.parametrize("kwargs,message", [
    (dict(start=100.0, end=50.0), "must be greater than"),
    (dict(speed=None), "needs speed_limit_mps"),
    (dict(speed=-1.0), "must be positive"),
    (dict(start=math.nan), "not finite"),
    (dict(expires=math.nan), "NaN"),
    (dict(oid=""), "non-empty"),
])
def test_bad_override_is_rejected(kwargs, message):
    with pytest.raises(OverrideError, match=message):
        vsl(**kwargs)


@pytest.mark.parametrize("kind,lanes,message", [
    (OverrideType.LANE_CLOSURE, frozenset(), "at least one closed lane"),
    (OverrideType.LANE_CLOSURE, frozenset({-1}), ">= 0"),
    (7, frozenset(), "unknown type"),
])
def test_bad_lane_closure_is_rejected(kind, lanes, message):
    with pytest.raises(OverrideError, match=message):
        RouteOverride("x", kind, 0.0, 10.0, 5.0, closed_lanes=lanes)


# ---------------------------------------------------------------- accuracy under noise
def test_downtrack_and_lane_accuracy_with_gnss_noise():
    # Drive the centre of lane 0 (crosstrack -1.85 m) of a 2-lane route with a 90-degree
    # R 400 m curve; GNSS noise 0.3 m per axis.  Downtrack error must stay small and lane
    # index right nearly always (the lead's acceptance: < 0.5 m RMS, >= 99 %).
    rng = np.random.default_rng(4)
    route = make_route(arc_points(400.0, 90.0, 20.0))
    true_dt = np.linspace(10.0, route.length_m - 10.0, 2000)
    errors, lanes_ok, hint = [], 0, None
    for s in true_dt:
        e, n = route.point_enu_at(s, -1.85)
        noise = rng.normal(0.0, 0.3, 2)
        pos = route.locate_enu(e + noise[0], n + noise[1], hint_segment=hint)
        hint = pos.segment_index
        errors.append(pos.downtrack_m - s)
        lanes_ok += pos.lane_index == 0
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert rms < 0.35
    assert lanes_ok / len(true_dt) >= 0.99


def _crossing_route():
    from carma.environment.route.files import load_route_text
    from route_helpers import document, dump, waypoint

    doc = document(((0.0, 0.0), (100.0, 0.0), (200.0, 3.7), (300.0, 3.7)), lane_count=3,
                   reference_lane=0, min_crosstrack_m=-1.85, max_crosstrack_m=9.25)
    doc["waypoints"][1]["reference_lane_end"] = 1        # 100 -> 200 m: from lane 0 to lane 1
    for wp in doc["waypoints"][2:]:
        wp.update(reference_lane=1, min_crosstrack_m=-5.55, max_crosstrack_m=5.55)
    doc["waypoints"][2]["ending_lanes"] = [0]             # lane 0 ends at 300 m
    doc["waypoints"][3].update(lane_count=2, reference_lane=0, min_crosstrack_m=-1.85, max_crosstrack_m=5.55)
    doc["waypoints"].append(waypoint(400.0, 3.7, lane_count=2, reference_lane=0, min_crosstrack_m=-1.85,
                                     max_crosstrack_m=5.55))
    return load_route_text(dump(doc))


@pytest.mark.parametrize("east_m", [100.0, 125.0, 150.0, 175.0, 199.0])
@pytest.mark.parametrize("lane, north_m", [(0, 0.0), (1, 3.7), (2, 7.4)])
def test_a_segment_crossing_lanes_keeps_lanes_and_bounds_lane_relative(east_m, lane, north_m):
    from route_helpers import FRAME

    route = _crossing_route()
    lat, lon, _ = FRAME.to_geodetic(east_m, north_m, 0.0)
    pos = route.locate(float(lat), float(lon))
    assert pos.lane_index == lane and pos.in_bounds
    assert route.lane_center_crosstrack_at(pos.downtrack_m, lane) == pytest.approx(pos.crosstrack_m, abs=0.05)


def test_outside_the_roadbed_on_a_crossing_segment_is_out_of_bounds():
    from route_helpers import FRAME

    route = _crossing_route()
    lat, lon, _ = FRAME.to_geodetic(190.0, -2.5, 0.0)  # right of lane 0 near the crossing's end
    pos = route.locate(float(lat), float(lon))
    assert pos.lane_index == -1 and not pos.in_bounds


def test_lane_end_follows_the_lane_through_renumbering():
    route = _crossing_route()
    assert route.lane_end_m(50.0, 0) == pytest.approx(route.segments[2].end_downtrack_m)
    assert route.lane_end_m(50.0, 1) is None and route.lane_end_m(250.0, 2) is None
    assert route.lane_end_m(350.0, 0) is None  # past the drop, lane 0 is the old lane 1
    assert route.lane_end_m(50.0, 5) is None
