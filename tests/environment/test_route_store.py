"""The route's single owner: the shared store, the one override policy (OverrideBook),
the ActiveRoute snapshot and its message, and one parse per route file per process."""

from __future__ import annotations

import collections
import math

import pytest

from carma import msgs
from carma.environment.route import (
    ActiveRoute,
    ActiveRouteFollower,
    OverrideBook,
    OverrideError,
    OverrideType,
    RouteError,
    RouteFileError,
    RouteNotFound,
    RouteOverride,
    RouteStore,
    active_route_msg,
    load_route_directory,
    load_route_file,
    load_route_text,
    load_shared_route_file,
    override_from_msg,
    override_to_msg,
    route_from_active,
)
from carma.environment.route import files as route_files_module
from carma.msgs import carma_msgs
from route_helpers import document, dump, l_route_points

VSL, ADV, LC = OverrideType.VARIABLE_SPEED_LIMIT, OverrideType.ADVISORY, OverrideType.LANE_CLOSURE


def vsl(oid="v", start=0.0, end=100.0, expires=10.0, speed=10.0, route_name=""):
    return RouteOverride(oid, VSL, start, end, expires, speed, route_name=route_name)


@pytest.fixture
def store_dir(tmp_path):
    doc = document(l_route_points(200.0), name="main", closed_lanes=[1])
    doc["waypoints"][1].update(upper_speed_limit_mph=30, reference_lane=0, ending_lanes=[1],
                               disabled_guidance_algorithms=["PLATOONING"], features=["a bend"],
                               nearest_mile_marker=1.5, name="corner", required_lane=0)
    (tmp_path / "main.yaml").write_text(dump(doc))
    (tmp_path / "other.yaml").write_text(dump(document(name="other")))
    bad = document(name="bad")
    bad["waypoints"][0]["upper_speed_limit"] = 40  # no unit
    (tmp_path / "bad.yaml").write_text(dump(bad))
    return tmp_path


@pytest.fixture
def parses(monkeypatch):
    """Counts YAML parses per source, with the process caches emptied first."""
    route_files_module.clear_route_file_cache()
    RouteStore.clear_shared()
    seen: collections.Counter[str] = collections.Counter()
    original = route_files_module.load_route_text

    def counting(text, source="<text>"):
        seen[source] += 1
        return original(text, source)

    monkeypatch.setattr(route_files_module, "load_route_text", counting)
    yield seen
    route_files_module.clear_route_file_cache()
    RouteStore.clear_shared()


# -- the store ---------------------------------------------------------------------------
def test_shared_store_is_one_instance_per_resolved_directory(store_dir, parses):
    a = RouteStore.shared(store_dir)
    b = RouteStore.shared(store_dir / "." )
    assert a is b and RouteStore.existing(str(store_dir)) is a
    assert a.names() == ["main", "other"]
    assert len(a.errors) == 1 and "bad.yaml" in str(a.errors[0])
    assert set(parses.values()) == {1} and len(parses) == 3


def test_store_routes_are_frozen_and_private_copies_are_not(store_dir, parses):
    store = RouteStore.shared(store_dir)
    shared = store.route("main")
    assert shared.frozen
    with pytest.raises(RouteError, match="read-only"):
        shared.add_override(vsl())
    with pytest.raises(OverrideError, match="read-only"):
        shared.overrides.add(vsl())
    with pytest.raises(RouteError, match="read-only"):
        shared.name = "renamed"
    mine = shared.private_copy()
    mine.add_override(vsl())
    assert not mine.frozen and len(mine.overrides) == 1 and len(shared.overrides) == 0
    assert mine.polyline is shared.polyline and mine.segments is shared.segments
    assert mine.speed_limit_at(50.0, 0.0) == 10.0 and shared.speed_limit_at(50.0, 0.0) > 10.0


def test_store_lookups_name_the_problem(store_dir, parses):
    store = RouteStore.shared(store_dir)
    with pytest.raises(RouteNotFound, match=r"no route named 'nope' in .* \(available: main, other\)"):
        store.route("nope")
    assert store.get("nope") is None and "main" in store and len(store) == 2
    with pytest.raises(RouteError, match="does not exist"):
        RouteStore.shared(store_dir / "missing")
    assert RouteStore.existing(store_dir / "missing") is None


def test_an_edited_file_is_parsed_again_and_the_store_reloads(store_dir, parses):
    first = RouteStore.shared(store_dir)
    (store_dir / "other.yaml").write_text(dump(document(((0.0, 0.0), (300.0, 0.0)), name="other")))
    second = RouteStore.shared(store_dir)
    assert second is not first
    assert second.route("other").length_m == pytest.approx(300.0, abs=0.1)
    assert second.route("main") is first.route("main")  # unchanged file: not parsed again
    assert parses[str(store_dir / "other.yaml")] == 2
    assert parses[str(store_dir / "main.yaml")] == 1


def test_legacy_loaders_give_private_copies_without_parsing_again(store_dir, parses):
    store = RouteStore.shared(store_dir)
    routes, errors = load_route_directory(store_dir)
    assert routes["main"] is not store.route("main") and not routes["main"].frozen
    assert routes["main"].polyline is store.route("main").polyline
    assert [str(e) for e in errors] == [str(e) for e in store.errors]
    single = load_route_file(store_dir / "main.yaml")
    assert not single.frozen and single is not routes["main"]
    assert load_shared_route_file(store_dir / "main.yaml") is store.route("main")
    assert set(parses.values()) == {1}


def test_a_rejected_file_raises_a_fresh_error_each_time(store_dir, parses):
    errors = []
    for _ in range(2):
        with pytest.raises(RouteFileError) as info:
            load_shared_route_file(store_dir / "bad.yaml")
        errors.append(info.value)
    assert errors[0] is not errors[1] and str(errors[0]) == str(errors[1])
    assert "upper_speed_limit" in str(errors[0]) and parses[str(store_dir / "bad.yaml")] == 1


def test_one_parse_per_route_file_for_an_eight_vehicle_scenario(parses):
    from carma.session import Session

    session = Session("platoon_disturbance")
    session.runner.build()
    assert len(session.stacks) == 8, "platoon_disturbance: 8 CARMA vehicles"
    assert parses, "no route file was parsed"
    assert max(parses.values()) == 1, {k: v for k, v in parses.items() if v > 1}
    # Every vehicle's route node, roadway, and the platform share one store and one route.
    stores = {id(stack.nodes["route"].store) for stack in session.stacks.values()}
    assert len(stores) == 1
    by_name: dict[str, set[int]] = collections.defaultdict(set)
    for stack in session.stacks.values():
        by_name[stack.route.name].add(id(stack.route))
        assert stack.route.frozen
        assert stack.nodes["route"].store.get(stack.route.name) is stack.route
    assert all(len(ids) == 1 for ids in by_name.values())


# -- the one override policy ---------------------------------------------------------------
def test_book_targets_follow_the_route_nodes_rules():
    book = OverrideBook(["a", "b"])
    assert book.targets("", "a") == ["a"]
    assert book.targets("", None) == []
    assert book.targets("b", "a") == ["b"]          # a known route, active or not
    assert book.targets("zzz", "a") == []            # unknown: dropped
    with pytest.raises(OverrideError, match="'v' dropped: no active route"):
        book.add(vsl(), None)
    with pytest.raises(OverrideError, match="dropped: no route 'zzz'"):
        book.add(vsl(route_name="zzz"), "a")


def test_book_replaces_by_id_keeps_inactive_routes_and_expires():
    book = OverrideBook(["a", "b"])
    assert book.add(vsl("v", speed=10.0), "a") == ["a"]
    assert book.add(vsl("v", speed=12.0, expires=20.0), "a") == ["a"]
    assert [o.speed_limit_mps for o in book.held("a")] == [12.0]
    assert book.add(vsl("w", route_name="b"), "a") == ["b"]
    assert [o.override_id for o in book.held("b")] == ["w"]
    assert book.held("a", now=25.0) == ()            # expired but still held until expire()
    assert len(book.held("a")) == 1
    assert sorted(book.expire(15.0)) == ["b"]
    assert book.expire(15.0) == []
    assert sorted(book.expire(20.0)) == ["a"] and book.held("a") == ()


def test_book_cancel_targets_one_route_or_all():
    book = OverrideBook(["a", "b"])
    book.add(vsl("v"), "a")
    book.add(vsl("v", route_name="b"), "a")
    assert book.cancel("v", "", "a") == ["a"] and len(book.held("b")) == 1
    book.add(vsl("v"), "a")
    assert sorted(book.cancel("v", "zzz", "a")) == ["a", "b"]   # no target: every route
    assert book.cancel("v", "", "a") == []


# -- the snapshot -------------------------------------------------------------------------
def test_active_route_combines_file_properties_and_overrides(store_dir, parses):
    route = RouteStore.shared(store_dir).route("main")
    static = route.segment_at(150.0).speed_limit_mps
    active = ActiveRoute(route, (
        vsl("v", 100.0, 200.0, expires=10.0, speed=9.0),
        RouteOverride("adv", ADV, 120.0, 180.0, 20.0, 7.0, message="curve"),
        RouteOverride("lc", LC, 0.0, 50.0, 30.0, closed_lanes=frozenset({0})),
    ), revision=3)
    assert active.speed_limit_at(150.0, 0.0) == 7.0
    assert active.speed_limit_at(190.0, 0.0) == 9.0
    assert active.speed_limit_at(190.0, 15.0) == static   # the limit expired at 10 s
    assert active.speed_limit_at(150.0, 15.0) == 7.0      # the advisory holds until 20 s
    assert active.speed_limit_at(150.0, 25.0) == static
    assert active.closed_lanes_at(10.0, 0.0) == frozenset({0, 1})
    assert active.closed_lanes_at(10.0, 31.0) == frozenset({1})
    assert [o.message for o in active.advisories_at(150.0, 0.0)] == ["curve"]
    assert active.advisories_at(150.0, 25.0) == []
    assert [o.override_id for o in active.in_force(12.0)] == ["adv", "lc"]
    corner_m = route.segments[1].start_downtrack_m  # 200 m, to geodesy's rounding
    assert active.speed_change_points_m(0.0, 400.0, 0.0) == [100.0, 120.0, 180.0, 200.0, corner_m]
    assert active.speed_change_points_m(0.0, 400.0, 12.0) == [120.0, 180.0, corner_m]
    # Geometry look-ups are the route's.
    assert active.point_at(150.0, 1.0) == route.point_at(150.0, 1.0)
    assert active.lane_end_m(10.0, 1) == route.lane_end_m(10.0, 1)
    assert active.is_algorithm_disabled_at(250.0, "platooning")
    assert active.lane_count_at(250.0) == 2 and active.required_lane_at(250.0) == 0
    # The same answers as the legacy per-route override set.
    legacy = route.private_copy()
    for o in active.overrides:
        legacy.add_override(o)
    for dt in (5.0, 110.0, 150.0, 190.0, 250.0):
        for now in (0.0, 15.0, 25.0):
            assert active.speed_limit_at(dt, now) == legacy.speed_limit_at(dt, now)
            assert active.closed_lanes_at(dt, now) == legacy.closed_lanes_at(dt, now)


def test_active_route_refuses_an_override_of_another_route(store_dir, parses):
    route = RouteStore.shared(store_dir).route("main")
    with pytest.raises(RouteError, match="'v' is for route 'other', not 'main'"):
        ActiveRoute(route, (vsl(route_name="other"),))
    with pytest.raises(OverrideError, match="read-only"):
        ActiveRoute(route, (vsl(),))._set.add(vsl("x"))  # type: ignore[attr-defined]


# -- as a message --------------------------------------------------------------------------
def _roundtrip(msg):
    return msgs.deserialize(msgs.serialize(msg), type(msg))


def test_override_message_roundtrip():
    o = RouteOverride("lc", LC, 1.0, 2.0, 3.0, closed_lanes=frozenset({2, 0}), message="m", source="s",
                      route_name="r")
    assert override_from_msg(_roundtrip(override_to_msg(o))) == o
    a = RouteOverride("adv", ADV, 1.0, 2.0, 3.0)
    assert override_from_msg(override_to_msg(a)) == a


def test_route_from_active_in_process_returns_the_shared_route(store_dir, parses):
    store = RouteStore.shared(store_dir)
    route = store.route("main")
    active = ActiveRoute(route, (vsl(),), revision=2, route_directory=str(store.directory))
    msg = active_route_msg(active, 1.5)
    assert msg.route_name == "main" and msg.revision == 2 and msg.route_file == route.source
    got, view = route_from_active(msg)
    assert got is route and view.overrides == active.overrides and view.revision == 2
    assert route_from_active(msg, store)[0] is route


def test_route_from_active_rebuilds_in_another_process(store_dir, parses):
    store = RouteStore.shared(store_dir)
    route = store.route("main")
    msg = _roundtrip(active_route_msg(ActiveRoute(route, (vsl(),), 4, str(store.directory)), 0.0))
    RouteStore.clear_shared()  # as in a process that never loaded the store
    got, view = route_from_active(msg)
    assert got is not route and got.frozen
    assert got.waypoints == route.waypoints and got.source == route.source
    assert got.description == route.description
    for dt, ct in ((10.0, 1.0), (150.0, -2.0), (330.0, 0.5)):
        lat, lon = route.point_at(dt, ct)
        assert got.locate(lat, lon) == route.locate(lat, lon)
        assert got.lane_end_m(dt, 1) == route.lane_end_m(dt, 1)
    assert view.speed_limit_at(50.0, 0.0) == 10.0


def test_route_from_active_rebuilds_when_the_store_route_differs(store_dir, parses):
    store = RouteStore.shared(store_dir)
    route = store.route("main")
    msg = active_route_msg(ActiveRoute(route, (), 1, str(store.directory)), 0.0)
    msg.waypoints[0].speed_limit_mps = 5.0
    got, _ = route_from_active(msg)
    assert got is not route and got.segments[0].speed_limit_mps == 5.0


def test_route_from_active_without_route_and_with_bad_contents(store_dir, parses):
    assert route_from_active(carma_msgs.ActiveRoute()) == (None, None)
    route = RouteStore.shared(store_dir).route("main")
    msg = active_route_msg(ActiveRoute(route), 0.0)
    msg.overrides = [carma_msgs.RouteOverride(id="bad", type=1, start_downtrack_m=5.0, end_downtrack_m=1.0,
                                              speed_limit_mps=3.0)]
    with pytest.raises(RouteError, match="active_route 'main' revision 0: override 'bad'"):
        route_from_active(msg)
    msg.overrides = []
    msg.waypoints = msg.waypoints[:1]
    with pytest.raises(RouteError, match="active_route 'main' revision 0: .*at least 2 waypoints"):
        route_from_active(msg)


def test_no_route_message_and_nan_mile_marker():
    empty = active_route_msg(None, 2.0, 7)
    assert empty.route_name == "" and empty.revision == 7 and list(empty.waypoints) == []
    route = load_route_text(dump(document(name="r")))
    wp = active_route_msg(ActiveRoute(route.freeze()), 0.0).waypoints[0]
    assert math.isnan(wp.nearest_mile_marker) and wp.required_lane == -1


def test_follower_skips_resent_revisions_and_keeps_the_route(store_dir, parses):
    store = RouteStore.shared(store_dir)
    route = store.route("main")
    follower = ActiveRouteFollower()
    m1 = _roundtrip(active_route_msg(ActiveRoute(route, (), 1, "/elsewhere"), 0.0))
    assert follower.update(m1) and follower.route is not route  # rebuilt: no store there
    rebuilt = follower.route
    assert not follower.update(m1)
    m2 = _roundtrip(active_route_msg(ActiveRoute(route, (vsl(),), 2, "/elsewhere"), 0.0))
    assert follower.update(m2) and follower.route is rebuilt
    assert follower.active.route is rebuilt and follower.active.speed_limit_at(50.0, 0.0) == 10.0
    assert follower.update(carma_msgs.ActiveRoute(revision=3))
    assert follower.route is None and follower.active is None and follower.route_name == ""
