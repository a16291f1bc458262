"""Projection onto a polyline: segments, joints, ends, hints and bad input."""

import math

import numpy as np
import pytest

from carma.environment.geometry import GeometryError, Polyline, project_onto_polyline

# East 10 m, then a 90-degree left turn north 10 m.
L_SHAPE = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]


@pytest.mark.parametrize("point,along,offset,segment", [
    ((5.0, 0.0), 5.0, 0.0, 0),          # on the line
    ((5.0, 2.0), 5.0, 2.0, 0),          # left is positive
    ((5.0, -2.0), 5.0, -2.0, 0),        # right is negative
    ((10.0, 5.0), 15.0, 0.0, 1),        # second segment
    ((8.0, 5.0), 15.0, 2.0, 1),         # left of the second segment
    ((0.0, 0.0), 0.0, 0.0, 0),          # first waypoint
    ((10.0, 10.0), 20.0, 0.0, 1),       # last waypoint
])
def test_projection_on_segments(point, along, offset, segment):
    proj = Polyline(L_SHAPE).project(*point)
    assert proj.distance_along_m == pytest.approx(along, abs=1e-12)
    assert proj.offset_m == pytest.approx(offset, abs=1e-12)
    assert proj.segment_index == segment


def test_joint_itself_has_the_cumulative_distance():
    proj = Polyline(L_SHAPE).project(10.0, 0.0)
    assert proj.distance_along_m == pytest.approx(10.0)
    assert proj.offset_m == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("point,offset", [
    ((11.0, -1.0), -math.sqrt(2.0)),   # beyond both segments: the joint is nearest
    ((13.0, -4.0), -5.0),
    ((10.5, -0.5), -math.sqrt(0.5)),
])
def test_outside_of_bend_clamps_to_joint(point, offset):
    proj = Polyline(L_SHAPE).project(*point)
    assert proj.distance_along_m == pytest.approx(10.0)
    assert proj.offset_m == pytest.approx(offset)


@pytest.mark.parametrize("point,along,segment", [
    ((8.0, 1.0), 8.0, 0),      # nearer the first segment (1 m) than the second (2 m)
    ((9.0, 2.0), 12.0, 1),     # nearer the second segment (1 m) than the first (2 m)
])
def test_inside_of_bend_takes_the_nearer_segment(point, along, segment):
    proj = Polyline(L_SHAPE).project(*point)
    assert proj.segment_index == segment
    assert proj.distance_along_m == pytest.approx(along)
    assert proj.offset_m > 0


def _bend(turn_deg):
    turn = math.radians(turn_deg)
    return [(0.0, 0.0), (100.0, 0.0), (100.0 + 100.0 * math.cos(turn), 100.0 * math.sin(turn))], turn


def _offset_path(points, offset):
    """The polyline parallel to ``points`` at ``offset`` (left positive), mitred joints."""
    p = np.asarray(points, dtype=float)
    d = np.diff(p, axis=0)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    nrm = np.column_stack([-u[:, 1], u[:, 0]])
    out = [p[0] + offset * nrm[0]]
    for k in range(1, len(p) - 1):
        m = nrm[k - 1] + nrm[k]
        out.append(p[k] + offset * m / (1.0 + float(nrm[k - 1] @ nrm[k])))
    out.append(p[-1] + offset * nrm[-1])
    return Polyline(out)


def _walk(offset, turn_deg=5.0):
    pts, turn = _bend(turn_deg)
    pl, path = Polyline(pts), _offset_path(pts, offset)
    samples = [pl.project(*path.point_at(s)) for s in np.linspace(80.0, path.length_m - 80.0, 4001)]
    return np.array([q.distance_along_m for q in samples]), np.array([q.offset_m for q in samples]), turn


def test_inside_of_bend_jump_is_bounded_by_offset_and_turn():
    # Driving 3.7 m inside a 5-degree bend: downtrack never goes backwards and jumps once,
    # by at most 2 * 3.7 * tan(2.5 deg) = 0.32 m, where the bisector is crossed.
    alongs, offsets, turn = _walk(3.7)
    steps = np.diff(alongs)
    bound = 2 * 3.7 * math.tan(turn / 2)
    assert np.all(steps > 0)
    assert np.max(steps) == pytest.approx(bound, abs=0.02)
    assert np.sum(steps > 0.05) == 1
    assert np.max(np.abs(offsets - 3.7)) < 1e-6


def test_outside_of_bend_downtrack_is_continuous():
    # Driving 3.7 m outside the bend: downtrack pauses at the joint while the mitre
    # corner is rounded, offset grows to the corner's distance from the joint.
    alongs, offsets, turn = _walk(-3.7)
    assert np.all(np.diff(alongs) >= -1e-9)
    assert np.max(np.diff(alongs)) < 0.02
    assert np.max(np.abs(np.diff(offsets))) < 1e-3
    assert np.min(offsets) == pytest.approx(-3.7 / math.cos(turn / 2), abs=1e-6)


@pytest.mark.parametrize("point,along,offset", [
    ((-5.0, 1.0), -5.0, 1.0),        # before the start: negative, first segment extended
    ((10.0, 15.0), 25.0, 0.0),       # past the end: last segment extended
    ((11.0, 13.0), 23.0, -1.0),
])
def test_ends_are_extended(point, along, offset):
    proj = Polyline(L_SHAPE).project(*point)
    assert proj.distance_along_m == pytest.approx(along)
    assert proj.offset_m == pytest.approx(offset)


def test_hint_keeps_a_self_crossing_route_on_its_branch():
    # Out 100 m east, loop back west 2 m to the north of the outbound line.
    pts = [(0.0, 0.0), (100.0, 0.0), (100.0, 2.0), (0.0, 2.0)]
    pl = Polyline(pts)
    near_return = pl.project(50.0, 1.2, hint_segment=2, window=0)
    assert near_return.segment_index == 2
    assert near_return.distance_along_m == pytest.approx(102.0 + 50.0)
    assert pl.project(50.0, 1.2).segment_index == 2  # nearest overall too
    assert pl.project(50.0, 0.8, hint_segment=2, window=1).segment_index == 2


def test_hint_at_window_edge_falls_back_to_global_search():
    pts = [(float(10 * i), 0.0) for i in range(50)]
    pl = Polyline(pts)
    proj = pl.project(400.0, 1.0, hint_segment=2, window=2)
    assert proj.segment_index in (39, 40)
    assert proj.distance_along_m == pytest.approx(400.0)


@pytest.mark.parametrize("s,offset", [(0.0, 0.0), (5.0, 1.5), (15.0, -2.0), (-3.0, 0.5), (24.0, 1.0)])
def test_point_at_inverts_project(s, offset):
    pl = Polyline(L_SHAPE)
    x, y = pl.point_at(s, offset)
    proj = pl.project(x, y)
    assert proj.distance_along_m == pytest.approx(s)
    assert proj.offset_m == pytest.approx(offset)


@pytest.mark.parametrize("s,yaw", [(5.0, 0.0), (10.0, math.pi / 2), (15.0, math.pi / 2), (-1.0, 0.0)])
def test_yaw_at(s, yaw):
    assert Polyline(L_SHAPE).yaw_at(s) == pytest.approx(yaw)


def test_function_form():
    assert project_onto_polyline(L_SHAPE, (5.0, 2.0)) == pytest.approx((5.0, 2.0, 0))


@pytest.mark.parametrize("points,message", [
    ([(0.0, 0.0)], "at least 2 points"),
    ([], "shape"),
    ([(0.0, 0.0), (0.0, 0.0)], "segment 0"),
    ([(0.0, 0.0), (1.0, 0.0), (1.0, 0.001)], "segment 1"),
    ([(0.0, 0.0), (math.nan, 1.0)], "not finite"),
    ([(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)], "shape"),
])
def test_bad_polylines_are_rejected(points, message):
    with pytest.raises(GeometryError, match=message):
        Polyline(points)


def test_non_finite_query_is_rejected():
    with pytest.raises(GeometryError, match="non-finite"):
        Polyline(L_SHAPE).project(math.inf, 0.0)


def test_bad_hint_is_rejected():
    with pytest.raises(GeometryError, match="hint_segment"):
        Polyline(L_SHAPE).project(1.0, 0.0, hint_segment=5)
