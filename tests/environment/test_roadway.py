"""Roadway: objects in route space, the host's lane and position, and the host frames."""

import math

import numpy as np
import pytest

from carma import msgs
from carma.core import Node
from carma.environment.geometry import GeoPoint, LocalFrame
from carma.environment.roadway import MapToRoute, RoadwayError, RoadwayModel
from carma.environment.roadway.node import RoadwayNode, recover_map_origin
from carma.environment.route import load_route_text
from carma.environment.route.node import RouteNode
from carma.environment.transform.node import TransformServerNode
from carma.msgs import carma_msgs
from route_helpers import document, dump, l_route_points

ROUTE = load_route_text(dump(document(l_route_points(200.0), name="ell")))
# A map frame 1.5 km from the route's first waypoint.
MAP = LocalFrame(GeoPoint(38.9580, -77.1620, 75.0))


def map_xy(downtrack, crosstrack=0.0):
    lat, lon = ROUTE.point_at(downtrack, crosstrack)
    e, n, _ = MAP.to_enu(lat, lon, 80.0)
    return float(e), float(n)


def obj(x, y, vx=0.0, vy=0.0, heading_deg=90.0, length=4.0, width=2.0, oid=7, sources=1, cov=None):
    cov = np.diag([1.0, 0.25, 0.1, 0.1]).reshape(-1) if cov is None else cov
    return carma_msgs.ExternalObject(id=oid, x_m=x, y_m=y, vx_mps=vx, vy_mps=vy, heading_deg=heading_deg,
                                     length_m=length, width_m=width, sources=sources, covariance=cov)


def test_map_to_route_agrees_with_geodesy():
    m2r = MapToRoute(MAP, ROUTE.frame)
    for x, y in [(0.0, 0.0), (1500.0, -300.0), (-200.0, 800.0)]:
        lat, lon, alt = MAP.to_geodetic(x, y, 0.0)
        e, n, _ = ROUTE.frame.to_enu(lat, lon, alt)
        assert m2r.point(x, y) == pytest.approx((float(e), float(n)), abs=1e-3)


@pytest.mark.parametrize("downtrack,crosstrack,lane", [
    (50.0, -1.85, 0), (50.0, 1.85, 1), (250.0, 1.0, 1), (150.0, -5.0, -1),
])
def test_object_position_in_route_space(downtrack, crosstrack, lane):
    model = RoadwayModel(ROUTE, MAP)
    placed = model.place(obj(*map_xy(downtrack, crosstrack)), 0.0)
    assert placed.downtrack_m == pytest.approx(downtrack, abs=1e-3)
    assert placed.crosstrack_m == pytest.approx(crosstrack, abs=1e-3)
    assert placed.lane_index == lane


def test_speed_and_size_along_the_route():
    model = RoadwayModel(ROUTE, MAP)
    # On the second (northbound) segment, moving north at 20 m/s, long axis north.
    x, y = map_xy(300.0, 1.0)
    placed = model.place(obj(x, y, vx=0.0, vy=20.0, heading_deg=0.0, length=5.0, width=2.0), 0.0)
    assert placed.speed_mps == pytest.approx(20.0, abs=0.01)
    assert placed.crosstrack_speed_mps == pytest.approx(0.0, abs=0.01)
    assert placed.length_m == pytest.approx(5.0, abs=0.01)
    assert placed.width_m == pytest.approx(2.0, abs=0.01)
    # Position variance: map x (east) is across the northbound route, y (north) along it.
    assert placed.downtrack_variance_m2 == pytest.approx(0.25, abs=1e-3)
    assert placed.crosstrack_variance_m2 == pytest.approx(1.0, abs=1e-3)


def test_crossing_object_is_wide_along_the_route():
    model = RoadwayModel(ROUTE, MAP)
    x, y = map_xy(50.0, 0.0)
    placed = model.place(obj(x, y, vx=0.0, vy=-5.0, heading_deg=180.0, length=5.0, width=2.0), 0.0)
    assert placed.length_m == pytest.approx(2.0, abs=0.01)
    assert placed.width_m == pytest.approx(5.0, abs=0.01)
    assert placed.crosstrack_speed_mps == pytest.approx(-5.0, abs=0.01)


def test_relative_position_and_gap_to_host():
    model = RoadwayModel(ROUTE, MAP)
    lat, lon = ROUTE.point_at(40.0, -1.85)
    host = model.host(10.0, lat, lon, speed_mps=10.0, length_m=4.8)
    assert host.lane_index == 0
    ahead = model.place(obj(*map_xy(70.0, -1.85), length=4.0), 10.0, host)
    assert ahead.relative_downtrack_m == pytest.approx(30.0, abs=1e-3)
    assert ahead.gap_m == pytest.approx(30.0 - 4.4, abs=1e-3)
    # An object list stamped 0.2 s later: the host has moved 2 m.
    later = model.place(obj(*map_xy(70.0, -1.85)), 10.2, host)
    assert later.relative_downtrack_m == pytest.approx(28.0, abs=1e-3)


@pytest.mark.parametrize("sources,connected", [(1, False), (2, True), (3, True)])
def test_connected_flag_from_sources(sources, connected):
    placed = RoadwayModel(ROUTE, MAP).place(obj(*map_xy(10.0), sources=sources), 0.0)
    assert placed.connected is connected


def test_non_finite_object_is_rejected():
    with pytest.raises(RoadwayError, match="tracked object 7: x_m is not finite"):
        RoadwayModel(ROUTE, MAP).place(obj(math.nan, 0.0), 0.0)


def test_place_all_sorts_by_downtrack():
    objs = [obj(*map_xy(d), oid=i) for i, d in enumerate([90.0, 10.0, 50.0])]
    assert [o.id for o in RoadwayModel(ROUTE, MAP).place_all(objs, 0.0)] == [1, 2, 0]


def test_recover_map_origin():
    lat, lon, alt = MAP.to_geodetic(2500.0, -1800.0, 0.0)
    origin = recover_map_origin(float(lat), float(lon), float(alt), 2500.0, -1800.0)
    e, n, _ = LocalFrame(origin).to_enu(float(lat), float(lon), float(alt))
    assert (float(e), float(n)) == pytest.approx((2500.0, -1800.0), abs=1e-4)
    probe = MAP.to_geodetic(-700.0, 300.0, 0.0)
    e2, n2, _ = LocalFrame(origin).to_enu(*probe)
    assert (float(e2), float(n2)) == pytest.approx((-700.0, 300.0), abs=1e-3)


# ---------------------------------------------------------------- the node
NS = "/veh1/environment"


class Fusion(Node):
    """Stands in for sensor fusion; records the roadway's output."""

    def on_configure(self):
        self.out = []
        self.host = self.create_publisher(carma_msgs.HostState, f"{NS}/host_state")
        self.objects = self.create_publisher(carma_msgs.ExternalObjectList, f"{NS}/tracked_objects")
        self.create_subscription(carma_msgs.RoadwayObstacleList, f"{NS}/roadway_obstacles", self.out.append)
        self.lookup = self.create_client(carma_msgs.LookupTransform, "/veh1/lookup_transform")

    def send_host(self, downtrack, crosstrack, t):
        lat, lon = ROUTE.point_at(downtrack, crosstrack)
        x, y = map_xy(downtrack, crosstrack)
        self.host.publish(carma_msgs.HostState(
            header=msgs.header(t, "map"), latitude_deg=lat, longitude_deg=lon, altitude_m=80.0,
            heading_deg=90.0, speed_mps=10.0, x_m=x, y_m=y, position_valid=True))


@pytest.fixture(params=["given", "recovered"])
def stack(request, sim_ctx, tmp_path):
    (tmp_path / "ell.yaml").write_text(dump(document(l_route_points(200.0), name="ell")))
    route_node = sim_ctx.add_node(RouteNode, "route", NS, {"route_directory": str(tmp_path), "route_name": "ell"})
    params: dict = {}
    if request.param == "given":
        params.update(map_origin_latitude_deg=MAP.origin.latitude_deg,
                      map_origin_longitude_deg=MAP.origin.longitude_deg,
                      map_origin_altitude_m=MAP.origin.altitude_m)
    roadway = sim_ctx.add_node(RoadwayNode, "roadway", NS, params)
    sim_ctx.add_node(TransformServerNode, "transform_server", "/veh1")
    fusion = sim_ctx.add_node(Fusion, "fusion", "/test")
    sim_ctx.spin_for(0.01)
    roadway.route_node = route_node
    return sim_ctx, roadway, fusion


def test_node_uses_the_route_nodes_shared_route(stack):
    ctx, roadway, _fusion = stack
    assert roadway.active_route.route is roadway.route_node.worker.active_route
    assert roadway.active_route.route.frozen


def test_node_stops_publishing_when_the_route_is_aborted(stack):
    ctx, roadway, fusion = stack
    fusion.send_host(40.0, -1.85, ctx.now())
    ctx.spin_for(0.05)
    objects = carma_msgs.ExternalObjectList(header=msgs.header(ctx.now(), "map"),
                                            objects=[obj(*map_xy(70.0, 1.85), oid=3)])
    fusion.objects.publish(objects)
    ctx.spin_for(0.05)
    assert len(fusion.out) == 1
    roadway.route_node.handle_abort(carma_msgs.AbortActiveRoute.Request())
    ctx.spin_for(0.05)
    fusion.objects.publish(objects)
    ctx.spin_for(0.05)
    assert len(fusion.out) == 1 and roadway.active_route.route is None and roadway.model is None


def test_node_publishes_obstacles_with_host(stack):
    ctx, _roadway, fusion = stack
    fusion.send_host(40.0, -1.85, ctx.now())
    ctx.spin_for(0.05)
    fusion.objects.publish(carma_msgs.ExternalObjectList(
        header=msgs.header(ctx.now(), "map"),
        objects=[obj(*map_xy(70.0, 1.85), oid=3, vx=12.0), obj(*map_xy(20.0, -1.85), oid=4)]))
    ctx.spin_for(0.05)
    out = fusion.out[-1]
    assert out.route_name == "ell" and out.host_valid
    assert out.host_lane_index == 0
    assert [o.id for o in out.obstacles] == [4, 3]
    ahead = out.obstacles[1]
    assert ahead.lane_index == 1
    assert ahead.downtrack_m == pytest.approx(70.0, abs=1e-3)
    assert ahead.speed_mps == pytest.approx(12.0, abs=1e-3)
    assert ahead.relative_downtrack_m == pytest.approx(30.0 - 10.0 * 0.05, abs=1e-3)


def test_node_keeps_earth_to_radar_frames(stack):
    ctx, _roadway, fusion = stack
    fusion.send_host(40.0, 0.0, ctx.now())
    ctx.spin_for(1.1)   # static transforms are re-sent every second
    fusion.send_host(40.0, 0.0, ctx.now())
    ctx.spin_for(0.05)
    resp = fusion.lookup.call(carma_msgs.LookupTransform.Request(target_frame="earth", source_frame="radar"))
    assert resp.error_code == carma_msgs.LookupTransform.Response.NO_ERROR
    t = resp.transform.transform.translation
    # The radar is 2 m ahead (east: heading 90) of base_link and 0.5 m up.
    lat, lon = ROUTE.point_at(40.0, 0.0)
    e, n, u = MAP.to_enu(lat, lon, 80.0)
    expected = np.array(MAP.enu_to_ecef(float(e) + 2.0, float(n), float(u) + 0.5))
    assert np.max(np.abs(np.array([t.x, t.y, t.z]) - expected)) < 0.01
