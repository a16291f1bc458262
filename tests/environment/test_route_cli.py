"""``carma route check|list|locate``."""

import pytest

from carma.cli import main
from route_helpers import document, dump


@pytest.fixture
def files(tmp_path):
    good = tmp_path / "good.yaml"
    doc = document(name="good")
    doc["waypoints"][1]["upper_speed_limit_mph"] = 30
    good.write_text(dump(doc))
    bad = tmp_path / "bad.yaml"
    broken = document(name="bad")
    broken["waypoints"][1]["upper_speed_limit"] = 45
    broken["waypoints"][2]["lane_count"] = "two"
    bad.write_text(dump(broken))
    return good, bad


def test_check_good_file_prints_summary(files, capsys):
    good, _bad = files
    assert main(["route", "check", str(good)]) == 0
    out = capsys.readouterr().out
    assert f"{good}: ok" in out
    assert "route 'good': 200.00 m, 2 segments, 3 waypoints" in out
    assert "0.00 -    100.00 m:  22.35 m/s (50.0 mph)" in out
    assert "100.00 -    200.00 m:  13.41 m/s (30.0 mph)" in out
    assert "lanes: 2 x 3.70 m" in out


def test_check_bad_file_prints_every_problem(files, capsys):
    _good, bad = files
    assert main(["route", "check", str(bad)]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith(f"{bad}: waypoint 1: upper_speed_limit: no unit stated for 45")
    assert lines[1] == f"{bad}: waypoint 2: lane_count: 'two' is not a whole number"
    assert len(lines) == 2


def test_check_directory_reports_duplicates(tmp_path, capsys):
    (tmp_path / "a.yaml").write_text(dump(document(name="same")))
    (tmp_path / "b.yaml").write_text(dump(document(name="same")))
    assert main(["route", "check", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "b.yaml: duplicate route name 'same'" in out
    assert "a.yaml: ok" in out


def test_list(files, capsys):
    good, _bad = files
    assert main(["route", "list", str(good.parent)]) == 1   # one file rejected
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("good\t200.0 m\tgood.yaml")
    assert "rejected:" in out


def test_locate(files, capsys):
    good, _bad = files
    from carma.environment.route import load_route_file
    lat, lon = load_route_file(good).point_at(150.0, 1.0)
    assert main(["route", "locate", str(good), str(lat), str(lon)]) == 0
    out = capsys.readouterr().out
    assert "downtrack_m 150.000" in out and "crosstrack_m 1.000" in out and "lane_index 1" in out


def test_missing_file_is_one_line_error(tmp_path, capsys):
    assert main(["route", "check", str(tmp_path / "none.yaml")]) == 1
    assert "cannot read" in capsys.readouterr().out
