"""What guidance knows of its host now, kept from its input topics.

:class:`HostView` holds the last HostState (speed and acceleration, kept while the speed
is invalid), the last RouteState, the route (the route node's ``active_route``: geometry and
the overrides in force -- the route node is the one owner of overrides -- or, in tests, a
route guidance was given by name), the roadway objects and the operator's speed limit
(``ui/speed_limit``); from these it derives the host's :class:`VehicleState` in route space.
No clock of its own: ``now`` is passed in.
"""

from __future__ import annotations

import math
from typing import Any

from carma.environment.route.active import ActiveRouteFollower
from carma.environment.route.errors import RouteError
from carma.guidance.host_path import WarnLog
from carma.guidance.messages import roadway_objects, vehicle_state
from carma.guidance.plugins.route import RouteView
from carma.guidance.plugins.services import HostPosition, RoadwayObject, SpeedLimitCommand, VehicleState
from carma.guidance.route_view import RouteAdapter

__all__ = ["HostView"]


class HostView:
    """The host, its route and its surroundings as guidance last heard of them.

    ``routes``: name -> route guidance can follow, given instead of the ``active_route``
    topic (tests, tools); None: the route is the active route the route node publishes.
    ``log`` gets one warning per problem (a route not in ``routes``, an active-route message
    that cannot be read).
    """

    def __init__(self, routes: dict[str, RouteView] | None, log: WarnLog) -> None:
        self.routes = routes
        self._log = log
        self._active = ActiveRouteFollower()
        self.route: RouteView | None = None
        self.route_name = ""
        self.route_state: Any = None
        self.speed_mps = 0.0
        self.accel_mps2 = 0.0
        self.speed_valid = False
        self.vehicle = VehicleState()
        self.objects: tuple[RoadwayObject, ...] = ()
        self.speed_limit: SpeedLimitCommand | None = None
        self.position: HostPosition | None = None  # the last valid fused WGS-84 fix

    def update(self, now: float, capabilities: Any) -> None:
        """Derive :attr:`vehicle` again (``capabilities``: the last SystemCapability, or None)."""
        self.vehicle = vehicle_state(now, self.route_state, self.speed_mps, self.accel_mps2, self.speed_valid,
                                     capabilities)

    def on_host_state(self, msg: Any, now: float, capabilities: Any) -> None:
        """A HostState: the speed (never negative) and acceleration when the speed is valid."""
        self.speed_valid = bool(msg.speed_valid)
        if msg.speed_valid:
            self.speed_mps = max(float(msg.speed_mps), 0.0)
            self.accel_mps2 = float(msg.accel_mps2)
        if msg.position_valid:
            self.position = HostPosition(float(msg.latitude_deg), float(msg.longitude_deg), float(msg.heading_deg), now)
        self.update(now, capabilities)

    def on_route_state(self, msg: Any, now: float, capabilities: Any) -> None:
        """A RouteState: where the host is on which route."""
        self.route_state = msg
        if self.routes is None:
            self.route_name = msg.route_name
        elif msg.route_name != self.route_name:
            self.route_name = msg.route_name
            self.route = self.routes.get(msg.route_name) if msg.route_name else None
            if msg.route_name and self.route is None:
                self._log.warn(f"route {msg.route_name!r} is not in guidance's route store; plug-ins see no route")
        self.update(now, capabilities)

    def on_obstacles(self, msg: Any) -> None:
        """A RoadwayObstacleList: the objects around the host in route space."""
        self.objects = roadway_objects(msg)

    def on_active_route(self, msg: Any) -> None:
        """An ActiveRoute: a new revision (route selected, overrides changed) gives a new view;
        the periodic re-send of the same revision changes nothing."""
        if self.routes is not None:
            return  # given routes (tests): the active-route topic is not the source
        try:
            changed = self._active.update(msg)
        except RouteError as exc:
            self.route = None
            self._log.warn(f"active route {msg.route_name!r} (revision {msg.revision}) not usable: {exc}")
            return
        if changed:
            active = self._active.active
            self.route = RouteAdapter(active) if active is not None else None

    def on_speed_limit(self, msg: Any, topic: str) -> bool:
        """An OperatorSpeedLimit on ``topic``: the operator's limit (active) or none (cleared).

        A message with a non-finite or negative speed or rate is dropped with one warning
        naming the topic and the field; the limit in force stays.  Returns whether the limit
        changed (guidance then asks for a replan)."""
        for name in ("speed_mps", "accel_mps2", "decel_mps2"):
            value = float(getattr(msg, name))
            if not (math.isfinite(value) and value >= 0.0):
                self._log.warn(f"{topic}: dropped an operator speed limit with {name} = {value!r} "
                               "(must be finite and >= 0); the limit in force stays")
                return False
        new = (SpeedLimitCommand(float(msg.speed_mps), float(msg.accel_mps2), float(msg.decel_mps2))
               if msg.active else None)
        changed = new != self.speed_limit
        self.speed_limit = new
        return changed
