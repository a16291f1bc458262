"""Route files: every rejection names file, waypoint and reason; good files load in SI."""

from pathlib import Path

import pytest

from carma.environment.route import (
    RouteError,
    RouteFileError,
    load_route_directory,
    load_route_file,
    load_route_text,
)
from route_helpers import document, dump, flat_document

SHIPPED = Path(__file__).resolve().parents[2] / "src" / "carma" / "data" / "routes"


def rejected(doc_or_text, source="r.yaml") -> RouteFileError:
    text = doc_or_text if isinstance(doc_or_text, str) else dump(doc_or_text)
    with pytest.raises(RouteFileError) as info:
        load_route_text(text, source)
    return info.value


def with_waypoint(index, **changes):
    doc = flat_document()
    for key, value in changes.items():
        if value is _DELETE:
            del doc["waypoints"][index][key]
        else:
            doc["waypoints"][index][key] = value
    return doc


_DELETE = object()


# ---------------------------------------------------------------- good files
def test_good_file_loads_with_si_units():
    route = load_route_text(dump(document()), "r.yaml")
    assert route.name == "test_route"
    assert len(route.waypoints) == 3
    assert len(route.segments) == 2
    assert route.length_m == pytest.approx(200.0, abs=1e-3)
    assert route.segments[0].speed_limit_mps == pytest.approx(50 * 0.44704)
    assert route.segments[0].lane_width_m == 3.7


@pytest.mark.parametrize("key,value,mps", [
    ("upper_speed_limit_mph", 65, 65 * 0.44704),
    ("upper_speed_limit_mps", 25.5, 25.5),
    ("upper_speed_limit_kph", 90, 25.0),
    ("upper_speed_limit", "65 mph", 65 * 0.44704),
    ("upper_speed_limit", "25 m/s", 25.0),
    ("upper_speed_limit", "90 km/h", 25.0),
    ("upper_speed_limit", "90kph", 25.0),
])
def test_speed_units(key, value, mps):
    doc = flat_document()
    for wp in doc["waypoints"]:
        del wp["upper_speed_limit_mph"]
        wp[key] = value
    route = load_route_text(dump(doc))
    assert route.segments[0].speed_limit_mps == pytest.approx(mps)


def test_waypoint_speed_replaces_default_in_other_spelling():
    doc = document()
    doc["waypoints"][1]["upper_speed_limit"] = "30 km/h"
    route = load_route_text(dump(doc))
    assert route.segments[1].speed_limit_mps == pytest.approx(30 / 3.6)
    assert route.segments[0].speed_limit_mps == pytest.approx(50 * 0.44704)


def test_optional_properties_load():
    doc = document()
    doc["waypoints"][0].update({
        "required_lane": 1, "reference_lane": 0, "closed_lanes": [1],
        "disabled_guidance_algorithms": ["platooning", "SPEEDHARM"],
        "features": ["bridge", "curve warning"], "nearest_mile_marker": 12.5,
        "name": "start", "lower_speed_limit": "20 mph", "road_type": "Arterial",
        "altitude": 81.0,
    })
    del doc["defaults"]["altitude_m"]
    for wp in doc["waypoints"][1:]:
        wp["altitude_m"] = 80.0
    route = load_route_text(dump(doc))
    wp = route.waypoints[0]
    assert wp.required_lane == 1 and wp.reference_lane == 0
    assert wp.closed_lanes == frozenset({1})
    assert wp.disabled_algorithms == frozenset({"PLATOONING", "SPEEDHARM"})
    assert wp.features == ("bridge", "curve warning")
    assert wp.minimum_speed_mps == pytest.approx(20 * 0.44704)
    assert wp.road_type == "arterial"
    assert wp.altitude_m == 81.0
    assert wp.label == "start"


# ---------------------------------------------------------------- rejections
@pytest.mark.parametrize("key", [
    "latitude", "longitude", "altitude_m", "upper_speed_limit_mph", "lane_count",
    "lane_width_m", "min_crosstrack_m", "max_crosstrack_m", "road_type",
])
def test_missing_field_is_rejected_with_waypoint_and_key(key):
    err = rejected(with_waypoint(1, **{key: _DELETE}))
    assert err.waypoint_index == 1
    assert err.reason == "missing"
    name = "upper_speed_limit" if key.startswith("upper_speed_limit") else key
    assert str(err) == f"r.yaml: waypoint 1: {name}: missing"


@pytest.mark.parametrize("key,value,reason", [
    ("upper_speed_limit_mph", "fast", "'fast' is not a number"),
    ("upper_speed_limit_mph", True, "is a boolean"),
    ("upper_speed_limit", "fast mph", "'fast' is not a number"),
    ("upper_speed_limit", [65], "is not a speed"),
    ("upper_speed_limit_mph", float("nan"), "is not a finite number"),
    ("upper_speed_limit", "inf mph", "is not a finite number"),
])
def test_non_numeric_speed_is_rejected(key, value, reason):
    doc = with_waypoint(2, upper_speed_limit_mph=_DELETE)
    doc["waypoints"][2][key] = value
    err = rejected(doc)
    assert err.waypoint_index == 2
    assert reason in err.reason


@pytest.mark.parametrize("key,value,reason", [
    ("upper_speed_limit", 65, "no unit stated"),
    ("upper_speed_limit", "65", "no unit stated"),
    ("lower_speed_limit", 10, "no unit stated"),
    ("upper_speed_limit", "65 knots", "unit 'knots' is not one of"),
    ("upper_speed_limit_knots", 65, "unit 'knots' is not one of"),
])
def test_speed_without_a_stated_unit_is_rejected(key, value, reason):
    doc = with_waypoint(0, upper_speed_limit_mph=_DELETE)
    doc["waypoints"][0][key] = value
    if key == "lower_speed_limit":
        doc["waypoints"][0]["upper_speed_limit_mph"] = 50
    problems = rejected(doc).problems
    assert any(p.waypoint_index == 0 and reason in p.reason for p in problems), problems


@pytest.mark.parametrize("count", [0, 1])
def test_fewer_than_two_waypoints_is_rejected(count):
    doc = flat_document()
    doc["waypoints"] = doc["waypoints"][:count]
    err = rejected(doc)
    assert f"at least 2 waypoints, got {count}" in err.reason
    assert err.waypoint_index is None


@pytest.mark.parametrize("changes,key,reason", [
    (dict(latitude=91.0), "latitude", "outside -90..90"),
    (dict(longitude="west"), "longitude", "is not a number"),
    (dict(lane_count=2.5), "lane_count", "not a whole number"),
    (dict(lane_count=0), "lane_count", "outside 1..16"),
    (dict(lane_width_m=-3.7), "lane_width_m", "outside 1..10 m"),
    (dict(required_lane=2), "required_lane", "lane 2 is not a lane of this road"),
    (dict(reference_lane=-1), "reference_lane", "lane -1 is not a lane"),
    (dict(closed_lanes=[5]), "closed_lanes", "lane 5 is not a lane"),
    (dict(closed_lanes=1), "closed_lanes", "is not a list"),
    (dict(road_type="motorway"), "road_type", "'motorway' is not one of"),
    (dict(min_crosstrack_m=5.0), "min_crosstrack_m", "is not below max_crosstrack_m"),
    (dict(disabled_guidance_algorithms=["no such thing"]), "disabled_guidance_algorithms", "not an algorithm name"),
    (dict(disabled_guidance_algorithms="PLATOONING"), "disabled_guidance_algorithms", "not a list"),
    (dict(features=[1, 2]), "features", "not text"),
    (dict(upper_speed_limit_mph=500), "upper_speed_limit", "wrong unit?"),
    (dict(upper_speed_limit_mph=-5), "upper_speed_limit", "outside"),
    (dict(lower_speed_limit_mph=60), "lower_speed_limit", "above the upper limit"),
    (dict(lower_speed_limit="-5 mph"), "lower_speed_limit", "negative"),
    (dict(colour="red"), "colour", "unknown key"),
    (dict(altitude=3.0), "altitude_m", "given more than once"),
    (dict(upper_speed_limit_mps=20), "upper_speed_limit", "given more than once"),
])
def test_bad_value_is_rejected(changes, key, reason):
    problems = rejected(with_waypoint(1, **changes)).problems
    match = [p for p in problems if p.waypoint_index == 1 and p.key == key and reason in p.reason]
    assert match, [str(p) for p in problems]


def test_waypoints_too_close_are_rejected():
    err = rejected(flat_document(points=((0.0, 0.0), (100.0, 0.0), (100.2, 0.0))))
    assert err.waypoint_index == 2
    assert "0.20 m from waypoint 1" in err.reason


@pytest.mark.parametrize("doc,reason", [
    ({"waypoints": []}, "missing route name"),
    ({"name": "bad name!", "waypoints": []}, "route name 'bad name!'"),
    ({"name": "x"}, "missing waypoints"),
    ({"name": "x", "waypoints": {"a": 1}}, "waypoints must be a list"),
    ({"name": "x", "waypoints": [], "extra": 1}, "unknown key 'extra'"),
    ({"name": "x", "waypoints": [], "defaults": {"colour": 1}}, "defaults: colour: unknown key"),
    ([1, 2, 3], "must be a mapping"),
])
def test_bad_document_is_rejected(doc, reason):
    problems = rejected(doc).problems
    assert any(reason in p.reason for p in problems), [str(p) for p in problems]


def test_waypoint_that_is_not_a_mapping_is_rejected():
    doc = flat_document()
    doc["waypoints"][1] = [1, 2]
    err = rejected(doc)
    assert err.waypoint_index == 1 and "must be a mapping" in err.reason


def test_non_text_key_is_rejected():
    doc = flat_document()
    doc["waypoints"][1][7] = "x"
    err = rejected(doc)
    assert (err.waypoint_index, err.key) == (1, "7") and "unknown key" in err.reason


def test_yaml_syntax_error_names_line():
    err = rejected("name: x\nwaypoints: [\n  - {a: 1\n", "broken.yaml")
    assert err.file == "broken.yaml"
    assert "line" in err.reason and "YAML syntax error" in err.reason


def test_all_problems_of_a_file_are_collected():
    doc = with_waypoint(0, lane_count=_DELETE)
    doc["waypoints"][2]["road_type"] = "motorway"
    problems = rejected(doc).problems
    assert [(p.waypoint_index, p.key) for p in problems] == [(0, "lane_count"), (2, "road_type")]


def test_unreadable_file_is_a_route_file_error(tmp_path):
    with pytest.raises(RouteFileError, match="cannot read"):
        load_route_file(tmp_path / "missing.yaml")


# ---------------------------------------------------------------- directories
def write(path: Path, doc) -> Path:
    path.write_text(dump(doc) if not isinstance(doc, str) else doc, encoding="utf-8")
    return path


def test_directory_keeps_good_routes_and_reports_bad_ones(tmp_path):
    write(tmp_path / "a.yaml", document(name="alpha"))
    bad = document(name="broken")
    bad["waypoints"][1]["upper_speed_limit"] = 40
    write(tmp_path / "b.yaml", bad)
    write(tmp_path / "c.yml", document(name="gamma"))
    write(tmp_path / "notes.txt", "not a route")
    routes, errors = load_route_directory(tmp_path)
    assert sorted(routes) == ["alpha", "gamma"]
    assert len(errors) == 1
    assert errors[0].file.endswith("b.yaml") and errors[0].waypoint_index == 1
    assert "no unit stated" in errors[0].reason


def test_duplicate_route_name_is_rejected_and_first_kept(tmp_path):
    write(tmp_path / "a.yaml", document(name="same"))
    write(tmp_path / "b.yaml", document(name="same"))
    routes, errors = load_route_directory(tmp_path)
    assert list(routes) == ["same"]
    assert routes["same"].source.endswith("a.yaml")
    assert len(errors) == 1 and errors[0].file.endswith("b.yaml")
    assert "duplicate route name 'same'" in errors[0].reason and "a.yaml" in errors[0].reason


def test_missing_directory_raises(tmp_path):
    with pytest.raises(RouteError, match="does not exist"):
        load_route_directory(tmp_path / "nope")


def test_shipped_example_routes_load():
    routes, errors = load_route_directory(SHIPPED)
    examples = {n for n in routes if n.startswith("example_")}
    assert {"example_curved_freeway", "example_reference_lane"} <= examples
    assert not [e for e in errors if "example_" in e.file]


def test_reference_lane_end_needs_a_reference_lane_and_lanes_are_checked():
    from carma.environment.route.errors import RouteFileError
    from carma.environment.route.files import load_route_text
    from route_helpers import document, dump

    doc = document()
    doc["waypoints"][0]["reference_lane_end"] = 1
    doc["waypoints"][1]["ending_lanes"] = [5]
    with pytest.raises(RouteFileError) as info:
        load_route_text(dump(doc), "r.yaml")
    text = "\n".join(str(p) for p in info.value.problems)
    assert "waypoint 0: reference_lane_end: needs reference_lane" in text
    assert "waypoint 1: ending_lanes: lane 5 is not a lane of this road" in text
