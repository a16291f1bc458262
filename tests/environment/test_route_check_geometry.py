"""``carma route check`` flags geometric mistakes, one line each with the waypoint index."""

from __future__ import annotations

import pytest

from carma.cli import main
from carma.environment.route.checks import geometry_problems, position_problem
from carma.environment.route.files import load_route_text
from route_helpers import FRAME, document, dump

STRAIGHT = tuple((100.0 * k, 0.0) for k in range(6))


def _check(tmp_path, capsys, doc) -> list[str]:
    path = tmp_path / "route.yaml"
    path.write_text(dump(doc))
    status = main(["route", "check", str(path)])
    lines = [line for line in capsys.readouterr().out.splitlines() if not line.startswith((" ", "route '"))]
    assert status == (1 if any("geometry" in line for line in lines) else 0)
    return [line.replace(f"{path}: ", "") for line in lines]


def test_a_good_route_has_no_geometry_problem(tmp_path, capsys) -> None:
    assert _check(tmp_path, capsys, document(STRAIGHT)) == ["ok"]


def test_swapped_latitude_and_longitude_is_flagged(tmp_path, capsys) -> None:
    doc = document(STRAIGHT)
    wp = doc["waypoints"][2]
    wp["latitude"], wp["longitude"] = wp["longitude"], wp["latitude"]
    lines = _check(tmp_path, capsys, doc)
    assert len(lines) == 1
    assert lines[0].startswith("waypoint 2: geometry: latitude and longitude look swapped")


def test_a_jump_is_flagged_with_its_length(tmp_path, capsys) -> None:
    points = ((0.0, 0.0), (100.0, 0.0), (200.0, 0.0), (300.0, 0.0), (5300.0, 0.0), (5400.0, 0.0))
    lines = _check(tmp_path, capsys, document(points))
    assert lines == ["waypoint 3: geometry: jumps 5000 m to waypoint 4 (50 x the median spacing 100 m)"]


def test_a_reversal_is_flagged(tmp_path, capsys) -> None:
    points = ((0.0, 0.0), (100.0, 0.0), (200.0, 0.0), (120.0, 0.5), (20.0, 1.0))
    lines = _check(tmp_path, capsys, document(points))
    assert len(lines) == 1 and lines[0].startswith("waypoint 2: geometry: reverses: turns 180 deg")


def test_a_kink_sharper_than_the_speed_limit_allows_is_flagged(tmp_path, capsys) -> None:
    points = ((0.0, 0.0), (100.0, 0.0), (200.0, 0.0), (250.0, 100.0), (300.0, 200.0))
    lines = _check(tmp_path, capsys, document(points))  # 50 mph
    assert len(lines) == 1
    assert lines[0].startswith("waypoint 2: geometry: kink: turns 63.4 deg, the tightest arc through it has radius")
    assert "22.4 m/s needs at least 167 m" in lines[0]
    slow = document(points, upper_speed_limit_mph=15)  # the same corner is fine at 15 mph
    assert _check(tmp_path, capsys, slow) == ["ok"]


def test_a_length_far_from_the_description_is_flagged(tmp_path, capsys) -> None:
    doc = document(STRAIGHT)
    doc["description"] = "Test road, 5 km, two lanes"
    lines = _check(tmp_path, capsys, doc)
    assert lines == ["geometry: length 500 m is 4500 m (90 %) from the 5000 m the description states"]
    doc["description"] = "Test road, 0.5 km, curve R 40 m"
    assert _check(tmp_path, capsys, doc) == ["ok"]


def test_position_problem_names_what_is_off_the_route() -> None:
    route = load_route_text(dump(document(STRAIGHT)))
    lat, lon, _ = FRAME.to_geodetic(250.0, 1.0, 0.0)
    assert position_problem(route, float(lat), float(lon)) is None
    lat, lon, _ = FRAME.to_geodetic(250.0, 9.0, 0.0)
    assert "outside its bounds [-4.00, 4.00] m" in position_problem(route, float(lat), float(lon), "veh1 start")
    lat, lon, _ = FRAME.to_geodetic(-50.0, 0.0, 0.0)
    assert "outside 0..500.0 m" in position_problem(route, float(lat), float(lon))


@pytest.mark.parametrize("name", ["freeway_onramp_lane0", "example_curved_freeway", "arterial_signal"])
def test_shipped_routes_have_no_geometry_problem(name) -> None:
    from carma.environment.route import load_route_file
    from carma.sim.roads import ROUTES_DIR

    assert geometry_problems(load_route_file(ROUTES_DIR / f"{name}.yaml")) == []
