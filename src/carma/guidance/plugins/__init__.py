"""The guidance plug-in API: the one module plug-in authors import.

A plug-in is a class deriving from :class:`StrategicPlugin` (fills trajectories when
the arbitrator asks) and/or :class:`TacticalPlugin` (plans a piece on request of
another plug-in).  It declares its parameters as a ``Params`` dataclass, which guidance
validates from its configuration and hands over as ``self.params``.  It receives a
:class:`PluginServices` locator giving it the route, roadway objects, vehicle state, the
mobility router, the conflict detector, the maneuver planner, operator instructions,
the operator's speed limit, pub/sub and replan requests, with no transport code.  The route answers span queries
(where the speed limit or lane layout changes), so plug-ins plan without sampling it.
It is registered under the :data:`ENTRY_POINT_GROUP` entry-point group and appears when
guidance restarts.  See docs/PLUGINS.md.

This module exports what a plug-in author uses and nothing else: the base classes and
responses, the services and the types they hand out, the plan vocabulary (trajectory,
maneuvers, the commands a complex maneuver computes and ``speed_loop_accel_mps2``, what
such a command makes the vehicle's speed loop do), the mobility types a handler sees
and returns, the entry-point group and the errors a plug-in raises or catches.  The
machinery behind it lives in its own modules: the manager (:mod:`.manager`), lifecycle
states (:mod:`.lifecycle`), deadlines (:mod:`.deadline`), the registry (:mod:`.registry`:
``BUILTIN_PLUGINS``, ``discover_plugins``, ``load_plugin_class``), parameter validation
(:mod:`.params`); the ACC law and executor commands live in guidance.

Example::

    from dataclasses import dataclass, field

    from carma.guidance.plugins import StrategicPlugin, PlanResponse, Dimension

    class HoldSpeedPlugin(StrategicPlugin):
        name = "HoldSpeed"

        @dataclass(frozen=True)
        class Params:
            margin_mps: float = field(default=0.0, metadata={"min": 0.0, "unit": "m/s"})

        def loop(self) -> None:
            self.set_available(self.services.route is not None)

        def plan_trajectory(self, trajectory, expected_entry_speed_mps):
            planner = self.services.maneuver_planner
            speed = max(expected_entry_speed_mps - self.params.margin_mps, 0.0)
            for start, end in trajectory.free_spans(Dimension.LONGITUDINAL):
                trajectory.add_maneuver(planner.steady_speed(start, end, speed, planner=self.name))
                break
            return PlanResponse()
"""

from __future__ import annotations

from carma.guidance.errors import ManeuverError, PluginError, TrajectoryError
from carma.guidance.maneuvers import (
    ComplexManeuver,
    Dimension,
    LaneChange,
    LaneKeeping,
    LateralManeuver,
    LongitudinalCommand,
    LongitudinalManeuver,
    ManeuverInputs,
    SlowDown,
    SpeedUp,
    SteadySpeed,
)
from carma.guidance.planner import ManeuverPlanner, VehicleLimits
from carma.guidance.conflict_detector import ConflictSpace
from carma.guidance.mobility_router import (
    MobilityAnswer,
    RequestDecision,
    RequestOutcome,
    ResponseReason,
)
from carma.guidance.plugins.api import NO_REQUESTS, PlanResponse, Plugin, StrategicPlugin, TacticalPlugin
from carma.guidance.plugins.route import LaneSpan, PiecewiseRoute, RouteView, SpeedLimitSpan
from carma.guidance.plugins.registry import ENTRY_POINT_GROUP
from carma.environment.v2x.http_link import HttpResponse, HttpResult
from carma.guidance.plugins.services import (
    AlertLevel,
    HostPosition,
    HttpClient,
    InstructionAction,
    InstructionType,
    PluginServices,
    PubSub,
    Publisher,
    RoadwayObject,
    SpeedLimitCommand,
    UiInstructions,
    VehicleState,
)
from carma.guidance.trajectory import Trajectory
from carma.core.vehicle import speed_loop_accel_mps2

__all__ = [
    # the vehicle's speed loop (what a speed command does)
    "speed_loop_accel_mps2",
    # base classes and responses
    "Plugin",
    "StrategicPlugin",
    "TacticalPlugin",
    "PlanResponse",
    "NO_REQUESTS",
    # services and what they hand out
    "PluginServices",
    "RouteView",
    "SpeedLimitSpan",
    "LaneSpan",
    "PiecewiseRoute",
    "VehicleState",
    "RoadwayObject",
    "SpeedLimitCommand",
    "UiInstructions",
    "InstructionType",
    "InstructionAction",
    "AlertLevel",
    "PubSub",
    "Publisher",
    "HostPosition",
    "HttpClient",
    "HttpResult",
    "HttpResponse",
    # plan vocabulary: trajectory, maneuvers, the planner that builds them within the limits
    "Trajectory",
    "Dimension",
    "ManeuverPlanner",
    "VehicleLimits",
    "LongitudinalManeuver",
    "SpeedUp",
    "SlowDown",
    "SteadySpeed",
    "LateralManeuver",
    "LaneKeeping",
    "LaneChange",
    "ComplexManeuver",
    "ManeuverInputs",
    "LongitudinalCommand",
    # mobility: what a handler sees and returns
    "ConflictSpace",
    "RequestDecision",
    "RequestOutcome",
    "MobilityAnswer",
    "ResponseReason",
    # packaging
    "ENTRY_POINT_GROUP",
    # errors
    "PluginError",
    "ManeuverError",
    "TrajectoryError",
]
