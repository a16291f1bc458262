"""The route worker: route selection, the route state machine and route events.

States and events follow CARMA v2's RouteWorker::

    LOADING_ROUTES   --ROUTES_LOADED-->   ROUTE_SELECTION
    ROUTE_SELECTION  --ROUTE_SELECTED-->  WAITING_TO_START
    WAITING_TO_START --ROUTE_SELECTED-->  WAITING_TO_START   (another route chosen)
    WAITING_TO_START --ROUTE_STARTED-->   FOLLOWING_ROUTE
    WAITING_TO_START --ROUTE_ABORTED-->   ROUTE_SELECTION
    FOLLOWING_ROUTE  --ROUTE_COMPLETED--> ROUTE_SELECTION
    FOLLOWING_ROUTE  --LEFT_ROUTE-->      WAITING_TO_START   (route kept; may be restarted)
    FOLLOWING_ROUTE  --ROUTE_ABORTED-->   ROUTE_SELECTION

Every other (state, event) pair is refused with :class:`RouteStateError`.

While following, every position update is located on the route.  The route is
*completed* when downtrack reaches ``length_m - end_tolerance_m``; the host has *left*
it after ``left_route_readings`` (3, as in v2) consecutive readings outside the current
segment's [min, max] crosstrack (or further than ``start_tolerance_m`` before the start).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Mapping

from carma.environment.route.errors import RouteNotFound, RouteStateError, StartLocationError
from carma.environment.route.route import Route, RoutePosition

__all__ = [
    "RouteWorkerState",
    "RouteEventType",
    "RouteEventRecord",
    "RouteWorker",
    "TRANSITIONS",
    "next_state",
]


class RouteWorkerState(Enum):
    LOADING_ROUTES = 0
    ROUTE_SELECTION = 1
    WAITING_TO_START = 2
    FOLLOWING_ROUTE = 3


class RouteEventType(Enum):
    ROUTES_LOADED = 0
    ROUTE_SELECTED = 1
    ROUTE_STARTED = 2
    ROUTE_COMPLETED = 3
    LEFT_ROUTE = 4
    ROUTE_ABORTED = 5


_S, _E = RouteWorkerState, RouteEventType
TRANSITIONS: dict[tuple[RouteWorkerState, RouteEventType], RouteWorkerState] = {
    (_S.LOADING_ROUTES, _E.ROUTES_LOADED): _S.ROUTE_SELECTION,
    (_S.ROUTE_SELECTION, _E.ROUTE_SELECTED): _S.WAITING_TO_START,
    (_S.WAITING_TO_START, _E.ROUTE_SELECTED): _S.WAITING_TO_START,
    (_S.WAITING_TO_START, _E.ROUTE_STARTED): _S.FOLLOWING_ROUTE,
    (_S.WAITING_TO_START, _E.ROUTE_ABORTED): _S.ROUTE_SELECTION,
    (_S.FOLLOWING_ROUTE, _E.ROUTE_COMPLETED): _S.ROUTE_SELECTION,
    (_S.FOLLOWING_ROUTE, _E.LEFT_ROUTE): _S.WAITING_TO_START,
    (_S.FOLLOWING_ROUTE, _E.ROUTE_ABORTED): _S.ROUTE_SELECTION,
}
"""The whole state machine: (state, event) -> next state."""


def next_state(state: RouteWorkerState, event: RouteEventType) -> RouteWorkerState:
    """The state after ``event`` in ``state``; :class:`RouteStateError` if not allowed."""
    try:
        return TRANSITIONS[(state, event)]
    except KeyError:
        raise RouteStateError(f"route event {event.name} is not allowed in state {state.name}") from None


@dataclass(frozen=True, slots=True)
class RouteEventRecord:
    """A route event as published: what happened, on which route, where and when."""

    event: RouteEventType
    route_name: str
    time_s: float
    downtrack_m: float = math.nan
    description: str = ""


class RouteWorker:
    """Route selection and following, without any runtime (the route node wraps it).

    Every method that changes state returns the events it produced, in order.
    """

    def __init__(self, *, left_route_readings: int = 3, start_tolerance_m: float = 5.0,
                 end_tolerance_m: float = 1.0) -> None:
        if left_route_readings < 1:
            raise ValueError(f"left_route_readings must be >= 1, got {left_route_readings}")
        self.left_route_readings = int(left_route_readings)
        self.start_tolerance_m = float(start_tolerance_m)
        self.end_tolerance_m = float(end_tolerance_m)
        self.state = RouteWorkerState.LOADING_ROUTES
        self.routes: dict[str, Route] = {}
        self.active_route: Route | None = None
        self.position: RoutePosition | None = None
        self._out_of_bounds = 0

    # -- helpers -------------------------------------------------------------------
    def _fire(self, event: RouteEventType, now: float, description: str = "") -> RouteEventRecord:
        self.state = next_state(self.state, event)
        name = self.active_route.name if self.active_route is not None else ""
        dt = self.position.downtrack_m if self.position is not None else math.nan
        return RouteEventRecord(event, name, now, dt, description)

    @property
    def out_of_bounds_count(self) -> int:
        return self._out_of_bounds

    # -- requests ------------------------------------------------------------------
    def load(self, routes: Mapping[str, Route], now: float) -> list[RouteEventRecord]:
        """The route store is read: LOADING_ROUTES -> ROUTE_SELECTION."""
        if self.state is not RouteWorkerState.LOADING_ROUTES:
            raise RouteStateError(f"routes are already loaded (state {self.state.name})")
        self.routes = dict(routes)
        return [self._fire(RouteEventType.ROUTES_LOADED, now, f"{len(self.routes)} routes")]

    def available_routes(self) -> list[Route]:
        return [self.routes[name] for name in sorted(self.routes)]

    def select(self, name: str, now: float) -> list[RouteEventRecord]:
        """Make ``name`` the active route (allowed in ROUTE_SELECTION and WAITING_TO_START)."""
        if self.state not in (RouteWorkerState.ROUTE_SELECTION, RouteWorkerState.WAITING_TO_START):
            raise RouteStateError(f"cannot select a route in state {self.state.name}")
        route = self.routes.get(name)
        if route is None:
            known = ", ".join(sorted(self.routes)) or "none"
            raise RouteNotFound(f"no route named {name!r} (available: {known})")
        self.active_route = route
        self.position = None
        self._out_of_bounds = 0
        return [self._fire(RouteEventType.ROUTE_SELECTED, now)]

    def start(self, now: float) -> list[RouteEventRecord]:
        """Start following the active route: the last position must be on it."""
        if self.state is not RouteWorkerState.WAITING_TO_START:
            raise RouteStateError(f"cannot start a route in state {self.state.name}")
        pos, route = self.position, self.active_route
        if route is None:  # cannot happen in WAITING_TO_START; kept as a clear error
            raise RouteStateError("no active route")
        if pos is None:
            raise StartLocationError(f"route {route.name!r}: no host position received yet")
        if not pos.in_bounds:
            seg = route.segments[pos.segment_index]
            lo, hi = seg.bounds_at(pos.segment_downtrack_m)
            raise StartLocationError(
                f"route {route.name!r}: crosstrack {pos.crosstrack_m:.2f} m is outside "
                f"[{lo:.2f}, {hi:.2f}] m of segment {seg.index}"
            )
        if pos.downtrack_m < -self.start_tolerance_m:
            raise StartLocationError(
                f"route {route.name!r}: host is {-pos.downtrack_m:.1f} m before the start "
                f"(tolerance {self.start_tolerance_m:.1f} m)"
            )
        if pos.downtrack_m >= route.length_m - self.end_tolerance_m:
            raise StartLocationError(
                f"route {route.name!r}: host is at the end (downtrack {pos.downtrack_m:.1f} m "
                f"of {route.length_m:.1f} m)"
            )
        self._out_of_bounds = 0
        return [self._fire(RouteEventType.ROUTE_STARTED, now)]

    def abort(self, now: float) -> list[RouteEventRecord]:
        """Abandon the active route (WAITING_TO_START or FOLLOWING_ROUTE -> ROUTE_SELECTION)."""
        events = [self._fire(RouteEventType.ROUTE_ABORTED, now)]
        self.active_route = None
        self.position = None
        return events

    # -- position updates ----------------------------------------------------------
    def update(self, latitude_deg: float, longitude_deg: float, now: float) -> list[RouteEventRecord]:
        """Locate a host position on the active route and fire COMPLETED / LEFT_ROUTE."""
        route = self.active_route
        if route is None:
            self.position = None
            return []
        hint = self.position.segment_index if self.position is not None else None
        pos = route.locate(latitude_deg, longitude_deg, hint_segment=hint)
        self.position = pos
        if self.state is not RouteWorkerState.FOLLOWING_ROUTE:
            return []
        if pos.downtrack_m >= route.length_m - self.end_tolerance_m:
            events = [self._fire(RouteEventType.ROUTE_COMPLETED, now)]
            self.active_route = None
            return events
        outside = (not pos.in_bounds) or pos.downtrack_m < -self.start_tolerance_m
        self._out_of_bounds = self._out_of_bounds + 1 if outside else 0
        if self._out_of_bounds >= self.left_route_readings:
            seg = route.segments[pos.segment_index]
            lo, hi = seg.bounds_at(pos.segment_downtrack_m)
            description = (
                f"{self._out_of_bounds} consecutive readings out of bounds; crosstrack "
                f"{pos.crosstrack_m:.2f} m, bounds [{lo:.2f}, {hi:.2f}] m"
            )
            self._out_of_bounds = 0
            return [self._fire(RouteEventType.LEFT_ROUTE, now, description)]
        return []
