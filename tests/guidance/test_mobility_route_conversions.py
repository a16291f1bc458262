"""Whole-path route conversions for the mobility router equal the point-by-point ones, bit for bit.

The router converts every received MobilityPath (about 60 points) to route space and the
host plan it publishes to ECEF.  ``RouteAdapter.to_route_space_many`` / ``to_ecef_many``
do it in one numpy pass; the per-point ``to_route_space`` / ``to_ecef`` are the reference.
Neighbours' conflict checks and the paths on the air must not change, so the two are
held equal to the last bit on every shipped route, on and around the road.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from carma.environment.route import load_route_file
from carma.guidance.conflict_detector import route_path_from_ecef
from carma.guidance.route_view import RouteAdapter, RouteConversionError

ROUTES = Path(__file__).resolve().parents[2] / "src" / "carma" / "data" / "routes"
ROUTE_FILES = sorted(p.name for p in ROUTES.glob("*.yaml"))


def _positions(rng: np.random.Generator, adapter: RouteAdapter, count: int) -> tuple[np.ndarray, np.ndarray]:
    length = adapter.length_m
    down = rng.uniform(-60.0, length + 60.0, count)
    down[: count // 10] = rng.choice(adapter.route.waypoint_downtracks_m, count // 10)  # on the joints
    cross = rng.normal(0.0, 5.0, count)
    return down, cross


@pytest.mark.parametrize("route_file", ROUTE_FILES)
def test_to_ecef_many_equals_to_ecef(route_file: str) -> None:
    adapter = RouteAdapter(load_route_file(ROUTES / route_file))
    down, cross = _positions(np.random.default_rng(1), adapter, 3000)
    many = adapter.to_ecef_many(down, cross)
    one = np.array([adapter.to_ecef(float(d), float(c)) for d, c in zip(down, cross)])
    assert many.shape == (3000, 3)
    assert np.array_equal(many, one)


@pytest.mark.parametrize("route_file", ROUTE_FILES)
def test_to_route_space_many_equals_to_route_space(route_file: str) -> None:
    adapter = RouteAdapter(load_route_file(ROUTES / route_file))
    rng = np.random.default_rng(2)
    down, cross = _positions(rng, adapter, 400)
    # paths as they arrive: points on and off the road, a few metres up or down
    ecef = np.repeat(adapter.to_ecef_many(down, cross), 10, axis=0) + rng.normal(0.0, 3.0, (4000, 3))
    d_many, c_many = adapter.to_route_space_many(ecef)
    one = np.array([adapter.to_route_space(tuple(p)) for p in ecef.tolist()])
    assert np.array_equal(d_many, one[:, 0]) and np.array_equal(c_many, one[:, 1])


def test_route_path_from_ecef_is_the_same_either_way() -> None:
    adapter = RouteAdapter(load_route_file(ROUTES / "freeway_long.yaml"))
    start = adapter.to_ecef(812.0, -1.8)
    offsets = np.tile(np.array(adapter.to_ecef(814.7, -1.7)) - np.array(start), (59, 1))
    offsets[40] = np.nan  # unavailable from here on
    batch = route_path_from_ecef(start, offsets, 3.0, to_route_space_many=adapter.to_route_space_many)
    single = route_path_from_ecef(start, offsets, 3.0, adapter.to_route_space)
    assert len(batch) == 41
    for name in ("time_s", "downtrack_m", "crosstrack_m"):
        assert np.array_equal(getattr(batch, name), getattr(single, name))


def test_bad_input_is_a_conversion_error() -> None:
    adapter = RouteAdapter(load_route_file(ROUTES / "freeway_straight.yaml"))
    with pytest.raises(RouteConversionError, match="non-finite"):
        adapter.to_ecef_many(np.array([1.0, np.nan]), np.array([0.0, 0.0]))
    with pytest.raises(RouteConversionError, match="non-finite"):
        adapter.to_route_space_many(np.array([[1.0, 2.0, np.inf]]))
    with pytest.raises(RouteConversionError, match="crosstracks"):
        adapter.to_ecef_many(np.array([1.0, 2.0]), np.array([0.0]))
