"""The route worker's state machine, every (state, event) pair, and route events."""

import itertools

import pytest

from carma.environment.route import (
    TRANSITIONS,
    RouteEventType,
    RouteNotFound,
    RouteStateError,
    RouteWorker,
    RouteWorkerState,
    StartLocationError,
    load_route_text,
    next_state,
)
from route_helpers import document, dump

S, E = RouteWorkerState, RouteEventType

EXPECTED = {
    (S.LOADING_ROUTES, E.ROUTES_LOADED): S.ROUTE_SELECTION,
    (S.ROUTE_SELECTION, E.ROUTE_SELECTED): S.WAITING_TO_START,
    (S.WAITING_TO_START, E.ROUTE_SELECTED): S.WAITING_TO_START,
    (S.WAITING_TO_START, E.ROUTE_STARTED): S.FOLLOWING_ROUTE,
    (S.WAITING_TO_START, E.ROUTE_ABORTED): S.ROUTE_SELECTION,
    (S.FOLLOWING_ROUTE, E.ROUTE_COMPLETED): S.ROUTE_SELECTION,
    (S.FOLLOWING_ROUTE, E.LEFT_ROUTE): S.WAITING_TO_START,
    (S.FOLLOWING_ROUTE, E.ROUTE_ABORTED): S.ROUTE_SELECTION,
}


@pytest.mark.parametrize("state,event", list(itertools.product(S, E)),
                         ids=lambda v: v.name)
def test_every_state_with_every_event(state, event):
    if (state, event) in EXPECTED:
        assert next_state(state, event) is EXPECTED[(state, event)]
    else:
        with pytest.raises(RouteStateError, match=f"{event.name} is not allowed in state {state.name}"):
            next_state(state, event)


def test_transition_table_is_the_documented_one():
    assert TRANSITIONS == EXPECTED


# A 200 m straight route east; crosstrack bounds +-4 m.
ROUTE = load_route_text(dump(document(name="r")))


def at(downtrack, crosstrack=0.0):
    return ROUTE.point_at(downtrack, crosstrack)


def worker_in(state, **kwargs):
    w = RouteWorker(**kwargs)
    if state is S.LOADING_ROUTES:
        return w
    w.load({"r": ROUTE}, 0.0)
    if state is S.ROUTE_SELECTION:
        return w
    w.select("r", 0.0)
    w.update(*at(10.0), 0.0)
    if state is S.WAITING_TO_START:
        return w
    w.start(0.0)
    return w


def events(records):
    return [r.event for r in records]


def test_load_moves_to_selection():
    w = RouteWorker()
    assert events(w.load({"r": ROUTE}, 0.0)) == [E.ROUTES_LOADED]
    assert w.state is S.ROUTE_SELECTION
    with pytest.raises(RouteStateError):
        w.load({}, 1.0)


def test_select_unknown_route():
    with pytest.raises(RouteNotFound, match="no route named 'x' \\(available: r\\)"):
        worker_in(S.ROUTE_SELECTION).select("x", 0.0)


@pytest.mark.parametrize("state", [S.LOADING_ROUTES, S.FOLLOWING_ROUTE])
def test_select_refused_while_loading_or_following(state):
    with pytest.raises(RouteStateError):
        worker_in(state).select("r", 0.0)


def test_start_follow_complete():
    w = worker_in(S.WAITING_TO_START)
    assert events(w.start(1.0)) == [E.ROUTE_STARTED]
    assert w.update(*at(150.0), 2.0) == []
    done = w.update(*at(199.5), 3.0)
    assert events(done) == [E.ROUTE_COMPLETED]
    assert done[0].route_name == "r" and done[0].downtrack_m == pytest.approx(199.5, abs=1e-3)
    assert w.state is S.ROUTE_SELECTION and w.active_route is None


def test_left_route_after_three_consecutive_out_of_bounds_readings():
    w = worker_in(S.FOLLOWING_ROUTE)
    assert w.update(*at(20.0, 5.0), 1.0) == []
    assert w.update(*at(21.0, 5.0), 1.1) == []
    left = w.update(*at(22.0, -5.0), 1.2)
    assert events(left) == [E.LEFT_ROUTE]
    assert "3 consecutive" in left[0].description
    assert w.state is S.WAITING_TO_START and w.active_route is ROUTE


def test_in_bounds_reading_resets_the_count():
    w = worker_in(S.FOLLOWING_ROUTE)
    w.update(*at(20.0, 5.0), 1.0)
    w.update(*at(21.0, 5.0), 1.1)
    w.update(*at(22.0, 0.0), 1.2)
    assert w.update(*at(23.0, 5.0), 1.3) == []
    assert w.update(*at(24.0, 5.0), 1.4) == []
    assert w.state is S.FOLLOWING_ROUTE


def test_left_route_count_is_configurable():
    w = worker_in(S.FOLLOWING_ROUTE, left_route_readings=1)
    assert events(w.update(*at(20.0, 5.0), 1.0)) == [E.LEFT_ROUTE]


def test_route_can_be_restarted_after_leaving():
    w = worker_in(S.FOLLOWING_ROUTE, left_route_readings=1)
    w.update(*at(20.0, 5.0), 1.0)
    w.update(*at(30.0, 0.0), 2.0)
    assert events(w.start(2.0)) == [E.ROUTE_STARTED]


@pytest.mark.parametrize("downtrack,crosstrack,message", [
    (50.0, 4.5, "outside"),
    (-10.0, 0.0, "before the start"),
    (199.5, 0.0, "at the end"),
])
def test_start_refused_off_route(downtrack, crosstrack, message):
    w = worker_in(S.WAITING_TO_START)
    w.update(*at(downtrack, crosstrack), 0.5)
    with pytest.raises(StartLocationError, match=message):
        w.start(1.0)
    assert w.state is S.WAITING_TO_START


def test_start_refused_without_position():
    w = worker_in(S.ROUTE_SELECTION)
    w.select("r", 0.0)
    with pytest.raises(StartLocationError, match="no host position"):
        w.start(0.0)


@pytest.mark.parametrize("state", [S.WAITING_TO_START, S.FOLLOWING_ROUTE])
def test_abort_returns_to_selection(state):
    w = worker_in(state)
    assert events(w.abort(1.0)) == [E.ROUTE_ABORTED]
    assert w.state is S.ROUTE_SELECTION and w.active_route is None


@pytest.mark.parametrize("state", [S.LOADING_ROUTES, S.ROUTE_SELECTION])
def test_abort_refused_without_route(state):
    with pytest.raises(RouteStateError):
        worker_in(state).abort(1.0)


def test_update_without_route_gives_no_position():
    w = worker_in(S.ROUTE_SELECTION)
    assert w.update(*at(10.0), 0.0) == [] and w.position is None


def test_worker_routes_may_be_the_shared_frozen_ones():
    """The route node hands the worker the store's frozen routes: following one never
    writes to it (overrides live in the node's OverrideBook)."""
    route = load_route_text(dump(document(name="r"))).freeze()
    w = RouteWorker()
    w.load({"r": route}, 0.0)
    w.select("r", 0.0)
    assert w.update(*at(10.0), 4.0) == []
    assert w.position is not None and route.frozen and len(route.overrides) == 0
