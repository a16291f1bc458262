"""The guidance plug-in API: the one module plug-in authors import.

A plug-in is a class deriving from :class:`StrategicPlugin` (fills trajectories when
the arbitrator asks) and/or :class:`TacticalPlugin` (plans a piece on request of
another plug-in).  It receives a :class:`PluginServices` locator giving it the route,
roadway objects, vehicle state, its parameters, the mobility router, the conflict
detector, the maneuver planner, operator instructions, pub/sub and replan requests,
with no transport code.  The route answers span queries (where the speed limit or
lane layout changes), so plug-ins plan without sampling it.  It is registered under the ``carma.guidance_plugins`` entry-point group (or in
:data:`BUILTIN_PLUGINS`) and appears when guidance restarts.  See docs/PLUGINS.md.

Example::

    from carma.guidance.plugins import StrategicPlugin, PlanResponse, Dimension

    class HoldSpeedPlugin(StrategicPlugin):
        name = "HoldSpeed"

        def loop(self) -> None:
            self.set_available(self.services.route is not None)

        def plan_trajectory(self, trajectory, expected_entry_speed_mps):
            planner = self.services.maneuver_planner
            for start, end in trajectory.free_spans(Dimension.LONGITUDINAL):
                trajectory.add_maneuver(planner.steady_speed(start, end, expected_entry_speed_mps,
                                                             planner=self.name))
                break
            return PlanResponse()
"""

from __future__ import annotations

from carma.guidance.errors import (
    GuidanceError,
    ManeuverError,
    PluginError,
    TrajectoryError,
)
from carma.guidance.maneuvers import (
    AccController,
    AccParams,
    ComplexManeuver,
    Dimension,
    LaneChange,
    LaneKeeping,
    LateralAction,
    LateralCommand,
    LateralManeuver,
    LongitudinalCommand,
    LongitudinalManeuver,
    ManeuverInputs,
    ManeuverPlanner,
    SlowDown,
    SpeedUp,
    SteadySpeed,
    VehicleLimits,
)
from carma.guidance.conflict_detector import ConflictSpace
from carma.guidance.mobility_router import (
    MobilityAnswer,
    RequestDecision,
    RequestOutcome,
    ResponseReason,
)
from carma.guidance.plugins.api import NO_REQUESTS, PlanResponse, Plugin, StrategicPlugin, TacticalPlugin
from carma.guidance.plugins.lifecycle import PluginEvent, PluginState
from carma.guidance.plugins.route import LaneSpan, PiecewiseRoute, RouteView, SpeedLimitSpan
from carma.guidance.plugins.registry import BUILTIN_PLUGINS, ENTRY_POINT_GROUP, discover_plugins, load_plugin_class
from carma.guidance.plugins.services import (
    AlertLevel,
    InstructionAction,
    InstructionType,
    PluginServices,
    PubSub,
    Publisher,
    RoadwayObject,
    UiInstructions,
    VehicleState,
)
from carma.guidance.trajectory import Trajectory

__all__ = [
    # base classes and responses
    "Plugin",
    "StrategicPlugin",
    "TacticalPlugin",
    "PlanResponse",
    "NO_REQUESTS",
    "PluginState",
    "PluginEvent",
    # services
    "PluginServices",
    "RouteView",
    "SpeedLimitSpan",
    "LaneSpan",
    "PiecewiseRoute",
    "VehicleState",
    "RoadwayObject",
    "UiInstructions",
    "InstructionType",
    "InstructionAction",
    "AlertLevel",
    "PubSub",
    "Publisher",
    # trajectory and maneuvers
    "Trajectory",
    "Dimension",
    "ManeuverPlanner",
    "VehicleLimits",
    "ManeuverInputs",
    "LongitudinalCommand",
    "LateralCommand",
    "LateralAction",
    "LongitudinalManeuver",
    "SpeedUp",
    "SlowDown",
    "SteadySpeed",
    "LateralManeuver",
    "LaneKeeping",
    "LaneChange",
    "ComplexManeuver",
    "AccController",
    "AccParams",
    # mobility
    "ConflictSpace",
    "RequestDecision",
    "RequestOutcome",
    "MobilityAnswer",
    "ResponseReason",
    # registry
    "ENTRY_POINT_GROUP",
    "BUILTIN_PLUGINS",
    "discover_plugins",
    "load_plugin_class",
    # errors
    "GuidanceError",
    "PluginError",
    "ManeuverError",
    "TrajectoryError",
]
