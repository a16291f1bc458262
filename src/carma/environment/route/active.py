"""The active route: the one override policy, and the route in force as a message.

* :class:`OverrideBook` is the policy (pure, no runtime): which route an override applies
  to, replacement by id, CANCEL, expiry.  The route node owns the only book of a vehicle.
* :class:`ActiveRoute` is an immutable snapshot: the selected route (a frozen, shared
  :class:`Route`), the overrides in force on it and a revision.  Its look-ups combine the
  route file's properties with the overrides (speed limit, advisories, closed lanes per
  downtrack; :mod:`carma.environment.route.overrides` says how).
* :func:`active_route_msg` / :func:`route_from_active` turn a snapshot into
  ``carma_msgs/ActiveRoute`` and back; in one process the store's shared route is reused,
  in another it is rebuilt from the message's geometry.  :class:`ActiveRouteFollower` is
  what a consumer node keeps (skips re-sent revisions, keeps the route across override
  changes).

Targeting (what the route node has always done):

* ``route_name`` empty: the active route; no active route: the override is dropped;
* ``route_name`` of a route in the store: that route, active or not (it is in force once
  that route is selected);
* ``route_name`` unknown: dropped;
* CANCEL removes the id from the targeted route, or from every route when none is targeted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

from carma import msgs
from carma.environment.route.errors import OverrideError, RouteError
from carma.environment.route.overrides import OverrideSet, OverrideType, RouteOverride
from carma.environment.route.route import Route, RoutePosition, RouteSegment, Waypoint
from carma.environment.route.store import RouteStore
from carma.msgs import carma_msgs

__all__ = [
    "ActiveRoute",
    "ActiveRouteFollower",
    "OverrideBook",
    "active_route_msg",
    "override_from_msg",
    "override_to_msg",
    "route_from_active",
    "waypoint_msgs",
]

CANCEL = carma_msgs.RouteOverride.CANCEL


def override_from_msg(msg: Any) -> RouteOverride:
    """carma_msgs/RouteOverride (not CANCEL) to a :class:`RouteOverride`; raises OverrideError."""
    speed = float(msg.speed_limit_mps)
    return RouteOverride(
        override_id=msg.id,
        kind=int(msg.type),
        start_downtrack_m=float(msg.start_downtrack_m),
        end_downtrack_m=float(msg.end_downtrack_m),
        expires_at_s=float(msg.expiry_s),
        speed_limit_mps=speed if speed > 0 else None,
        closed_lanes=frozenset(int(v) for v in msg.closed_lanes),
        message=msg.message,
        source=msg.source,
        route_name=msg.route_name,
    )


def override_to_msg(override: RouteOverride) -> Any:
    """A :class:`RouteOverride` as carma_msgs/RouteOverride (inverse of :func:`override_from_msg`)."""
    return carma_msgs.RouteOverride(
        id=override.override_id, type=int(override.kind), route_name=override.route_name,
        start_downtrack_m=override.start_downtrack_m, end_downtrack_m=override.end_downtrack_m,
        speed_limit_mps=0.0 if override.speed_limit_mps is None else override.speed_limit_mps,
        closed_lanes=sorted(override.closed_lanes), expiry_s=override.expires_at_s,
        source=override.source, message=override.message)


# -- the policy -----------------------------------------------------------------------
class OverrideBook:
    """The overrides one vehicle holds, per route of its store (the one override policy).

    Every method that changes the book returns the names of the routes whose overrides
    changed, so the caller knows whether the active route's did.
    """

    def __init__(self, route_names: Iterable[str]) -> None:
        self._sets: dict[str, OverrideSet] = {name: OverrideSet() for name in route_names}

    def targets(self, route_name: str, active_name: str | None) -> list[str]:
        """The routes an override for ``route_name`` applies to (see the module docstring)."""
        if route_name in self._sets:
            return [route_name]
        if route_name:
            return []
        return [active_name] if active_name is not None and active_name in self._sets else []

    def add(self, override: RouteOverride, active_name: str | None) -> list[str]:
        """Hold ``override`` (replacing one with the same id); raises :class:`OverrideError`
        when it applies to no route."""
        targets = self.targets(override.route_name, active_name)
        if not targets:
            reason = (f"no route {override.route_name!r}" if override.route_name else "no active route")
            raise OverrideError(f"override {override.override_id!r} dropped: {reason}")
        for name in targets:
            self._sets[name].add(override)
        return targets

    def cancel(self, override_id: str, route_name: str, active_name: str | None) -> list[str]:
        """Remove ``override_id`` from the targeted route, or from every route if none."""
        targets = self.targets(route_name, active_name) or list(self._sets)
        return [name for name in targets if self._sets[name].remove(override_id)]

    def expire(self, now: float) -> list[str]:
        """Drop every override expired at ``now``; the names of the routes that lost one.
        (The route node asks on every host state: routes holding nothing are skipped.)"""
        return [name for name, held in self._sets.items() if len(held) and held.expire(now)]

    def held(self, route_name: str, now: float | None = None) -> tuple[RouteOverride, ...]:
        """The overrides held for ``route_name`` (only those in force at ``now`` if given)."""
        held = self._sets.get(route_name)
        if held is None:
            return ()
        return tuple(o for o in held if o.in_force(now))


# -- the snapshot ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ActiveRoute:
    """The selected route with the overrides in force on it, at one revision.

    Geometry and the route file's properties come from :attr:`route` (shared, frozen);
    :meth:`speed_limit_at`, :meth:`closed_lanes_at` and :meth:`advisories_at` add the
    overrides.  ``now`` (seconds of the context clock) filters overrides past their expiry;
    None counts every held one.
    """

    route: Route
    overrides: tuple[RouteOverride, ...] = ()
    revision: int = 0
    route_directory: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.route, Route):
            raise RouteError(f"ActiveRoute needs a Route, got {type(self.route).__name__}")
        for o in self.overrides:
            if o.route_name and o.route_name != self.route.name:
                raise RouteError(f"override {o.override_id!r} is for route {o.route_name!r}, "
                                 f"not {self.route.name!r}")
        object.__setattr__(self, "overrides", tuple(self.overrides))
        object.__setattr__(self, "_set", OverrideSet(self.overrides, frozen=True))

    def __repr__(self) -> str:
        return (f"ActiveRoute({self.route.name!r}, revision {self.revision}, "
                f"{len(self.overrides)} overrides)")

    # -- the route ----------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.route.name

    @property
    def source(self) -> str:
        """The route file."""
        return self.route.source

    @property
    def length_m(self) -> float:
        return self.route.length_m

    @property
    def segments(self) -> tuple[RouteSegment, ...]:
        return self.route.segments

    def segment_at(self, downtrack_m: float) -> RouteSegment:
        return self.route.segment_at(downtrack_m)

    def locate(self, lat_deg: float, lon_deg: float, *, hint_segment: int | None = None) -> RoutePosition:
        return self.route.locate(lat_deg, lon_deg, hint_segment=hint_segment)

    def point_at(self, downtrack_m: float, crosstrack_m: float = 0.0) -> tuple[float, float]:
        """Latitude, longitude (deg) at a route-space position."""
        return self.route.point_at(downtrack_m, crosstrack_m)

    def heading_at(self, downtrack_m: float) -> float:
        return self.route.heading_at(downtrack_m)

    def lane_count_at(self, downtrack_m: float) -> int:
        return self.route.lane_count_at(downtrack_m)

    def lane_index_at(self, downtrack_m: float, crosstrack_m: float) -> int:
        return self.route.lane_index_at(downtrack_m, crosstrack_m)

    def is_algorithm_disabled_at(self, downtrack_m: float, algorithm: str) -> bool:
        return self.route.is_algorithm_disabled_at(downtrack_m, algorithm)

    def required_lane_at(self, downtrack_m: float) -> int | None:
        return self.route.required_lane_at(downtrack_m)

    def lane_center_crosstrack_at(self, downtrack_m: float, lane: int) -> float:
        return self.route.lane_center_crosstrack_at(downtrack_m, lane)

    def lane_end_m(self, downtrack_m: float, lane: int) -> float | None:
        return self.route.lane_end_m(downtrack_m, lane)

    # -- with the overrides ---------------------------------------------------------------
    def overrides_at(self, downtrack_m: float, now: float | None = None,
                     kinds: Iterable[OverrideType] | None = None) -> list[RouteOverride]:
        """Overrides covering ``downtrack_m`` and in force at ``now`` (optionally of ``kinds``)."""
        return self._set.covering(downtrack_m, now, kinds)  # type: ignore[attr-defined]

    def in_force(self, now: float | None) -> tuple[RouteOverride, ...]:
        """The overrides not expired at ``now``."""
        return tuple(o for o in self.overrides if o.in_force(now))

    def speed_limit_at(self, downtrack_m: float, now: float | None = None) -> float:
        """Speed limit (m/s): the segment's, lowered by every variable speed limit or advisory
        speed in force covering ``downtrack_m``."""
        static = self.route.segment_at(downtrack_m).speed_limit_mps
        return min(static, self._set.speed_cap_mps(downtrack_m, now))  # type: ignore[attr-defined]

    def closed_lanes_at(self, downtrack_m: float, now: float | None = None) -> frozenset[int]:
        """Lanes closed at ``downtrack_m``: the route file's plus every lane closure in force."""
        return (self.route.segment_at(downtrack_m).closed_lanes
                | self._set.closed_lanes(downtrack_m, now))  # type: ignore[attr-defined]

    def advisories_at(self, downtrack_m: float, now: float | None = None) -> list[RouteOverride]:
        """Advisories in force covering ``downtrack_m``."""
        return self.overrides_at(downtrack_m, now, (OverrideType.ADVISORY,))

    def speed_change_points_m(self, start_m: float, end_m: float, now: float | None = None) -> list[float]:
        """Downtracks in ``(start_m, end_m)`` where the speed limit may change: segment starts
        and the ends of speed overrides in force (sorted, unique)."""
        points = {seg.start_downtrack_m for seg in self.route.segments}
        for o in self.overrides:
            if (o.kind in (OverrideType.VARIABLE_SPEED_LIMIT, OverrideType.ADVISORY)
                    and o.speed_limit_mps is not None and o.in_force(now)):
                points.update((o.start_downtrack_m, o.end_downtrack_m))
        return sorted(p for p in points if start_m < p < end_m)


# -- as a message ---------------------------------------------------------------------
def _lane_or_none(value: int) -> int | None:
    return None if int(value) < 0 else int(value)


def waypoint_msgs(route: Route) -> list[Any]:
    """The route's waypoints as carma_msgs/ActiveRouteWaypoint (every route-file property)."""
    out = []
    for w in route.waypoints:
        out.append(carma_msgs.ActiveRouteWaypoint(
            latitude_deg=w.latitude_deg, longitude_deg=w.longitude_deg, altitude_m=w.altitude_m,
            speed_limit_mps=w.speed_limit_mps, minimum_speed_mps=w.minimum_speed_mps,
            lane_count=w.lane_count, lane_width_m=w.lane_width_m,
            min_crosstrack_m=w.min_crosstrack_m, max_crosstrack_m=w.max_crosstrack_m,
            road_type=w.road_type,
            required_lane=-1 if w.required_lane is None else w.required_lane,
            reference_lane=-1 if w.reference_lane is None else w.reference_lane,
            reference_lane_end=-1 if w.reference_lane_end is None else w.reference_lane_end,
            ending_lanes=sorted(w.ending_lanes), closed_lanes=sorted(w.closed_lanes),
            disabled_algorithms=sorted(w.disabled_algorithms), features=list(w.features),
            nearest_mile_marker=math.nan if w.nearest_mile_marker is None else w.nearest_mile_marker,
            label=w.label))
    return out


def _waypoints_from_msgs(items: list[Any]) -> list[Waypoint]:
    out = []
    for i, m in enumerate(items):
        marker = float(m.nearest_mile_marker)
        out.append(Waypoint(
            index=i, latitude_deg=float(m.latitude_deg), longitude_deg=float(m.longitude_deg),
            altitude_m=float(m.altitude_m), speed_limit_mps=float(m.speed_limit_mps),
            lane_count=int(m.lane_count), lane_width_m=float(m.lane_width_m),
            min_crosstrack_m=float(m.min_crosstrack_m), max_crosstrack_m=float(m.max_crosstrack_m),
            road_type=m.road_type, minimum_speed_mps=float(m.minimum_speed_mps),
            required_lane=_lane_or_none(m.required_lane), reference_lane=_lane_or_none(m.reference_lane),
            reference_lane_end=_lane_or_none(m.reference_lane_end),
            ending_lanes=frozenset(int(v) for v in m.ending_lanes),
            disabled_algorithms=frozenset(m.disabled_algorithms),
            closed_lanes=frozenset(int(v) for v in m.closed_lanes),
            features=tuple(m.features),
            nearest_mile_marker=None if math.isnan(marker) else marker,
            label=m.label))
    return out


def active_route_msg(active: ActiveRoute | None, stamp_s: float, revision: int = 0, *,
                     waypoints: list[Any] | None = None) -> Any:
    """carma_msgs/ActiveRoute for ``active`` (None: no route selected, at ``revision``).

    ``waypoints`` may pass :func:`waypoint_msgs` of the route computed once (the route node
    caches them per route)."""
    if active is None:
        return carma_msgs.ActiveRoute(header=msgs.header(stamp_s), revision=revision)
    route = active.route
    return carma_msgs.ActiveRoute(
        header=msgs.header(stamp_s), route_name=route.name, revision=active.revision,
        route_directory=active.route_directory, route_file=route.source,
        description=route.description,
        waypoints=waypoint_msgs(route) if waypoints is None else waypoints,
        overrides=[override_to_msg(o) for o in active.overrides])


def route_from_active(msg: Any, store: RouteStore | None = None) -> tuple[Route | None, ActiveRoute | None]:
    """The route and the overrides-in-force view that a carma_msgs/ActiveRoute describes;
    ``(None, None)`` when it selects no route.

    In the process that loaded the route store (``store``, else the shared store of
    ``msg.route_directory`` if this process has one) the store's shared route is returned,
    not rebuilt, when its name, file and waypoints match the message's; otherwise (another
    process) the route is rebuilt from the message's geometry.  Raises :class:`RouteError`
    naming the route for a message whose geometry or overrides are invalid."""
    if not msg.route_name:
        return None, None
    where = f"active_route {msg.route_name!r} revision {msg.revision}"
    try:
        waypoints = _waypoints_from_msgs(list(msg.waypoints))
        overrides = tuple(override_from_msg(o) for o in msg.overrides)
    except (OverrideError, ValueError, TypeError) as exc:
        raise RouteError(f"{where}: {exc}") from exc
    if store is None:
        store = RouteStore.existing(msg.route_directory) if msg.route_directory else None
    route = store.get(msg.route_name) if store is not None else None
    if route is None or route.source != msg.route_file or route.waypoints != tuple(waypoints):
        try:
            route = Route(msg.route_name, waypoints, description=msg.description,
                          source=msg.route_file).freeze()
        except RouteError as exc:
            raise RouteError(f"{where}: {exc}") from exc
    try:
        active = ActiveRoute(route, overrides, int(msg.revision), msg.route_directory)
    except RouteError as exc:
        raise RouteError(f"{where}: {exc}") from exc
    return route, active


class ActiveRouteFollower:
    """What a consumer of ``active_route`` keeps: the current route and overrides view.

    :meth:`update` skips a message with the revision already held (the periodic re-send)
    and keeps the same :class:`Route` object when only the overrides changed, so a consumer
    can rebuild what depends on geometry only when :attr:`route` changes identity.
    """

    def __init__(self, store: RouteStore | None = None) -> None:
        self.store = store
        self.route: Route | None = None
        self.active: ActiveRoute | None = None
        self.revision: int | None = None

    @property
    def route_name(self) -> str:
        return "" if self.route is None else self.route.name

    def update(self, msg: Any) -> bool:
        """Take an ActiveRoute message; True when the route or its overrides changed.

        Raises :class:`RouteError` (see :func:`route_from_active`); the view is then cleared."""
        if (self.revision is not None and int(msg.revision) == self.revision
                and msg.route_name == self.route_name):
            return False
        self.revision = int(msg.revision)
        try:
            route, active = route_from_active(msg, self.store)
        except RouteError:
            self.route = self.active = None
            raise
        if (route is not None and self.route is not None and route is not self.route
                and route.name == self.route.name and route.source == self.route.source
                and route.waypoints == self.route.waypoints):
            route = self.route  # rebuilt from another process's message: same geometry
            active = ActiveRoute(route, active.overrides, active.revision, active.route_directory)
        self.route, self.active = route, active
        return True
