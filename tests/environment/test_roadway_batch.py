"""Placing a whole object list at once gives every object exactly what placing it alone gives.

``RoadwayModel.place_many`` stacks the numpy work of :meth:`RoadwayModel.place` (map ->
route transform, projection, velocity and covariance rotations) over the list; the
roadway node uses it for every object list.  Reports must not change, so the batch is held
to the per-object path bit for bit on random traffic around shipped routes, with and
without a host (whose segment is the projection hint), and with the objects the per-object
path rejects.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from carma.environment.geometry import GeoPoint, LocalFrame
from carma.environment.roadway import RoadwayError, RoadwayModel, batch
from carma.environment.route import load_route_file
from carma.msgs import carma_msgs

ROUTES = Path(__file__).resolve().parents[2] / "src" / "carma" / "data" / "routes"


def _objects(rng: np.random.Generator, model: RoadwayModel, around_m: float, count: int) -> list:
    route = model.route
    out = []
    for k in range(count):
        d = around_m + rng.normal(0.0, 120.0)
        c = rng.normal(0.0, 4.0)
        lat, lon = route.point_at(d, c)
        x, y, _ = model.map_frame.to_enu(lat, lon, route.waypoints[0].altitude_m)
        a = rng.normal(size=(4, 4))
        cov = (a @ a.T).reshape(-1)
        if rng.random() < 0.1:
            cov = np.full(16, np.nan)
        elif rng.random() < 0.05:
            cov = cov[:9]
        out.append(carma_msgs.ExternalObject(
            id=k, x_m=float(x), y_m=float(y), vx_mps=float(rng.normal(0, 20)), vy_mps=float(rng.normal(0, 20)),
            heading_deg=float(rng.uniform(0, 360)), length_m=float(rng.uniform(3, 20)),
            width_m=float(rng.uniform(1.5, 3)), sources=int(rng.integers(1, 4)), covariance=cov.tolist(),
            bsm_id=f"b{k}", static_id=f"s{k}"))
    return out


@pytest.mark.parametrize("route_file", sorted(p.name for p in ROUTES.glob("*.yaml")))
def test_place_many_equals_place_object_by_object(route_file: str) -> None:
    route = load_route_file(ROUTES / route_file)
    first = route.waypoints[0]
    model = RoadwayModel(route, LocalFrame(GeoPoint(first.latitude_deg + 0.01, first.longitude_deg - 0.012,
                                                    first.altitude_m)))
    rng = np.random.default_rng(len(route_file))
    compared = 0
    for trial in range(30):
        around = float(rng.uniform(0.0, route.length_m))
        objects = _objects(rng, model, around, int(rng.integers(1, 25)))
        if trial % 5 == 0:
            objects[0].x_m = math.nan  # the per-object path rejects it
        host = None
        if trial % 3:
            lat, lon = route.point_at(around, 0.0)
            host = model.host(10.0, lat, lon, 25.0, 4.8)
        placed, errors = batch.place_many(model, objects, 10.05, host)  # the vectorised pass at any size
        assert [repr(p) for p in model.place_many(objects, 10.05, host)[0]] == [repr(p) for p in placed]
        expected, expected_errors = [], []
        for o in objects:
            try:
                expected.append(model.place(o, 10.05, host))
            except RoadwayError as exc:
                expected_errors.append(str(exc))
        # dataclass equality is float ==, so NaN variances are compared by their bits here
        assert [repr(p) for p in placed] == [repr(p) for p in expected]
        assert [str(e) for e in errors] == expected_errors
        compared += len(placed)
    assert compared > 100


def test_place_many_of_nothing() -> None:
    route = load_route_file(ROUTES / "freeway_straight.yaml")
    model = RoadwayModel(route, route.frame)
    assert model.place_many([], 0.0) == ([], [])


def test_planar_pose_msg_is_the_transform_message() -> None:
    from carma.environment.roadway.node import planar_pose_msg
    from carma.environment.transform import StampedTransform, Transform
    from carma.environment.transform.conversions import to_msg
    from carma.environment.transform.errors import InvalidTransform

    rng = np.random.default_rng(8)
    for x, y, yaw, z in zip(*(rng.normal(0.0, s, 3000) for s in (2000.0, 2000.0, 4.0, 3.0))):
        args = (12.3, float(x), float(y), float(yaw), float(z))
        ours = planar_pose_msg("odom", "base_link", *args)
        theirs = to_msg(StampedTransform("odom", "base_link", args[0], Transform.from_planar(*args[1:])))
        assert repr(ours) == repr(theirs)
    with pytest.raises(InvalidTransform):
        planar_pose_msg("odom", "base_link", 0.0, math.nan, 0.0, 0.0)
