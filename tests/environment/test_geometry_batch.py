"""Batch geometry (whole paths in one numpy pass) equals the per-point functions bit for bit.

``ecef_to_geodetic_batch``, ``Polyline.project_many`` / ``points_at`` and
``Route.locate_enu_many`` / ``locate_ecef_many`` replaced per-point loops in the mobility
router and the roadway; reports must not change, so each element must be exactly what the
scalar call gives -- including the ~1 in 2000 points where libm's ``pow(r, 2)`` (the scalar
path) and ``r * r`` (numpy's array square) differ in the last bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from carma.environment.geometry import (
    GeometryError,
    GeoPoint,
    LocalFrame,
    Polyline,
    ecef_to_geodetic,
    ecef_to_geodetic_batch,
)
from carma.environment.route import RouteError, load_route_file

ROUTES = Path(__file__).resolve().parents[2] / "src" / "carma" / "data" / "routes"


def test_ecef_to_geodetic_batch_is_the_scalar_path_element_by_element() -> None:
    frame = LocalFrame(GeoPoint(38.9558, -77.1497, 85.0))
    rng = np.random.default_rng(4)
    e, n, u = rng.uniform(-20000, 20000, 40000), rng.uniform(-20000, 20000, 40000), rng.uniform(-50, 300, 40000)
    x, y, z = frame.enu_to_ecef(e, n, u)
    lat, lon, alt = ecef_to_geodetic_batch(x, y, z)
    scalar = np.array([ecef_to_geodetic(a, b, c) for a, b, c in zip(x.tolist(), y.tolist(), z.tolist())])
    assert np.array_equal(lat, scalar[:, 0]) and np.array_equal(lon, scalar[:, 1])
    assert np.array_equal(alt, scalar[:, 2])
    # ... where the array form (numpy's r * r) would not be: the reason the batch form exists
    array_lat, _, array_alt = ecef_to_geodetic(x, y, z)
    assert not (np.array_equal(array_lat, lat) and np.array_equal(array_alt, alt))


def _zigzag(rng: np.random.Generator, segments: int) -> Polyline:
    steps = rng.uniform(5.0, 40.0, segments)
    heading = np.cumsum(rng.normal(0.0, 0.6, segments))
    pts = np.column_stack([np.cumsum(steps * np.cos(heading)), np.cumsum(steps * np.sin(heading))])
    return Polyline(np.vstack([[0.0, 0.0], pts]))


@pytest.mark.parametrize("segments", [1, 5, 24, 25, 80])
def test_project_many_equals_project(segments: int) -> None:
    rng = np.random.default_rng(segments)
    line = _zigzag(rng, segments)
    along = rng.uniform(-30.0, line.length_m + 30.0, 1500)
    east, north = line.points_at(along, rng.normal(0.0, 12.0, along.size))
    east[:50], north[:50] = line.points[rng.integers(0, segments + 1, 50)].T  # on the joints
    for hint in [None, 0, segments // 2, segments - 1]:
        got = line.project_many(east, north, hint_segment=hint, window=3)
        for i, (a, b) in enumerate(zip(east.tolist(), north.tolist())):
            p = line.project(a, b, hint_segment=hint, window=3)
            assert (got[0][i], got[1][i], int(got[2][i]), got[3][i]) == (
                p.distance_along_m, p.offset_m, p.segment_index, p.segment_fraction), (hint, i)


def test_points_at_equals_point_at() -> None:
    rng = np.random.default_rng(9)
    line = _zigzag(rng, 30)
    along = np.concatenate([rng.uniform(-50.0, line.length_m + 50.0, 2000), line.cumulative_m])
    offset = rng.normal(0.0, 5.0, along.size)
    east, north = line.points_at(along, offset)
    for i, (d, c) in enumerate(zip(along.tolist(), offset.tolist())):
        assert (east[i], north[i]) == line.point_at(d, c)


def test_project_many_rejects_bad_input() -> None:
    line = Polyline([[0.0, 0.0], [10.0, 0.0], [20.0, 5.0]])
    with pytest.raises(GeometryError, match="index 1"):
        line.project_many(np.array([1.0, np.nan]), np.array([0.0, 0.0]))
    with pytest.raises(GeometryError, match="differ in size"):
        line.project_many(np.array([1.0, 2.0]), np.array([0.0]))
    with pytest.raises(GeometryError, match="hint_segment"):
        line.project_many(np.array([1.0]), np.array([0.0]), hint_segment=2)


@pytest.mark.parametrize("route_file", sorted(p.name for p in ROUTES.glob("*.yaml")))
def test_route_locate_many_equals_locate(route_file: str) -> None:
    route = load_route_file(ROUTES / route_file)
    rng = np.random.default_rng(3)
    along = rng.uniform(-40.0, route.length_m + 40.0, 600)
    east, north = route.polyline.points_at(along, rng.normal(0.0, 6.0, along.size))
    many = route.locate_enu_many(east, north)
    ecef = np.column_stack(route.frame.enu_to_ecef(east, north, rng.normal(0.0, 2.0, east.size)))
    from_ecef = route.locate_ecef_many(ecef)
    for i in range(east.size):
        assert many.position(i) == route.locate_enu(float(east[i]), float(north[i]))
        geo = ecef_to_geodetic(*ecef[i].tolist())
        expected = route.locate(geo[0], geo[1])
        assert (from_ecef.downtrack_m[i], from_ecef.crosstrack_m[i]) == (expected.downtrack_m, expected.crosstrack_m)
    with pytest.raises(RouteError, match="non-finite"):
        route.locate_ecef_many(np.array([[np.nan, 0.0, 0.0]]))
