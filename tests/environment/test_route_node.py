"""The route node: services, route_state per host state, events, overrides."""

import pytest

from carma import msgs
from carma.core import Node
from carma.environment.route.node import RouteNode
from carma.msgs import carma_msgs
from route_helpers import document, dump

NS = "/veh1/environment"


class Probe(Node):
    """Publishes host states and overrides; records route state and events; calls services."""

    def on_configure(self):
        self.states, self.events, self.actives = [], [], []
        self.host = self.create_publisher(carma_msgs.HostState, f"{NS}/host_state")
        self.overrides = self.create_publisher(carma_msgs.RouteOverride, f"{NS}/route_overrides")
        self.create_subscription(carma_msgs.RouteState, f"{NS}/route_state", self.states.append)
        self.create_subscription(carma_msgs.RouteEvent, f"{NS}/route_event", self.events.append)
        self.create_subscription(carma_msgs.ActiveRoute, f"{NS}/active_route", self.actives.append)
        self.get = self.create_client(carma_msgs.GetAvailableRoutes, f"{NS}/get_available_routes")
        self.set = self.create_client(carma_msgs.SetActiveRoute, f"{NS}/set_active_route")
        self.start = self.create_client(carma_msgs.StartActiveRoute, f"{NS}/start_active_route")
        self.abort = self.create_client(carma_msgs.AbortActiveRoute, f"{NS}/abort_active_route")

    def drive(self, route, downtrack, crosstrack=0.0, valid=True):
        lat, lon = route.point_at(downtrack, crosstrack)
        self.host.publish(carma_msgs.HostState(header=msgs.header(self.now(), "map"),
                                               latitude_deg=lat, longitude_deg=lon,
                                               position_valid=valid, speed_mps=10.0))


@pytest.fixture
def route_dir(tmp_path):
    doc = document(name="main")
    doc["waypoints"][1]["upper_speed_limit_mph"] = 30
    (tmp_path / "main.yaml").write_text(dump(doc))
    (tmp_path / "other.yaml").write_text(dump(document(name="other")))
    bad = document(name="bad")
    bad["waypoints"][0]["upper_speed_limit"] = 40
    (tmp_path / "bad.yaml").write_text(dump(bad))
    return tmp_path


@pytest.fixture
def setup(sim_ctx, route_dir):
    node = sim_ctx.add_node(RouteNode, "route", NS, {"route_directory": str(route_dir)})
    probe = sim_ctx.add_node(Probe, "probe", "/test")
    sim_ctx.spin_for(0.01)
    return sim_ctx, node, probe


def kinds(probe):
    return [e.event for e in probe.events]


def spin(ctx):
    ctx.spin_for(0.05)


def test_bad_files_are_logged_and_good_routes_offered(setup):
    _ctx, node, probe = setup
    assert [str(e) for e in node.load_errors] and "bad.yaml" in str(node.load_errors[0])
    resp = probe.get.call(carma_msgs.GetAvailableRoutes.Request())
    assert [r.name for r in resp.routes] == ["main", "other"]
    assert resp.routes[0].length_m == pytest.approx(200.0, abs=1e-3)
    assert resp.routes[0].waypoint_count == 3


def test_routes_loaded_event_is_published_on_activation(setup):
    _ctx, _node, probe = setup
    assert kinds(probe) == [carma_msgs.RouteEvent.ROUTES_LOADED]


def test_select_start_follow_complete(setup):
    ctx, node, probe = setup
    R = carma_msgs.SetActiveRoute.Response
    assert probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="nope")).error_status == R.NO_ROUTE
    assert probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main")).error_status == R.NO_ERROR
    route = node.worker.routes["main"]
    S = carma_msgs.StartActiveRoute.Response
    assert probe.start.call(carma_msgs.StartActiveRoute.Request()).error_status == S.INVALID_STARTING_LOCATION
    probe.drive(route, 5.0, 1.0)
    spin(ctx)
    assert probe.start.call(carma_msgs.StartActiveRoute.Request()).error_status == S.NO_ERROR
    assert probe.start.call(carma_msgs.StartActiveRoute.Request()).error_status == S.ALREADY_FOLLOWING
    probe.drive(route, 120.0, -1.0)
    spin(ctx)
    state = probe.states[-1]
    assert state.state == carma_msgs.RouteState.FOLLOWING_ROUTE
    assert state.route_name == "main" and state.position_valid
    assert state.downtrack_m == pytest.approx(120.0, abs=1e-3)
    assert state.crosstrack_m == pytest.approx(-1.0, abs=1e-3)
    assert state.segment_index == 1 and state.lane_index == 0 and state.lane_count == 2
    assert state.speed_limit_mps == pytest.approx(30 * 0.44704)
    assert state.required_lane == -1
    probe.drive(route, 199.9)
    spin(ctx)
    E = carma_msgs.RouteEvent
    assert kinds(probe) == [E.ROUTES_LOADED, E.ROUTE_SELECTED, E.ROUTE_STARTED, E.ROUTE_COMPLETED]
    assert probe.states[-1].state == carma_msgs.RouteState.ROUTE_SELECTION


def test_route_state_published_for_every_host_state(setup):
    ctx, node, probe = setup
    route = node.worker.routes["main"]
    for k in range(5):
        probe.drive(route, 10.0 + k)
        spin(ctx)
    assert len(probe.states) == 5
    assert all(not s.position_valid for s in probe.states)   # no route selected yet


def test_route_state_carries_host_state_stamp(setup):
    ctx, node, probe = setup
    route = node.worker.routes["main"]
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main"))
    lat, lon = route.point_at(10.0)
    probe.host.publish(carma_msgs.HostState(header=msgs.header(1.234, "map"), latitude_deg=lat,
                                            longitude_deg=lon, position_valid=True))
    spin(ctx)
    assert msgs.to_seconds(probe.states[-1].header.stamp) == pytest.approx(1.234)


def test_left_route_event(setup):
    ctx, node, probe = setup
    route = node.worker.routes["main"]
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main"))
    probe.drive(route, 10.0)
    spin(ctx)
    probe.start.call(carma_msgs.StartActiveRoute.Request())
    for k in range(3):
        probe.drive(route, 20.0 + k, 6.0)
        spin(ctx)
    assert kinds(probe)[-1] == carma_msgs.RouteEvent.LEFT_ROUTE
    assert probe.states[-1].state == carma_msgs.RouteState.WAITING_TO_START


def test_abort(setup):
    ctx, node, probe = setup
    A = carma_msgs.AbortActiveRoute.Response
    assert probe.abort.call(carma_msgs.AbortActiveRoute.Request()).error_status == A.NO_ACTIVE_ROUTE
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main"))
    assert probe.abort.call(carma_msgs.AbortActiveRoute.Request()).error_status == A.NO_ERROR
    spin(ctx)
    assert kinds(probe)[-1] == carma_msgs.RouteEvent.ROUTE_ABORTED


def test_override_message_lowers_limit_until_expiry(setup):
    ctx, node, probe = setup
    route = node.worker.routes["main"]
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main"))
    probe.overrides.publish(carma_msgs.RouteOverride(
        id="vsl", type=carma_msgs.RouteOverride.VARIABLE_SPEED_LIMIT, start_downtrack_m=0.0,
        end_downtrack_m=100.0, speed_limit_mps=8.0, expiry_s=ctx.now() + 1.0, source="speedharm"))
    probe.drive(route, 50.0)
    spin(ctx)
    assert probe.states[-1].speed_limit_mps == pytest.approx(8.0)
    ctx.spin_for(1.0)
    probe.drive(route, 50.0)
    spin(ctx)
    assert probe.states[-1].speed_limit_mps == pytest.approx(50 * 0.44704)
    assert node.override_book.held("main") == ()
    assert node.active.overrides == ()


def test_lane_closure_and_cancel_messages(setup):
    ctx, node, probe = setup
    route = node.worker.routes["main"]
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main"))
    O = carma_msgs.RouteOverride
    probe.overrides.publish(O(id="lc", type=O.LANE_CLOSURE, start_downtrack_m=0.0, end_downtrack_m=100.0,
                              closed_lanes=[1], expiry_s=1e9))
    probe.drive(route, 50.0)
    spin(ctx)
    assert list(probe.states[-1].closed_lanes) == [1]
    probe.overrides.publish(O(id="lc", type=O.CANCEL))
    probe.drive(route, 50.0)
    spin(ctx)
    assert list(probe.states[-1].closed_lanes) == []


def test_malformed_override_is_dropped(setup):
    ctx, node, probe = setup
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main"))
    O = carma_msgs.RouteOverride
    probe.overrides.publish(O(id="bad", type=O.VARIABLE_SPEED_LIMIT, start_downtrack_m=50.0,
                              end_downtrack_m=10.0, speed_limit_mps=5.0, expiry_s=1e9))
    spin(ctx)
    assert node.override_book.held("main") == () and node.active.overrides == ()
    assert ctx.callback_errors == []


def test_auto_select_and_auto_start(sim_ctx, route_dir):
    node = sim_ctx.add_node(RouteNode, "route", NS, {"route_directory": str(route_dir),
                                                     "route_name": "main", "auto_start": True})
    probe = sim_ctx.add_node(Probe, "probe", "/test")
    sim_ctx.spin_for(0.01)
    probe.drive(node.worker.routes["main"], 3.0)
    sim_ctx.spin_for(0.05)
    assert node.worker.state.name == "FOLLOWING_ROUTE"
    assert probe.states[-1].state == carma_msgs.RouteState.FOLLOWING_ROUTE


def test_invalid_position_is_not_located(setup):
    ctx, node, probe = setup
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main"))
    probe.drive(node.worker.routes["main"], 10.0, valid=False)
    spin(ctx)
    assert probe.states[-1].position_valid is False


# -- active_route ---------------------------------------------------------------------------
def test_active_route_on_selection_override_change_and_abort(setup):
    ctx, node, probe = setup
    assert [(m.route_name, m.revision) for m in probe.actives] == [("", 0)]  # nothing selected yet
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main"))
    spin(ctx)
    msg = probe.actives[-1]
    assert (msg.route_name, msg.revision) == ("main", 1)
    assert msg.route_file.endswith("main.yaml") and len(msg.waypoints) == 3
    assert msg.waypoints[1].speed_limit_mps == pytest.approx(30 * 0.44704)
    O = carma_msgs.RouteOverride
    probe.overrides.publish(O(id="vsl", type=O.VARIABLE_SPEED_LIMIT, start_downtrack_m=0.0,
                              end_downtrack_m=100.0, speed_limit_mps=8.0, expiry_s=ctx.now() + 1.0))
    spin(ctx)
    msg = probe.actives[-1]
    assert msg.revision == 2 and [o.id for o in msg.overrides] == ["vsl"]
    probe.overrides.publish(O(id="other-route", type=O.LANE_CLOSURE, route_name="other",
                              start_downtrack_m=0.0, end_downtrack_m=9.0, closed_lanes=[0], expiry_s=1e9))
    spin(ctx)
    assert probe.actives[-1].revision == 2          # held for "other", not the active route
    ctx.spin_for(1.0)
    probe.drive(node.worker.active_route, 50.0)     # host states expire overrides
    spin(ctx)
    assert probe.actives[-1].revision == 3 and list(probe.actives[-1].overrides) == []
    probe.abort.call(carma_msgs.AbortActiveRoute.Request())
    spin(ctx)
    assert (probe.actives[-1].route_name, probe.actives[-1].revision) == ("", 4)
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="other"))
    spin(ctx)
    assert [o.id for o in probe.actives[-1].overrides] == ["other-route"]


def test_active_route_is_resent_for_late_joiners(setup):
    ctx, node, probe = setup
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main"))
    spin(ctx)
    count = len(probe.actives)
    ctx.spin_for(2.0 * node.params.active_route_period_s + 0.01)
    resent = probe.actives[count:]
    assert len(resent) == 2 and {(m.route_name, m.revision) for m in resent} == {("main", 1)}
    assert resent[0].waypoints is probe.actives[count - 1].waypoints  # built once per route


def test_active_route_view_gives_route_state_its_limits(setup):
    ctx, node, probe = setup
    probe.set.call(carma_msgs.SetActiveRoute.Request(route_name="main"))
    O = carma_msgs.RouteOverride
    probe.overrides.publish(O(id="lc", type=O.LANE_CLOSURE, start_downtrack_m=0.0, end_downtrack_m=100.0,
                              closed_lanes=[1], expiry_s=1e9))
    spin(ctx)
    assert node.active.closed_lanes_at(50.0, ctx.now()) == frozenset({1})
    assert node.active.route is node.store.route("main") and node.active.route.frozen
