"""Property tests of the polyline projection (hypothesis)."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from carma.environment.geometry import Polyline

coords = st.floats(min_value=-500.0, max_value=500.0, allow_nan=False)


@st.composite
def polylines(draw):
    n = draw(st.integers(min_value=2, max_value=8))
    pts = [(0.0, 0.0)]
    heading = draw(st.floats(min_value=-math.pi, max_value=math.pi))
    for _ in range(n - 1):
        heading += draw(st.floats(min_value=-1.2, max_value=1.2))
        length = draw(st.floats(min_value=1.0, max_value=200.0))
        x, y = pts[-1]
        pts.append((x + length * math.cos(heading), y + length * math.sin(heading)))
    return pts


def clamped_distances(pts, p):
    a = np.asarray(pts[:-1])
    d = np.diff(np.asarray(pts), axis=0)
    t = np.clip(((p[0] - a[:, 0]) * d[:, 0] + (p[1] - a[:, 1]) * d[:, 1]) / np.sum(d * d, axis=1), 0, 1)
    return np.hypot(p[0] - a[:, 0] - t * d[:, 0], p[1] - a[:, 1] - t * d[:, 1])


@settings(max_examples=300, deadline=None)
@given(polylines(), coords, coords)
def test_offset_is_the_distance_to_the_nearest_segment(pts, x, y):
    pl = Polyline(pts)
    q = pl.project(x, y)
    nearest = float(np.min(clamped_distances(pts, (x, y))))
    # Extended end segments measure to their line, which can only be nearer.
    assert abs(q.offset_m) <= nearest + 1e-6
    if 0.0 <= q.segment_fraction <= 1.0:
        assert abs(abs(q.offset_m) - nearest) < 1e-6


@settings(max_examples=300, deadline=None)
@given(polylines(), coords, coords)
def test_projection_reconstructs_the_point_or_its_joint(pts, x, y):
    pl = Polyline(pts)
    q = pl.project(x, y)
    i = q.segment_index
    ux, uy = pl.segment_unit(i)
    start = pl.points[i]
    s = q.distance_along_m - pl.cumulative_m[i]
    foot = (start[0] + s * ux, start[1] + s * uy)
    # the point lies at |offset| from the foot of the projection, on the stated side
    assert math.isclose(math.hypot(x - foot[0], y - foot[1]), abs(q.offset_m), abs_tol=1e-6)
    side = ux * (y - foot[1]) - uy * (x - foot[0])
    assert side * q.offset_m >= -1e-6


@settings(max_examples=200, deadline=None)
@given(polylines(), st.floats(min_value=0.0, max_value=1.0))
def test_points_on_the_polyline_project_to_themselves(pts, fraction):
    pl = Polyline(pts)
    s = fraction * pl.length_m
    x, y = pl.point_at(s)
    q = pl.project(x, y)
    assert abs(q.offset_m) < 1e-6
    assert math.isclose(q.distance_along_m, s, abs_tol=1e-6) or _same_point(pl, q.distance_along_m, s)


def _same_point(pl, s1, s2):
    """Where the polyline passes through the same place twice, either distance is right."""
    a, b = pl.point_at(s1), pl.point_at(s2)
    return math.hypot(a[0] - b[0], a[1] - b[1]) < 1e-6


@settings(max_examples=300, deadline=None)
@given(polylines(), coords, coords, st.integers(min_value=0, max_value=7),
       st.integers(min_value=1, max_value=8))
def test_scalar_and_array_searches_agree_to_the_last_bit(pts, x, y, lo, width):
    """The small-window search on floats and the array search return the same segment and
    the same numbers, so the window size never changes a projection."""
    line = Polyline(pts)
    n = line.segment_count
    lo = min(lo, n - 1)
    hi = min(n, lo + width)
    assert line._nearest_scalar(x, y, lo, hi) == line._nearest_array(x, y, lo, hi)


def test_a_long_polyline_gives_the_same_projection_with_and_without_a_hint():
    # 60 segments: the unhinted search runs on arrays, the hinted one on floats
    rng = np.random.default_rng(4)
    heading = np.cumsum(rng.normal(scale=0.05, size=61))
    pts = np.column_stack([np.cumsum(20.0 * np.cos(heading)), np.cumsum(20.0 * np.sin(heading))])
    line = Polyline(pts)
    for _ in range(300):
        k = int(rng.integers(0, 60))
        e, n = pts[k] + rng.normal(scale=3.0, size=2)
        full = line.project(float(e), float(n))
        hinted = line.project(float(e), float(n), hint_segment=min(59, max(0, k + int(rng.integers(-3, 4)))))
        assert hinted == full
