"""Vehicle Environment.Route: route files, route space (downtrack/crosstrack), overrides
and the route worker.  The node is in :mod:`carma.environment.route.node`."""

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
from carma.environment.route.worker import (
    TRANSITIONS,
    RouteEventRecord,
    RouteEventType,
    RouteWorker,
    RouteWorkerState,
    next_state,
)

__all__ = [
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
