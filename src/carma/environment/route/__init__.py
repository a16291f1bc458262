"""Vehicle Environment.Route: route files, route space (downtrack/crosstrack), overrides
and the route worker.  The node is in :mod:`carma.environment.route.node`.

One owner: :class:`RouteStore` loads a directory once per process and shares its frozen
routes; the route node holds the one :class:`OverrideBook` of its vehicle and publishes
``active_route``, from which consumers build their view (:func:`route_from_active`,
:class:`ActiveRouteFollower`)."""

from carma.environment.route.active import (
    ActiveRoute,
    ActiveRouteFollower,
    OverrideBook,
    active_route_msg,
    override_from_msg,
    override_to_msg,
    route_from_active,
)
from carma.environment.route.checks import GeometryLimits, geometry_problems, position_problem
from carma.environment.route.errors import (
    OverrideError,
    RouteError,
    RouteFileError,
    RouteNotFound,
    RouteStateError,
    StartLocationError,
)
from carma.environment.route.files import (
    MAX_SPEED_LIMIT_MPS,
    MIN_WAYPOINT_SPACING_M,
    SPEED_UNITS_MPS,
    load_route_directory,
    load_route_file,
    load_route_text,
    load_shared_route_file,
)
from carma.environment.route.overrides import OverrideSet, OverrideType, RouteOverride
from carma.environment.route.route import (
    ROAD_TYPES,
    Route,
    RoutePosition,
    RouteSegment,
    SpeedLimitRange,
    Waypoint,
)
from carma.environment.route.store import DEFAULT_ROUTE_DIRECTORY, RouteStore
from carma.environment.route.worker import (
    TRANSITIONS,
    RouteEventRecord,
    RouteEventType,
    RouteWorker,
    RouteWorkerState,
    next_state,
)

__all__ = [
    "ActiveRoute",
    "ActiveRouteFollower",
    "DEFAULT_ROUTE_DIRECTORY",
    "OverrideBook",
    "RouteStore",
    "active_route_msg",
    "load_shared_route_file",
    "override_from_msg",
    "override_to_msg",
    "route_from_active",
    "GeometryLimits",
    "geometry_problems",
    "position_problem",
    "MAX_SPEED_LIMIT_MPS",
    "MIN_WAYPOINT_SPACING_M",
    "OverrideError",
    "OverrideSet",
    "OverrideType",
    "ROAD_TYPES",
    "Route",
    "RouteError",
    "RouteEventRecord",
    "RouteEventType",
    "RouteFileError",
    "RouteNotFound",
    "RouteOverride",
    "RoutePosition",
    "RouteSegment",
    "RouteStateError",
    "RouteWorker",
    "RouteWorkerState",
    "SPEED_UNITS_MPS",
    "SpeedLimitRange",
    "StartLocationError",
    "TRANSITIONS",
    "Waypoint",
    "load_route_directory",
    "load_route_file",
    "load_route_text",
    "next_state",
]
