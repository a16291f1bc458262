"""The route node: ``route`` in ``/<vehicle>/environment``.

Subscribes ``host_state`` (carma_msgs/HostState) and ``route_overrides``
(carma_msgs/RouteOverride: the only subscriber; the one override policy is
:class:`~carma.environment.route.active.OverrideBook`); publishes ``route_state``
(carma_msgs/RouteState) for every host state, ``route_event`` (carma_msgs/RouteEvent) and
``active_route`` (carma_msgs/ActiveRoute: the selected route's geometry and the overrides in
force, whenever either changes, with ``revision`` + 1, and again every
``active_route_period_s`` for late joiners, as topics are not latched); serves
``get_available_routes``, ``set_active_route``, ``start_active_route`` and
``abort_active_route``.  The routes come from the process's shared
:class:`~carma.environment.route.store.RouteStore` of ``route_directory``; files that fail
to load are logged one line each and skipped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from carma import msgs
from carma.core.node import Node
from carma.environment.route.errors import (
    OverrideError,
    RouteError,
    RouteNotFound,
    RouteStateError,
    StartLocationError,
)
from carma.environment.route.active import (
    ActiveRoute,
    OverrideBook,
    active_route_msg,
    override_from_msg,
    waypoint_msgs,
)
from carma.environment.route.route import Route
from carma.environment.route.store import DEFAULT_ROUTE_DIRECTORY, RouteStore
from carma.environment.route.worker import RouteEventRecord, RouteEventType, RouteWorker, RouteWorkerState
from carma.msgs import carma_msgs, topics

__all__ = ["RouteNode", "DEFAULT_ROUTE_DIRECTORY", "override_from_msg"]


class RouteNode(Node):
    """Route selection, the route state machine and route-space position of the host."""

    @dataclass
    class Params:
        route_directory: str = field(default="", metadata={"help": "route store; empty: the shipped routes"})
        route_name: str = field(default="", metadata={"help": "route selected at start-up; empty: none"})
        auto_start: bool = field(default=False, metadata={"help": "start the selected route once the host is on it"})
        host_state_topic: str = field(default="", metadata={"help": "empty: the topic table's (carma.msgs.topics)"})
        left_route_readings: int = field(default=3, metadata={"min": 1})
        start_tolerance_m: float = field(default=5.0, metadata={"min": 0.0, "unit": "m"})
        end_tolerance_m: float = field(default=1.0, metadata={"min": 0.0, "unit": "m"})
        active_route_period_s: float = field(default=2.0, metadata={
            "min": 0.1, "unit": "s", "help": "re-send active_route this often (late joiners)"})

    def on_configure(self) -> None:
        p = self.params
        self.worker = RouteWorker(left_route_readings=p.left_route_readings,
                                  start_tolerance_m=p.start_tolerance_m,
                                  end_tolerance_m=p.end_tolerance_m)
        self._pending: list[RouteEventRecord] = []
        directory = Path(p.route_directory) if p.route_directory else DEFAULT_ROUTE_DIRECTORY
        self.store = RouteStore.shared(directory)
        for err in self.store.errors:
            self.log.warn(f"route file rejected: {err}")
        self.load_errors = list(self.store.errors)
        self.override_book = OverrideBook(self.store.routes)
        self.active: ActiveRoute | None = None
        self.active_revision = 0
        self._waypoint_msgs: dict[str, list] = {}
        self._pending += self.worker.load(self.store.routes, self.now())
        self.log.info(f"loaded {len(self.store.routes)} routes from {directory}")
        ns = self.vehicle_ns
        self.state_pub = self.create_publisher(carma_msgs.RouteState, topics.ROUTE_STATE.under(ns))
        self.event_pub = self.create_publisher(carma_msgs.RouteEvent, topics.ROUTE_EVENT.under(ns))
        self.active_pub = self.create_publisher(carma_msgs.ActiveRoute, topics.ACTIVE_ROUTE.under(ns))
        self._active_ready = False  # publishers deliver once the node is active
        self.create_subscription(carma_msgs.HostState, topics.resolve(topics.HOST_STATE, ns, p.host_state_topic),
                                 self.on_host_state)
        self.create_subscription(carma_msgs.RouteOverride, topics.ROUTE_OVERRIDES.under(ns), self.on_override)
        self.create_service(carma_msgs.GetAvailableRoutes, "get_available_routes", self.handle_get_available)
        self.create_service(carma_msgs.SetActiveRoute, "set_active_route", self.handle_set_active)
        self.create_service(carma_msgs.StartActiveRoute, "start_active_route", self.handle_start)
        self.create_service(carma_msgs.AbortActiveRoute, "abort_active_route", self.handle_abort)
        self.create_timer(p.active_route_period_s, self.publish_active)

    def on_activate(self) -> None:
        if self.params.route_name and self.worker.state is RouteWorkerState.ROUTE_SELECTION:
            try:
                self._pending += self.worker.select(self.params.route_name, self.now())
            except RouteError as exc:
                self.log.error(f"cannot select route from parameter route_name: {exc}")
        # Events raised while configuring go out now that the publishers deliver.
        self.call_later(0.0, self._flush)

    # -- events --------------------------------------------------------------------
    def _flush(self) -> None:
        pending, self._pending = self._pending, []
        self._active_ready = True
        self._emit(pending)
        if self.active is None:
            self.publish_active()  # "no route selected", for whoever waits on it

    def _publish_event(self, record: RouteEventRecord) -> None:
        self.log.info(f"route event {record.event.name} on {record.route_name or '-'}"
                      + (f": {record.description}" if record.description else ""))
        self.event_pub.publish(carma_msgs.RouteEvent(
            header=msgs.header(record.time_s), event=record.event.value,
            route_name=record.route_name, downtrack_m=record.downtrack_m,
            description=record.description))

    def _emit(self, records: list[RouteEventRecord]) -> None:
        for record in records:
            self._publish_event(record)
        if records:
            self._sync_active(reselected=any(r.event is RouteEventType.ROUTE_SELECTED for r in records))

    # -- the active route ------------------------------------------------------------
    def _sync_active(self, reselected: bool = False, overrides_changed: bool = False) -> None:
        """Make :attr:`active` follow the worker's route and the book; publish a change."""
        route: Route | None = self.worker.active_route
        current = self.active.route if self.active is not None else None
        if route is current and not reselected and not overrides_changed:
            return
        self.active_revision += 1
        self.active = None if route is None else ActiveRoute(
            route, self.override_book.held(route.name, self.now()), self.active_revision,
            str(self.store.directory))
        if self._active_ready:
            self.publish_active()

    def publish_active(self) -> None:
        """Send ``active_route`` (on change and every ``active_route_period_s``)."""
        active = self.active
        waypoints = None
        if active is not None:
            waypoints = self._waypoint_msgs.get(active.route.name)
            if waypoints is None:
                waypoints = self._waypoint_msgs[active.route.name] = waypoint_msgs(active.route)
        self.active_pub.publish(active_route_msg(active, self.now(), self.active_revision,
                                                 waypoints=waypoints))

    # -- inputs --------------------------------------------------------------------
    def on_host_state(self, msg) -> None:
        now = self.now()
        if msg.position_valid and math.isfinite(msg.latitude_deg) and math.isfinite(msg.longitude_deg):
            self._emit(self.worker.update(msg.latitude_deg, msg.longitude_deg, now))
            if self.worker.active_route is not None:
                expired = self.override_book.expire(now)
                if self.worker.active_route.name in expired:
                    self._sync_active(overrides_changed=True)
            if (self.params.auto_start and self.worker.state is RouteWorkerState.WAITING_TO_START
                    and self.worker.position is not None):
                try:
                    self._emit(self.worker.start(now))
                except StartLocationError:
                    pass  # not on the route yet
        self.state_pub.publish(self.route_state(msg.header.stamp))

    def on_override(self, msg) -> None:
        active = self.worker.active_route
        active_name = active.name if active is not None else None
        if int(msg.type) == carma_msgs.RouteOverride.CANCEL:
            changed = self.override_book.cancel(msg.id, msg.route_name, active_name)
        else:
            if not self.override_book.targets(msg.route_name, active_name):
                self.log.warn(f"override {msg.id!r} dropped: "
                              + (f"no route {msg.route_name!r}" if msg.route_name else "no active route"))
                return
            try:
                changed = self.override_book.add(override_from_msg(msg), active_name)
            except OverrideError as exc:
                self.log.warn(f"override rejected: {exc}")
                return
        if active_name is not None and active_name in changed:
            self._sync_active(overrides_changed=True)

    # -- state ---------------------------------------------------------------------
    def route_state(self, stamp=None):
        """The current carma_msgs/RouteState."""
        now = self.now()
        worker = self.worker
        out = carma_msgs.RouteState(header=msgs.header(now), state=worker.state.value)
        if stamp is not None:
            out.header.stamp = stamp  # the host state this position was computed from
        route, pos = worker.active_route, worker.position
        if route is None:
            return out
        out.route_name = route.name
        out.route_length_m = route.length_m
        if pos is None:
            return out
        seg = route.segments[pos.segment_index]
        out.position_valid = True
        out.downtrack_m = pos.downtrack_m
        out.crosstrack_m = pos.crosstrack_m
        out.segment_index = pos.segment_index
        out.segment_downtrack_m = pos.segment_downtrack_m
        out.lane_index = pos.lane_index
        out.lane_count = seg.lane_count
        out.lane_width_m = seg.lane_width_m
        out.required_lane = -1 if seg.required_lane is None else seg.required_lane
        out.in_bounds = pos.in_bounds
        active = self.active
        out.speed_limit_mps = active.speed_limit_at(pos.downtrack_m, now)
        out.minimum_speed_mps = seg.minimum_speed_mps
        out.road_type = seg.road_type
        out.disabled_algorithms = sorted(seg.disabled_algorithms)
        out.closed_lanes = sorted(active.closed_lanes_at(pos.downtrack_m, now))
        return out

    # -- services ------------------------------------------------------------------
    def handle_get_available(self, request):
        infos = []
        for route in self.worker.available_routes():
            first, last = route.waypoints[0], route.waypoints[-1]
            infos.append(carma_msgs.RouteInfo(
                name=route.name, description=route.description, length_m=route.length_m,
                waypoint_count=len(route.waypoints),
                start_latitude_deg=first.latitude_deg, start_longitude_deg=first.longitude_deg,
                end_latitude_deg=last.latitude_deg, end_longitude_deg=last.longitude_deg))
        return carma_msgs.GetAvailableRoutes.Response(routes=infos)

    def handle_set_active(self, request):
        R = carma_msgs.SetActiveRoute.Response
        try:
            self._emit(self.worker.select(request.route_name, self.now()))
        except RouteNotFound as exc:
            return R(error_status=R.NO_ROUTE, message=str(exc))
        except RouteStateError as exc:
            return R(error_status=R.INVALID_STATE, message=str(exc))
        return R(error_status=R.NO_ERROR, message=f"route {request.route_name!r} selected")

    def handle_start(self, request):
        R = carma_msgs.StartActiveRoute.Response
        state = self.worker.state
        if state is RouteWorkerState.FOLLOWING_ROUTE:
            return R(error_status=R.ALREADY_FOLLOWING, message="already following a route")
        if state is not RouteWorkerState.WAITING_TO_START:
            return R(error_status=R.NO_ACTIVE_ROUTE, message=f"no route selected (state {state.name})")
        try:
            self._emit(self.worker.start(self.now()))
        except StartLocationError as exc:
            return R(error_status=R.INVALID_STARTING_LOCATION, message=str(exc))
        return R(error_status=R.NO_ERROR, message="route started")

    def handle_abort(self, request):
        R = carma_msgs.AbortActiveRoute.Response
        try:
            self._emit(self.worker.abort(self.now()))
        except RouteStateError as exc:
            return R(error_status=R.NO_ACTIVE_ROUTE, message=str(exc))
        return R(error_status=R.NO_ERROR, message="route aborted")
