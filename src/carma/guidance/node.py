"""The guidance node: ``guidance`` in ``/<vehicle>/guidance``.

Wires the pure guidance components to topics and services:

Subscribes
    ``/<veh>/environment/host_state`` (HostState), ``.../route_state`` (RouteState),
    ``.../route_event`` (RouteEvent), ``.../roadway_obstacles`` (RoadwayObstacleList),
    ``.../route_overrides`` (RouteOverride), ``/<veh>/system_alert`` (SystemAlert),
    ``/<veh>/drivers/controller/robot_status`` (RobotStatus),
    ``/<veh>/interface_manager/capabilities`` (SystemCapability), and the Message node's
    ``.../mobility_{request,response,path,operation}_inbound`` (Mobility*), routed by the
    mobility router.
Publishes
    ``state`` (GuidanceState), ``plan`` (TrajectoryPlan), ``safety_intervention``
    (SafetyIntervention, on every level change of the forward-collision guard), ``/<veh>/system_alert``,
    ``/<veh>/ui/instructions`` (UiInstruction), and the controller commands: SpeedAccel on
    the ``.../cmd`` topic of the ``lon_controller`` driver and LateralControl on that of
    the ``lat_controller`` driver, both asked of the interface manager
    (defaults ``/<veh>/drivers/controller/cmd`` and ``/<veh>/drivers/steering/cmd``);
    ``.../environment/mobility_{request,response,path,operation}_outbound`` (the router's
    requests, answers, host path and operations; the Message node fills hostBSMId).
Serves
    ``engage`` (SetGuidanceEngaged), ``set_plugin_activation`` (SetPluginActivation),
    ``get_plugins`` (GetPlugins).
Calls
    ``/<veh>/interface_manager/get_drivers_with_capability`` and the controller's
    ``enable_robotic`` (SetEnableRobotic).

Event sources of the guidance state machine: DRIVERS_READY alert -> FOUND_DRIVERS;
engage service -> ACTIVATE / DISENGAGE; robot_status robot_enabled (armed) rising -> START_ROUTE,
driver_override or robot_enabled falling -> ROBOT_DISABLED; route_event ROUTE_COMPLETED ->
FINISH_ROUTE, LEFT_ROUTE -> LEFT_ROUTE, ROUTE_ABORTED -> DISENGAGE; FATAL alert -> PANIC;
SHUTDOWN alert -> SHUTDOWN.  The interface manager re-announces its readiness every
``state_alert_period_s``, so guidance started after the first DRIVERS_READY still finds
the drivers (or set ``drivers_ready_at_start`` without an interface manager).

Safety (docs/SAFETY.md): every longitudinal command, and the lack of one while ENGAGED, goes
through the forward-collision guard (:mod:`carma.guidance.safety`) before it is published;
BRAKE and EMERGENCY_STOP raise a WARNING and ask the operator to take control, an emergency
stop or a collision disengages.  Without a SystemCapability report (and without
``drivers_ready_at_start``), or without forward sensing, position or longitudinal control,
guidance does not engage (``engage_blocker``); losing one while engaged slows down, asks for
take-over and disengages after ``capability_fault_disengage_s``.

Replans: when 75 % of the trajectory is consumed (tracking), when a plug-in's delayed
replan falls due, and when a plug-in calls ``services.request_replan`` (at most once
per ``plugin_replan_min_interval_s``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from carma import msgs
from carma.core.node import Node
from carma.core.vehicle import VehicleCharacteristics
from carma.environment.route.errors import RouteError
from carma.environment.route.files import load_route_directory
from carma.environment.route.node import DEFAULT_ROUTE_DIRECTORY, override_from_msg
from carma.guidance.arbitrator import Arbitrator, ArbitratorEvent, ArbitratorState, PlanResult
from carma.guidance.conflict_detector import ConflictDetector, RoutePath
from carma.guidance.errors import GuidanceError, PlanningError
from carma.guidance.executor import ExecutorOutput, TrajectoryExecutor
from carma.guidance.maneuvers import (
    AccController,
    ComplexManeuver,
    Dimension,
    LaneChange,
    LateralAction,
    LateralCommand,
    LongitudinalCommand,
    ManeuverInputs,
    ManeuverPlanner,
)
from carma.guidance.mobility_router import (
    CarmaMobilityMessages,
    MobilityOutbox,
    MobilityRouter,
    MobilityRouterConfig,
)
from carma.guidance.params import GuidanceParams
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.plugins.registry import discover_plugins
from carma.guidance.plugins.route import RouteView
from carma.guidance.plugins.services import (
    AlertLevel,
    InstructionAction,
    InstructionType,
    PluginServices,
    RoadwayObject,
    VehicleState,
)
from carma.guidance.route_view import RouteAdapter, RouteConversionError, as_route_view
from carma.guidance.safety import (
    ForwardCollisionGuard,
    GuardDecision,
    GuardInput,
    GuardObject,
    InterventionLevel,
)
from carma.guidance.state_machine import (
    GuidanceAction,
    GuidanceEvent,
    GuidanceState,
    GuidanceStateMachine,
    GuidanceTransition,
)
from carma.guidance.tracking import TrackingEvent, TrajectoryTracker
from carma.guidance.trajectory import Trajectory
from carma.msgs import carma_msgs

__all__ = ["GuidanceNode", "trajectory_plan_msg", "planned_crosstrack_m", "MOBILITY_KINDS"]

#: Mobility message kinds and types, as the Message node names its topics
#: (``/<veh>/environment/mobility_<kind>_inbound`` and ``..._outbound``).
MOBILITY_KINDS: tuple[tuple[str, Any], ...] = (
    ("request", carma_msgs.MobilityRequest),
    ("response", carma_msgs.MobilityResponse),
    ("path", carma_msgs.MobilityPath),
    ("operation", carma_msgs.MobilityOperation),
)

#: At most this many 0.1 s points of the host plan are shared with the mobility router (60 s).
HOST_PLAN_MAX_POINTS = 600
#: The shared host path is predicted again at most this often [s].
HOST_PATH_MIN_REFRESH_S = 0.5

_STATE_CODES = {
    GuidanceState.STARTUP: 0,
    GuidanceState.DRIVERS_READY: 1,
    GuidanceState.ACTIVE: 2,
    GuidanceState.ENGAGED: 3,
    GuidanceState.INACTIVE: 4,
    GuidanceState.SHUTDOWN: 5,
}

_TRACKING_TO_ARBITRATOR = {
    TrackingEvent.COMPLETION: ArbitratorEvent.TRAJECTORY_COMPLETION_ALERT,
    TrackingEvent.COMPLEX_COMPLETION: ArbitratorEvent.COMPLEX_TRAJECTORY_COMPLETION_ALERT,
    TrackingEvent.FAILED: ArbitratorEvent.TRAJECTORY_FAILED_EXECUTION,
}


def trajectory_plan_msg(trajectory: Trajectory, result: PlanResult, now: float, route_name: str,
                        entry_speed_mps: float, reason: str, planning_time_s: float, queued: bool) -> Any:
    """A ``carma_msgs/TrajectoryPlan`` describing ``trajectory``."""
    nan = math.nan
    items = []
    for m in trajectory.maneuvers():
        if isinstance(m, ComplexManeuver):
            items.append(carma_msgs.ManeuverPlan(
                dimension=carma_msgs.ManeuverPlan.COMPLEX, kind=m.kind, planner=m.planner,
                start_dist_m=m.start_dist_m, end_dist_m=m.end_dist_m, start_speed_mps=m.start_speed_mps,
                end_speed_mps=nan, start_lane=m.lane_index, end_lane=m.lane_index))
        elif m.dimension is Dimension.LONGITUDINAL:
            items.append(carma_msgs.ManeuverPlan(
                dimension=carma_msgs.ManeuverPlan.LONGITUDINAL, kind=m.kind, planner=m.planner,
                start_dist_m=m.start_dist_m, end_dist_m=m.end_dist_m,
                start_speed_mps=m.start_speed_mps, end_speed_mps=m.end_speed_mps,  # type: ignore[attr-defined]
                start_lane=-1, end_lane=-1))
        else:
            items.append(carma_msgs.ManeuverPlan(
                dimension=carma_msgs.ManeuverPlan.LATERAL, kind=m.kind, planner=m.planner,
                start_dist_m=m.start_dist_m, end_dist_m=m.end_dist_m, start_speed_mps=nan, end_speed_mps=nan,
                start_lane=m.start_lane, end_lane=m.end_lane))  # type: ignore[attr-defined]
    return carma_msgs.TrajectoryPlan(
        header=msgs.header(now), route_name=route_name, start_dist_m=trajectory.start_dist_m,
        end_dist_m=trajectory.end_dist_m, entry_speed_mps=entry_speed_mps, reason=reason,
        attempts=result.attempts, planning_time_s=planning_time_s, queued=queued,
        planners=list(result.planners), maneuvers=items)


class _NodeUi:
    def __init__(self, node: GuidanceNode, source: str) -> None:
        self._node = node
        self._source = source

    def instruct(self, text: str, kind: InstructionType = InstructionType.INFO,
                 action: InstructionAction = InstructionAction.NONE) -> None:
        self._node.instruct(text, kind, action, source=self._source)


class _NodePublisher:
    def __init__(self, publisher: Any) -> None:
        self._publisher = publisher

    def publish(self, msg: Any) -> None:
        self._publisher.publish(msg)


class _NodePubSub:
    """Plug-in pub/sub over the guidance node (names resolve under /<veh>/guidance)."""

    def __init__(self, node: GuidanceNode, plugin: str) -> None:
        self._node = node
        self._plugin = plugin

    def publisher(self, msg_type: type, topic: str) -> _NodePublisher:
        return _NodePublisher(self._node.create_publisher(msg_type, topic))

    def subscribe(self, msg_type: type, topic: str, callback: Callable[[Any], None]) -> None:
        node, plugin = self._node, self._plugin

        def guarded(msg: Any) -> None:
            try:
                callback(msg)
            except Exception as exc:  # plug-in code must not break the node
                node.log.error(f"plug-in {plugin}: subscription callback on {topic} raised {exc!r}")

        node.create_subscription(msg_type, topic, guarded)


class _PluginLog:
    def __init__(self, node: GuidanceNode, plugin: str) -> None:
        self._log = node.log
        self._prefix = f"[{plugin}] "

    def debug(self, msg: str) -> None:
        self._log.debug(self._prefix + msg)

    def info(self, msg: str) -> None:
        self._log.info(self._prefix + msg)

    def warning(self, msg: str) -> None:
        self._log.warn(self._prefix + msg)

    warn = warning

    def error(self, msg: str) -> None:
        self._log.error(self._prefix + msg)


class GuidanceNode(Node):
    """Guidance: state machine, plug-ins, arbitrator, executor and tracking on topics.

    Extra constructor arguments (through ``Context.add_node(..., mobility_router=...)``):
    ``mobility_router`` and ``conflict_detector`` objects to hand to plug-ins; by
    default a :class:`ConflictDetector` is created, and a :class:`MobilityRouter` on the
    Message node's mobility topics (unless ``mobility_enabled`` is false).
    ``timer`` is the monotonic timer used for planning budgets (``time.perf_counter``).
    ``routes`` (name -> route object) replaces loading the route store, for simulations
    that already hold the routes: route-package ``Route`` objects (wrapped in a
    :class:`RouteAdapter`) or objects implementing the whole ``RouteView``.
    ``vehicle`` (VehicleCharacteristics, default the shipped car) is where every unset
    limit comes from; a configured limit above the vehicle's is a ConfigError.
    """

    Params = GuidanceParams

    def __init__(self, context: Any, name: str = "guidance", namespace: str = "/", params: Any = None, *,
                 mobility_router: Any = None, conflict_detector: Any = None,
                 timer: Callable[[], float] = time.perf_counter, routes: dict[str, RouteView] | None = None,
                 vehicle: VehicleCharacteristics | None = None, **kwargs: Any) -> None:
        super().__init__(context, name, namespace, params, **kwargs)
        self.characteristics = vehicle if vehicle is not None else VehicleCharacteristics()
        # every unset limit from the vehicle; one above it is refused here, at load time
        self.params = self.params.with_vehicle(self.characteristics, kwargs.get("params_source") or self.fqn,
                                               kwargs.get("params_origins"), kwargs.get("params_prefix") or "")
        self._mobility_router = mobility_router
        self._conflict_detector = conflict_detector
        self._timer = timer
        self._given_routes = routes
        # where plugin_params sits in the configuration: plug-in parameter errors name the layer
        self._plugin_params_at = (kwargs.get("params_origins"),
                                  ".".join(filter(None, (kwargs.get("params_prefix"), "plugin_params"))))

    # ------------------------------------------------------------------ setup
    def on_configure(self) -> None:
        p: GuidanceParams = self.params
        parts = [s for s in self.namespace.split("/") if s]
        self.vehicle_id = parts[0] if parts else "vehicle"
        base = f"/{self.vehicle_id}"
        self.base = base
        self.state_machine = GuidanceStateMachine()
        self.state_machine.add_listener(self._on_transition)
        self.maneuver_planner = ManeuverPlanner(p.vehicle_limits(self.characteristics))
        self.executor = TrajectoryExecutor(AccController(p.acc_params()),
                                           command_limits=(p.accel_limit_mps2, p.decel_limit_mps2))
        self.guard = ForwardCollisionGuard(p.guard_params(self.characteristics))
        self.last_decision: GuardDecision | None = None
        self.safety_interventions = 0
        self.planning_failures = 0
        self.takeover_requested = False
        self.collision_blocker = ""
        # capabilities: unknown until the interface manager reports (present if drivers_ready_at_start)
        self.capabilities: Any = None
        self.capability_fault_since_s: float | None = None
        self.capability_fault = ""
        self._lateral_takeover_sent = False
        self.tracker = TrajectoryTracker(p.tracking_params())
        self.static_id = p.static_id or self.vehicle_id
        self.conflict_detector = self._conflict_detector or ConflictDetector()
        self.route: RouteView | None = None
        self.route_name = ""
        raw_routes = dict(self._given_routes) if self._given_routes is not None else self._load_routes(p.route_directory)
        self.routes: dict[str, RouteView] = {name: as_route_view(r) for name, r in raw_routes.items()}
        self._replan_request: tuple[str, str] | None = None
        self._last_requested_replan_s = -math.inf
        self.mobility_router = self._mobility_router
        if self.mobility_router is None and p.mobility_enabled:
            self.mobility_router = self._make_mobility_router(f"{base}/environment")
        self.route_state: Any = None
        self.host_speed_mps = 0.0
        self.host_accel_mps2 = 0.0
        self.host_speed_valid = False
        self.vehicle = VehicleState()
        self.objects: tuple[RoadwayObject, ...] = ()
        self.robot_active = False
        self.message = ""
        self.last_output: ExecutorOutput | None = None
        self.last_plan: PlanResult | None = None
        self.replan_at_s: float | None = None
        self._shared_path: RoutePath | None = None  # the host path last given to the router
        self._shared_at_s = -math.inf
        self.plan_count = 0
        self.last_plan_time_s: float | None = None

        # Outputs first: loading plug-ins may already raise alerts.
        self.state_pub = self.create_publisher(carma_msgs.GuidanceState, "state")
        self.plan_pub = self.create_publisher(carma_msgs.TrajectoryPlan, "plan")
        self.alert_pub = self.create_publisher(carma_msgs.SystemAlert, f"{base}/system_alert")
        self.ui_pub = self.create_publisher(carma_msgs.UiInstruction, f"{base}/ui/instructions")
        self.intervention_pub = self.create_publisher(carma_msgs.SafetyIntervention, "safety_intervention")
        # Wall-time budgets are the real-time contract; on a simulated clock a loaded machine
        # must not change the run, so budgets there are sim_budget_scale times longer.
        scale = p.sim_budget_scale if self.context.simulated_time else 1.0
        self.plugin_manager = PluginManager(self._services_for, self._plugin_alert,
                                            required=p.required_plugins, default_active=p.default_plugin_active,
                                            budget_scale=scale, params_origins=self._plugin_params_at[0],
                                            params_prefix=self._plugin_params_at[1])
        table = discover_plugins()
        table.update(p.extra_plugins)
        self.plugin_manager.load(p.plugins or None, table)
        self.arbitrator = Arbitrator(self.plugin_manager, p.arbitrator_params(), self._timer,
                                     lane_count_at=self._lane_count_at)
        if p.conflict_handler and p.conflict_handler not in self.plugin_manager.names():
            self.log.warn(f"conflict handler plug-in {p.conflict_handler!r} is not loaded; conflicts go unhandled")

        env = f"{base}/environment"
        self.create_subscription(carma_msgs.HostState, f"{env}/host_state", self._on_host_state)
        self.create_subscription(carma_msgs.RouteState, f"{env}/route_state", self._on_route_state)
        self.create_subscription(carma_msgs.RouteEvent, f"{env}/route_event", self._on_route_event)
        self.create_subscription(carma_msgs.RoadwayObstacleList, f"{env}/roadway_obstacles", self._on_obstacles)
        self.create_subscription(carma_msgs.RouteOverride, f"{env}/route_overrides", self._on_route_override)
        self.create_subscription(carma_msgs.SystemAlert, f"{base}/system_alert", self._on_system_alert)
        self.create_subscription(carma_msgs.RobotStatus, f"{base}/drivers/controller/robot_status",
                                 self._on_robot_status)
        self.create_subscription(carma_msgs.SystemCapability, f"{base}/interface_manager/capabilities",
                                 self._on_capabilities)
        self.lon_topic = f"{base}/drivers/controller/cmd"
        self.lat_topic = f"{base}/drivers/steering/cmd"
        self.enable_service = f"{base}/drivers/controller/enable_robotic"
        self.lon_pub = self.create_publisher(carma_msgs.SpeedAccel, self.lon_topic)
        self.lat_pub = self.create_publisher(carma_msgs.LateralControl, self.lat_topic)
        self.capability_client = self.create_client(
            carma_msgs.GetDriversWithCapability, f"{base}/interface_manager/get_drivers_with_capability")
        self.enable_client = self.create_client(carma_msgs.SetEnableRobotic, self.enable_service)
        self.create_service(carma_msgs.SetGuidanceEngaged, "engage", self._handle_engage)
        self.create_service(carma_msgs.SetPluginActivation, "set_plugin_activation", self._handle_activation)
        self.create_service(carma_msgs.GetPlugins, "get_plugins", self._handle_get_plugins)
        self.create_timer(1.0 / p.executor_rate_hz, self.tick)
        self.create_timer(p.state_period_s, self.publish_state)

    def on_activate(self) -> None:
        if self.params.drivers_ready_at_start:
            self.state_machine.handle(GuidanceEvent.FOUND_DRIVERS)
        self.publish_state()

    def on_shutdown(self) -> None:
        if self.state_machine.state is not GuidanceState.SHUTDOWN:
            self.state_machine.handle(GuidanceEvent.SHUTDOWN)
        self.plugin_manager.terminate_all()

    def _load_routes(self, directory: str) -> dict[str, Any]:
        path = Path(directory) if directory else DEFAULT_ROUTE_DIRECTORY
        try:
            routes, errors = load_route_directory(path)
        except RouteError as exc:  # a missing store leaves guidance without route geometry
            self.log.warn(f"route store {path} not loaded: {exc}")
            return {}
        for err in errors:
            self.log.warn(f"route file rejected: {err}")
        return dict(routes)

    # ------------------------------------------------------------------ plug-in services
    def _services_for(self, name: str) -> PluginServices:
        return PluginServices(
            name=name,
            params=dict(self.params.plugin_params.get(name, {})),
            clock=self.now,
            route_provider=lambda: self.route,
            vehicle_state_provider=lambda: self.vehicle,
            roadway_provider=lambda: self.objects,
            maneuver_planner=self.maneuver_planner,
            mobility_router=self.mobility_router,
            conflict_detector=self.conflict_detector,
            ui=_NodeUi(self, f"{self.fqn}/{name}"),
            pubsub=_NodePubSub(self, name),
            tactical_lookup=lambda other: self.plugin_manager.tactical(other),
            alert=lambda level, text: self.raise_alert(int(level), f"{name}: {text}"),
            replan_requester=lambda reason: self._request_replan(name, reason),
            log=_PluginLog(self, name),
        )

    def _request_replan(self, plugin: str, reason: str) -> None:
        if self.state_machine.state is GuidanceState.ENGAGED:
            self._replan_request = (plugin, str(reason))

    # ------------------------------------------------------------------ mobility
    def _make_mobility_router(self, env: str) -> MobilityRouter:
        p: GuidanceParams = self.params
        pubs = {kind: self.create_publisher(msg_type, f"{env}/mobility_{kind}_outbound")
                for kind, msg_type in MOBILITY_KINDS}
        outbox = MobilityOutbox(pubs["request"].publish, pubs["response"].publish, pubs["path"].publish,
                                pubs["operation"].publish)
        # host_bsm_id "" lets the Message node fill hostBSMId with the BSM id it is using now.
        config = MobilityRouterConfig(host_static_id=self.static_id, host_bsm_id="",
                                      request_timeout_s=p.mobility_request_timeout_s,
                                      path_period_s=p.host_path_period_s)
        router = MobilityRouter(config, outbox, CarmaMobilityMessages(), self.conflict_detector,
                                to_route_space=self._to_route_space, to_ecef=self._to_ecef, rng=self.rng,
                                on_handler_error=self._on_mobility_handler_error)
        handlers = {"request": router.handle_request, "response": router.handle_response,
                    "path": router.handle_path, "operation": router.handle_operation}
        for kind, msg_type in MOBILITY_KINDS:
            self.create_subscription(msg_type, f"{env}/mobility_{kind}_inbound",
                                     self._mobility_inbound(kind, handlers[kind]))
        return router

    def _mobility_inbound(self, kind: str, handle: Callable[[Any, float], Any]) -> Callable[[Any], None]:
        def on_message(msg: Any) -> None:
            try:
                handle(msg, self.now())
            except Exception as exc:  # a malformed message must not break guidance
                sender = getattr(getattr(msg, "m_header", None), "sender_id", "?")
                self.log.warn(f"mobility {kind} from {sender} dropped: {exc}")

        return on_message

    def _on_mobility_handler_error(self, strategy: str, exc: Exception) -> None:
        self.log.error(f"mobility handler for {strategy} raised {type(exc).__name__}: {exc}")

    def _to_route_space(self, ecef_xyz: tuple[float, float, float]) -> tuple[float, float]:
        route = self.route
        if not isinstance(route, RouteAdapter):
            raise RouteConversionError("no active route with geometry to locate mobility paths on")
        return route.to_route_space(ecef_xyz)

    def _to_ecef(self, downtrack_m: float, crosstrack_m: float) -> tuple[float, float, float]:
        route = self.route
        if not isinstance(route, RouteAdapter):
            raise RouteConversionError("no active route with geometry to place the host path on")
        return route.to_ecef(downtrack_m, crosstrack_m)

    def _plugin_alert(self, level: AlertLevel, text: str) -> None:
        self.log.warn(text)
        self.raise_alert(int(level), text)

    def _lane_count_at(self, downtrack_m: float) -> int | None:
        route = self.route
        if route is None:
            return None
        try:
            return int(route.lane_count_at(downtrack_m))
        except Exception:
            return None

    # ------------------------------------------------------------------ outputs
    def raise_alert(self, alert_type: int, description: str) -> None:
        """Publish a SystemAlert from guidance."""
        self.alert_pub.publish(carma_msgs.SystemAlert(header=msgs.header(self.now()), type=alert_type,
                                                      source=self.fqn, description=description))

    def instruct(self, text: str, kind: InstructionType = InstructionType.INFO,
                 action: InstructionAction = InstructionAction.NONE, source: str = "") -> None:
        """Publish an operator instruction."""
        self.ui_pub.publish(carma_msgs.UiInstruction(header=msgs.header(self.now()), type=int(kind),
                                                     action=int(action), source=source or self.fqn, msg=text))

    def publish_state(self) -> None:
        """Publish GuidanceState now."""
        state = self.state_machine.state
        out = self.last_output
        self.state_pub.publish(carma_msgs.GuidanceState(
            header=msgs.header(self.now()), state=_STATE_CODES[state], state_name=state.value,
            arbitrator_state=self.arbitrator.state_machine.state.value,
            horizon_m=self.arbitrator.horizon.length_m(self.host_speed_mps),
            usable_plugins=self.arbitrator.planning_order(),
            unavailable_plugins=self.unavailable_plugins(),
            longitudinal_maneuver=out.longitudinal_maneuver if out else "",
            lateral_maneuver=out.lateral_maneuver if out else "", message=self.message,
            engage_blocker="" if state is GuidanceState.ENGAGED else self.engage_blocker(),
            takeover_requested=self.takeover_requested, planning_failures=self.planning_failures,
            safety_interventions=self.safety_interventions))

    def unavailable_plugins(self) -> list[str]:
        """Active plug-ins that are not available now, as "Name: reason"."""
        return self.plugin_manager.unavailable_plugins()

    # ------------------------------------------------------------------ inputs
    def _on_host_state(self, msg: Any) -> None:
        self.host_speed_valid = bool(msg.speed_valid)
        if msg.speed_valid:
            self.host_speed_mps = max(float(msg.speed_mps), 0.0)
            self.host_accel_mps2 = float(msg.accel_mps2)
        self._update_vehicle()

    def _on_route_state(self, msg: Any) -> None:
        self.route_state = msg
        if msg.route_name != self.route_name:
            self.route_name = msg.route_name
            self.route = self.routes.get(msg.route_name) if msg.route_name else None
            if msg.route_name and self.route is None:
                self.log.warn(f"route {msg.route_name!r} is not in guidance's route store; plug-ins see no route")
        self._update_vehicle()

    def _update_vehicle(self) -> None:
        rs = self.route_state
        caps = self.capabilities
        forward_ok = True if caps is None else bool(caps.forward_sensing)
        lateral_ok = True if caps is None else bool(caps.lat_control)
        if rs is None:
            self.vehicle = VehicleState(now_s=self.now(), speed_mps=self.host_speed_mps,
                                        accel_mps2=self.host_accel_mps2, valid=False,
                                        forward_sensing_ok=forward_ok, lateral_control_ok=lateral_ok)
            return
        self.vehicle = VehicleState(
            now_s=self.now(), downtrack_m=float(rs.downtrack_m), crosstrack_m=float(rs.crosstrack_m),
            speed_mps=self.host_speed_mps, accel_mps2=self.host_accel_mps2, lane_index=int(rs.lane_index),
            segment_index=int(rs.segment_index), valid=bool(rs.position_valid) and self.host_speed_valid,
            forward_sensing_ok=forward_ok, lateral_control_ok=lateral_ok)

    def _on_route_event(self, msg: Any) -> None:
        event = {
            carma_msgs.RouteEvent.ROUTE_COMPLETED: GuidanceEvent.FINISH_ROUTE,
            carma_msgs.RouteEvent.LEFT_ROUTE: GuidanceEvent.LEFT_ROUTE,
            carma_msgs.RouteEvent.ROUTE_ABORTED: GuidanceEvent.DISENGAGE,
        }.get(msg.event)
        if event is not None:
            self.message = f"route {msg.route_name}: {event.value.lower()}"
            self.state_machine.handle(event)

    def _on_obstacles(self, msg: Any) -> None:
        self.objects = tuple(
            RoadwayObject(id=int(o.id), downtrack_m=float(o.downtrack_m), crosstrack_m=float(o.crosstrack_m),
                          speed_mps=float(o.speed_mps), lane_index=int(o.lane_index), length_m=float(o.length_m),
                          width_m=float(o.width_m), static_id=o.static_id, bsm_id=o.bsm_id, gap_m=float(o.gap_m),
                          crosstrack_speed_mps=float(o.crosstrack_speed_mps))
            for o in msg.obstacles)

    def _on_route_override(self, msg: Any) -> None:
        route = self.route
        if not isinstance(route, RouteAdapter):
            return
        if msg.route_name and msg.route_name != self.route_name:
            return
        try:
            if msg.type == carma_msgs.RouteOverride.CANCEL:
                route.remove_override(msg.id)
            else:
                route.add_override(override_from_msg(msg))
        except Exception as exc:
            self.log.warn(f"route override {msg.id!r} ignored: {exc}")

    def _on_system_alert(self, msg: Any) -> None:
        if msg.source == self.fqn:
            return
        event = {
            carma_msgs.SystemAlert.FATAL: GuidanceEvent.PANIC,
            carma_msgs.SystemAlert.SHUTDOWN: GuidanceEvent.SHUTDOWN,
            carma_msgs.SystemAlert.DRIVERS_READY: GuidanceEvent.FOUND_DRIVERS,
        }.get(msg.type)
        if event is not None:
            if event is not GuidanceEvent.FOUND_DRIVERS:
                self.message = f"{msg.source}: {msg.description}"
            self.state_machine.handle(event)

    def _on_robot_status(self, msg: Any) -> None:
        # Armed (robot_enabled) is what guidance waits for: the controller applies commands
        # only once it receives them, so waiting for robot_active would wait forever.
        armed = bool(msg.robot_enabled) and not bool(msg.driver_override)
        was = self.robot_active
        self.robot_active = armed
        if msg.driver_override and self.state_machine.state is GuidanceState.ENGAGED:
            self.message = "driver override"
            self.state_machine.handle(GuidanceEvent.ROBOT_DISABLED)
        elif armed and not was:
            self.state_machine.handle(GuidanceEvent.START_ROUTE)
        elif was and not armed:
            self.state_machine.handle(GuidanceEvent.ROBOT_DISABLED)

    # ------------------------------------------------------------------ services
    def _route_ready(self) -> str:
        rs = self.route_state
        if rs is None or rs.state != carma_msgs.RouteState.FOLLOWING_ROUTE:
            return "no active route: select and start a route first"
        if not rs.position_valid:
            return "the host is not located on the route"
        return ""

    def _handle_engage(self, request: Any) -> Any:
        Response = carma_msgs.SetGuidanceEngaged.Response
        state = self.state_machine.state
        if request.engage:
            if state in (GuidanceState.ACTIVE, GuidanceState.ENGAGED):
                return Response(success=True, message=f"already {state.value}")
            problem = self.engage_blocker()
            if problem:
                self.publish_state()
                return Response(success=False, message=f"cannot engage: {problem}")
            if state is GuidanceState.DRIVERS_READY:
                self.state_machine.handle(GuidanceEvent.ACTIVATE)
            self._set_robotic(True)
            if self.robot_active and self.state_machine.state is GuidanceState.ACTIVE:
                self.state_machine.handle(GuidanceEvent.START_ROUTE)
            return Response(success=True, message="engage requested; waiting for robotic control")
        if state in (GuidanceState.ACTIVE, GuidanceState.ENGAGED, GuidanceState.INACTIVE):
            self.message = "operator disengaged"
            self.state_machine.handle(GuidanceEvent.DISENGAGE)
            return Response(success=True, message="disengaged")
        return Response(success=True, message=f"not engaged ({state.value})")

    def _handle_activation(self, request: Any) -> Any:
        Response = carma_msgs.SetPluginActivation.Response
        try:
            problem = self.plugin_manager.set_activation(request.name, bool(request.activated))
        except GuidanceError as exc:
            return Response(success=False, message=str(exc))
        if problem:
            return Response(success=False, message=problem)
        return Response(success=True, message=f"{request.name} {'activated' if request.activated else 'deactivated'}")

    def _handle_get_plugins(self, request: Any) -> Any:
        return carma_msgs.GetPlugins.Response(plugins=[
            carma_msgs.PluginInfo(name=i.name, version=i.version, description=i.description, state=i.state.value,
                                  activated=i.activated, available=i.available, required=i.required,
                                  strategic=i.strategic, tactical=i.tactical, fault=i.fault)
            for i in self.plugin_manager.infos()])

    def _set_robotic(self, enable: bool) -> None:
        def done(future: Any) -> None:
            try:
                response = future.result()
            except Exception as exc:
                self.log.warn(f"enable_robotic({enable}) failed: {exc}")
                if enable:
                    self.message = f"controller did not enable robotic control: {exc}"
                return
            if not response.success:
                self.log.warn(f"enable_robotic({enable}) refused: {response.message}")
                if enable:
                    self.message = f"controller refused: {response.message}"

        self.enable_client.call_async(carma_msgs.SetEnableRobotic.Request(enable=enable),
                                      timeout_s=self.params.service_timeout_s).add_done_callback(done)

    def _discover_controllers(self) -> None:
        for capability, attr in (("lon_controller", "lon"), ("lat_controller", "lat")):
            def done(future: Any, capability: str = capability, attr: str = attr) -> None:
                try:
                    api = list(future.result().api)
                except Exception as exc:
                    self.log.warn(f"no {capability} from the interface manager ({exc}); using defaults")
                    return
                cmd = next((a for a in api if a.endswith("/cmd")), None)
                if cmd is not None:
                    self._use_controller_topic(attr, cmd)
                if attr == "lon":
                    enable = next((a for a in api if a.endswith("/enable_robotic")), None)
                    if enable is not None and enable != self.enable_service:
                        self.enable_service = enable
                        self.enable_client = self.create_client(carma_msgs.SetEnableRobotic, enable)

            request = carma_msgs.GetDriversWithCapability.Request(capability=capability)
            self.capability_client.call_async(request, timeout_s=self.params.service_timeout_s).add_done_callback(done)

    def _use_controller_topic(self, which: str, topic: str) -> None:
        if which == "lon" and topic != self.lon_topic:
            self.lon_topic = topic
            self.lon_pub = self.create_publisher(carma_msgs.SpeedAccel, topic)
        elif which == "lat" and topic != self.lat_topic:
            self.lat_topic = topic
            self.lat_pub = self.create_publisher(carma_msgs.LateralControl, topic)

    # ------------------------------------------------------------------ state changes
    def _on_transition(self, transition: GuidanceTransition) -> None:
        action = transition.action
        self.log.info(f"guidance {transition.previous.value} --{transition.event.value}--> {transition.state.value}")
        if action is GuidanceAction.INITIALIZE:
            self.plugin_manager.initialize_all()
            self._discover_controllers()
        elif action is GuidanceAction.ENGAGE:
            self.guard.reset()
            self.last_decision = None
            self.takeover_requested = False
            self.capability_fault_since_s = None
            self.arbitrator.state_machine.handle(ArbitratorEvent.CLEAN_RESTART)
            self.arbitrator.state_machine.handle(ArbitratorEvent.INITIALIZE)
            self.message = "engaged"
        elif action is GuidanceAction.DEACTIVATE:
            self._stop_executing()
        elif action is GuidanceAction.RESTART:
            self._stop_executing()
            self.arbitrator.horizon.reset()
            self._set_robotic(False)
        elif action in (GuidanceAction.PANIC_SHUTDOWN, GuidanceAction.SHUTDOWN):
            self._stop_executing()
            self._set_robotic(False)
            self.plugin_manager.terminate_all()
            if action is GuidanceAction.PANIC_SHUTDOWN:
                self.instruct("Guidance shut down after a fatal alert: take control",
                              InstructionType.ACK_REQUIRED, InstructionAction.TAKE_CONTROL)
        self.publish_state()

    def _stop_executing(self) -> None:
        self.executor.abort()
        self.tracker.track(None)
        self.replan_at_s = None
        self._replan_request = None
        self._shared_path = None
        router = self.mobility_router
        if router is not None and hasattr(router, "set_host_plan"):
            try:
                router.set_host_plan(RoutePath.empty(), self.now())  # no plan: stop announcing one
            except Exception as exc:
                self.log.warn(f"mobility router refused to clear the host plan: {exc}")
        self.arbitrator.state_machine.handle(ArbitratorEvent.CLEAN_RESTART)

    # ------------------------------------------------------------------ the loop
    def tick(self) -> None:
        """One executor period: plug-in loops, planning when due, commands, tracking."""
        now = self.now()
        if self.state_machine.state is not GuidanceState.STARTUP:
            self.plugin_manager.tick(now)
        if self.mobility_router is not None and hasattr(self.mobility_router, "tick"):
            self.mobility_router.tick(now)
        if self.state_machine.state is not GuidanceState.ENGAGED:
            self._replan_request = None
            return
        arb = self.arbitrator.state_machine
        if self._replan_request is not None:
            if arb.planning:
                self._replan_request = None  # the plan about to be made answers it
            elif (arb.state is ArbitratorState.AWAITING_REPLAN
                  and now - self._last_requested_replan_s >= self.params.plugin_replan_min_interval_s):
                plugin, reason = self._replan_request
                self._replan_request = None
                self._last_requested_replan_s = now
                self.log.info(f"replanning now at the request of {plugin}: {reason}")
                self.replan_at_s = None
                arb.handle(ArbitratorEvent.TRAJECTORY_FAILED_EXECUTION)  # replan from here, now
        if (self.replan_at_s is not None and now >= self.replan_at_s
                and arb.state is ArbitratorState.AWAITING_REPLAN):
            self.replan_at_s = None
            arb.handle(ArbitratorEvent.TRAJECTORY_FAILED_EXECUTION)  # replan from here, now
        if arb.planning:
            self._plan(now)
            if self.state_machine.state is not GuidanceState.ENGAGED:
                return
        self._execute(now)
        if self.state_machine.state is GuidanceState.ENGAGED:
            self._refresh_host_path(now)

    def _plan(self, now: float) -> None:
        arb = self.arbitrator.state_machine
        reason = arb.state
        current = self.executor.current
        speed = self.host_speed_mps
        queued = False
        start, entry = self.vehicle.downtrack_m, speed
        if reason is ArbitratorState.NORMAL_REPLANNING and current is not None and current.complex_maneuver is None:
            if current.end_dist_m > self.vehicle.downtrack_m:
                start = current.end_dist_m
                end_speed = current.end_speed_mps()
                entry = end_speed if end_speed is not None else speed
                queued = True
        route_length = float(self.route_state.route_length_m) if self.route_state is not None else None
        if route_length is not None and route_length <= 0:
            route_length = None
        if route_length is not None and route_length - start <= 0.5:
            arb.handle(ArbitratorEvent.FINISHED_TRAJECTORY_PLANNING)  # end of the route: nothing to plan
            return
        lane = self.vehicle.lane_index if not queued else _end_lane(current)
        t0 = time.perf_counter()
        try:
            result = self.arbitrator.plan(start, entry, now, route_length_m=route_length,
                                          entry_lane=lane if lane is not None and lane >= 0 else None)
        except PlanningError as exc:
            result = PlanResult(None, 0)
            self.message = str(exc)
        planning_time = time.perf_counter() - t0
        self.last_plan = result
        if not result.ok or result.trajectory is None:
            self.planning_failures += 1
            detail = "; ".join(str(i) for i in result.issues[:2]) or self.message
            self.message = f"planning failed after {result.attempts} attempts: {detail}"
            self.log.warn(self.message)
            self.raise_alert(carma_msgs.SystemAlert.WARNING, f"guidance {self.message}")
            arb.handle(ArbitratorEvent.FINISHED_TRAJECTORY_PLANNING)
            if self.executor.current is None:
                self.instruct("Guidance could not plan a trajectory: take control",
                              InstructionType.ACK_REQUIRED, InstructionAction.TAKE_CONTROL)
                self.state_machine.handle(GuidanceEvent.DISENGAGE)
            return
        trajectory = result.trajectory
        self.plan_count += 1
        self.last_plan_time_s = now
        if queued:
            self.executor.queue(trajectory)
        else:
            self.executor.run(trajectory)
            self.tracker.track(trajectory)
        if result.replan_at_s is not None:
            self.replan_at_s = result.replan_at_s
        self.plan_pub.publish(trajectory_plan_msg(trajectory, result, now, self.route_name, entry, reason.value,
                                                  planning_time, queued))
        self._share_host_path(now)
        arb.handle(ArbitratorEvent.EXECUTING_COMPLEX_TRAJECTORY if trajectory.complex_maneuver is not None
                   else ArbitratorEvent.FINISHED_TRAJECTORY_PLANNING)

    def _share_host_path(self, now: float, same_plan: bool = False) -> None:
        """Give the mobility router (and so the conflict detector and the neighbours) the
        path the host will drive: the executing trajectory, then the queued one, predicted
        from where the host is now.  While the ACC holds the host behind a leader the
        prediction never runs faster than that leader."""
        router = self.mobility_router
        current = self.executor.current
        if router is None or not hasattr(router, "set_host_plan") or current is None:
            return
        queued = self.executor.queued
        cap = math.inf
        out = self.last_output
        if out is not None and out.longitudinal is not None and out.longitudinal.acc_active:
            leader = self._leader()
            if leader is not None:
                cap = max(leader[1], 0.0)
        d0 = max(self.vehicle.downtrack_m, current.start_dist_m)
        # The whole plan (up to HOST_PLAN_MAX_POINTS): the router publishes 6 s of it from
        # "now" every 3 s, and the conflict detector checks requests against all of it.
        points = current.time_profile(now, d0, min(self.host_speed_mps, cap), max_points=HOST_PLAN_MAX_POINTS,
                                      max_speed_mps=cap)
        if queued is not None and len(points) < HOST_PLAN_MAX_POINTS:
            end_speed = current.end_speed_mps()
            entry = min(end_speed if end_speed is not None else self.host_speed_mps, cap)
            tail = queued.time_profile(points[-1][0], max(points[-1][1], queued.start_dist_m), entry,
                                       max_points=max(1, HOST_PLAN_MAX_POINTS + 1 - len(points)),
                                       max_speed_mps=cap)
            points += tail[1:]
        arr = np.asarray(points, dtype=float)
        plans = (current,) if queued is None else (current, queued)
        crosstrack = np.array([planned_crosstrack_m(plans, float(d), self.route, self.vehicle.crosstrack_m)
                               for d in arr[:, 1]])
        path = RoutePath(arr[:, 0], arr[:, 1], crosstrack)
        try:
            router.set_host_plan(path, now, same_plan=same_plan)
        except Exception as exc:
            self.log.warn(f"mobility router refused the host plan: {exc}")
            return
        self._shared_path = path
        self._shared_at_s = now

    def _refresh_host_path(self, now: float) -> None:
        """Predict the shared path again when the host has drifted from it (an ACC holding
        it behind a slower leader, a guard intervention) by more than
        ``host_path_tolerance_m``, or when it is ``host_path_period_s`` old: a path
        predicted from a stale start puts the host where it is not (a follower would then
        be "ahead" of the vehicle it follows)."""
        path = self._shared_path
        if path is None or len(path) == 0 or now - self._shared_at_s < HOST_PATH_MIN_REFRESH_S:
            return
        drift = abs(float(np.interp(now, path.time_s, path.downtrack_m)) - self.vehicle.downtrack_m)
        if drift > self.params.host_path_tolerance_m or now - self._shared_at_s >= self.params.host_path_period_s:
            self._share_host_path(now, same_plan=True)

    def _execute(self, now: float) -> None:
        leader = self._leader()
        inputs = ManeuverInputs(
            downtrack_m=self.vehicle.downtrack_m, speed_mps=self.host_speed_mps, now_s=now,
            leader_gap_m=None if leader is None else leader[0],
            leader_speed_mps=None if leader is None else leader[1],
            lookahead_s=self.params.command_lookahead_s)
        try:
            out = self.executor.step(inputs)
        except Exception as exc:  # a complex maneuver's real-time code failed
            self.log.error(f"trajectory execution failed: {exc}")
            self.raise_alert(carma_msgs.SystemAlert.WARNING, f"guidance execution failed: {exc}")
            self.executor.abort()
            self.tracker.track(None)
            self.arbitrator.state_machine.handle(ArbitratorEvent.TRAJECTORY_FAILED_EXECUTION)
            out = ExecutorOutput(None, None)  # no plan command: the guard still watches ahead
        self.last_output = out
        if out.switched_trajectory:
            self.tracker.track(self.executor.current)
        header = msgs.header(now)
        decision = self._guarded(now, out)
        if decision is not None and self.state_machine.state is not GuidanceState.ENGAGED:
            return  # the guard's reaction disengaged guidance
        lon = decision.command if decision is not None else out.longitudinal
        if lon is not None:
            self.lon_pub.publish(carma_msgs.SpeedAccel(header=header, speed_mps=lon.speed_mps,
                                                       max_accel_mps2=lon.max_accel_mps2,
                                                       max_decel_mps2=lon.decel_limit_mps2,
                                                       acc_active=lon.acc_active,
                                                       safety_override=bool(decision and decision.safety_override)))
        lateral = out.lateral
        if (lateral is not None and not self.vehicle.lateral_control_ok
                and lateral.action is not LateralAction.KEEP_LANE):
            # no lateral control: never start (or keep asking for) a lane change; hold the lane
            lateral = LateralCommand(LateralAction.KEEP_LANE, self.vehicle.lane_index, lateral.end_downtrack_m)
        if lateral is not None:
            self.lat_pub.publish(carma_msgs.LateralControl(header=header, maneuver=int(lateral.action),
                                                           target_lane=lateral.target_lane,
                                                           end_downtrack_m=lateral.end_downtrack_m))
        acc_active = out.longitudinal.acc_active if out.longitudinal is not None else False
        event = self.tracker.update(now, self.vehicle.downtrack_m, self.host_speed_mps, acc_active,
                                    next_queued=self.executor.queued is not None)
        if event is not None:
            self.arbitrator.state_machine.handle(_TRACKING_TO_ARBITRATOR[event])

    # ------------------------------------------------------------------ safety
    def _path_lanes(self, out: ExecutorOutput | None) -> frozenset[int]:
        lanes = {self.vehicle.lane_index}
        if out is not None and out.lateral is not None:
            lanes.add(out.lateral.target_lane)
        return frozenset(lanes)

    def _guard_objects(self) -> tuple[GuardObject, ...]:
        host = self.vehicle.downtrack_m
        out = []
        for o in self.objects:
            if o.downtrack_m <= host - 0.5 * o.length_m:
                continue  # behind the host: not the forward guard's business
            gap = o.gap_m if o.gap_m is not None else o.downtrack_m - host
            out.append(GuardObject(o.id, gap, o.speed_mps, o.lane_index, o.crosstrack_m, o.width_m,
                                   o.crosstrack_speed_mps))
        return tuple(out)

    def _guarded(self, now: float, out: ExecutorOutput | None) -> GuardDecision | None:
        """Run the forward-collision guard on the executor's command (None: guard disabled)."""
        p: GuidanceParams = self.params
        if not p.guard_enabled:
            return None
        command = out.longitudinal if out is not None else None
        command = self._capability_limited(now, command)
        decision = self.guard.step(GuardInput(
            now_s=now, host_speed_mps=self.host_speed_mps, host_accel_mps2=self.host_accel_mps2,
            host_crosstrack_m=self.vehicle.crosstrack_m, path_lanes=self._path_lanes(out),
            objects=self._guard_objects(), command=command))
        previous = self.last_decision.level if self.last_decision is not None else InterventionLevel.NONE
        self.last_decision = decision
        if decision.level != previous:
            self._on_intervention_change(previous, decision)
        if (p.takeover_on_intervention and not self.takeover_requested
                and decision.level >= InterventionLevel.BRAKE
                and (decision.level >= InterventionLevel.EMERGENCY_STOP
                     or decision.needed_decel_mps2 > p.takeover_decel_fraction * self.characteristics.max_decel_mps2)):
            self.request_takeover(f"Forward collision warning ({decision.level.name}): take control")
        if decision.level is InterventionLevel.COLLISION:
            self.collision_blocker = f"collision: {decision.reason}"
            self._safety_disengage(f"guidance disengaged after a collision ({decision.reason})")
        elif decision.level is InterventionLevel.EMERGENCY_STOP and decision.stopped:
            self._safety_disengage(f"guidance disengaged after an emergency stop ({decision.reason})")
        return decision

    def _on_intervention_change(self, previous: InterventionLevel, decision: GuardDecision) -> None:
        level = decision.level
        if previous is InterventionLevel.NONE and level > InterventionLevel.NONE:
            self.safety_interventions += 1
        nan = math.nan
        self.intervention_pub.publish(carma_msgs.SafetyIntervention(
            header=msgs.header(self.now()), level=int(level), reason=decision.reason or "released",
            object_id=decision.object_id, gap_m=decision.gap_m if decision.object_id >= 0 else nan,
            safe_gap_m=decision.safe_gap_m if decision.object_id >= 0 else nan,
            host_speed_mps=self.host_speed_mps, object_speed_mps=decision.object_speed_mps,
            commanded_speed_mps=decision.command.speed_mps if decision.command is not None else nan,
            decel_mps2=decision.decel_mps2))
        if level > previous and level >= InterventionLevel.BRAKE:
            self.log.warn(f"forward-collision guard: {decision.reason}")
            self.raise_alert(carma_msgs.SystemAlert.WARNING, f"forward-collision guard: {decision.reason}")

    def request_takeover(self, text: str) -> None:
        """Ask the operator to take control (once until guidance engages again)."""
        self.takeover_requested = True
        self.instruct(text, InstructionType.ACK_REQUIRED, InstructionAction.TAKE_CONTROL)
        self.publish_state()

    def _safety_disengage(self, message: str) -> None:
        self.message = message
        self.log.warn(message)
        if not self.takeover_requested:
            self.request_takeover(f"{message}: take control")
        self.state_machine.handle(GuidanceEvent.DISENGAGE)

    # ------------------------------------------------------------------ capabilities
    def _capability_problem(self) -> str:
        """Why the vehicle cannot drive automated now ("" when it can)."""
        caps = self.capabilities
        if caps is None:
            if self.params.drivers_ready_at_start:
                return ""
            return "no capability report from the interface manager yet"
        missing = [name for name in ("position", "forward_sensing", "lon_control") if not getattr(caps, name)]
        if not missing:
            return ""
        reasons = [r for r in caps.reasons if r.split(":", 1)[0].strip() in missing]
        return "; ".join(reasons) if reasons else f"{', '.join(missing)} unavailable"

    def _on_capabilities(self, msg: Any) -> None:
        self.capabilities = msg
        problem = self._capability_problem()
        now = self.now()
        engaged = self.state_machine.state is GuidanceState.ENGAGED
        if problem and engaged and self.capability_fault_since_s is None:
            self.capability_fault_since_s = now
            self.capability_fault = problem
            self.message = f"capability lost while engaged: {problem}"
            self.log.warn(self.message)
            self.raise_alert(carma_msgs.SystemAlert.WARNING, f"guidance: {self.message}")
            self.request_takeover(f"{problem}: slowing down, take control")
        elif not problem:
            self.capability_fault_since_s = None
            self.capability_fault = ""
        lateral_ok = bool(msg.lat_control)
        if not lateral_ok and engaged and not self._lateral_takeover_sent:
            self._lateral_takeover_sent = True
            self.raise_alert(carma_msgs.SystemAlert.WARNING, "guidance: lateral control lost; keeping the lane")
            self.request_takeover("Lateral control lost: keeping the lane, take control")
        elif lateral_ok:
            self._lateral_takeover_sent = False
        self._update_vehicle()
        self.publish_state()

    def _capability_limited(self, now: float, command: Any) -> Any:
        """While a critical capability is lost: comfort braking, then disengage."""
        since = self.capability_fault_since_s
        if since is None:
            return command
        if now - since >= self.params.capability_fault_disengage_s or self.host_speed_mps <= 0.2:
            self._safety_disengage(f"guidance disengaged: {self.capability_fault}")
            return command
        decel = self.characteristics.comfort_decel_mps2
        target = max(self.host_speed_mps - 2.0 * decel / self.params.guard_speed_gain_per_s, 0.0)
        if command is not None and command.speed_mps <= target:
            return command
        accel = command.max_accel_mps2 if command is not None else self.params.accel_limit_mps2
        return LongitudinalCommand(target, accel, False, decel)

    def engage_blocker(self) -> str:
        """Why guidance cannot engage now ("" when it can)."""
        if self.collision_blocker:
            return self.collision_blocker
        problem = self._capability_problem()
        if problem:
            return problem
        state = self.state_machine.state
        if state not in (GuidanceState.DRIVERS_READY, GuidanceState.INACTIVE, GuidanceState.ACTIVE,
                         GuidanceState.ENGAGED):
            return f"cannot engage in state {state.value}"
        route = self._route_ready()
        if route:
            return route
        if not self.arbitrator.planning_order():
            return "no guidance plug-in is active and available"
        return ""

    def _leader(self) -> tuple[float, float] | None:
        lane = self.vehicle.lane_index
        best: tuple[float, float] | None = None
        for obj in self.objects:
            if obj.lane_index != lane or obj.downtrack_m <= self.vehicle.downtrack_m:
                continue
            gap = obj.gap_m if obj.gap_m is not None else obj.downtrack_m - self.vehicle.downtrack_m
            if best is None or gap < best[0]:
                best = (gap, obj.speed_mps)
        return best


def planned_crosstrack_m(trajectories: tuple[Trajectory, ...], downtrack_m: float, route: RouteView | None,
                         fallback_m: float) -> float:
    """Planned crosstrack at ``downtrack_m``: the centre of the planned lane [m].

    The first of ``trajectories`` covering ``downtrack_m`` decides: lane keeping and
    complex maneuvers give their lane's centre, a lane change moves linearly from the
    centre of the lane it leaves to that of the lane it enters.  ``fallback_m`` (the
    vehicle's crosstrack) where nothing is planned, there is no route, or the lane does
    not exist there.
    """
    if route is None:
        return fallback_m

    def centre(lane: int) -> float | None:
        try:
            return float(route.lane_center_crosstrack_m(downtrack_m, lane))
        except Exception:  # the route's own error for a lane that is not there
            return None

    for trajectory in trajectories:
        if not trajectory.start_dist_m - 0.01 <= downtrack_m <= trajectory.end_dist_m + 0.01:
            continue
        cplx = trajectory.complex_maneuver
        if cplx is not None and downtrack_m >= cplx.start_dist_m:
            value = centre(cplx.lane_index)
            return fallback_m if value is None else value
        maneuver = trajectory.lateral_at(downtrack_m)
        if maneuver is None and trajectory.lateral and abs(downtrack_m - trajectory.lateral[-1].end_dist_m) <= 0.5:
            maneuver = trajectory.lateral[-1]
        if maneuver is None:
            continue
        if isinstance(maneuver, LaneChange):
            a, b = centre(maneuver.from_lane), centre(maneuver.to_lane)
            if a is None or b is None:
                return fallback_m
            span = maneuver.end_dist_m - maneuver.start_dist_m
            f = min(max((downtrack_m - maneuver.start_dist_m) / span, 0.0), 1.0) if span > 0 else 1.0
            return a + f * (b - a)
        value = centre(maneuver.end_lane)
        return fallback_m if value is None else value
    return fallback_m


def _end_lane(trajectory: Trajectory | None) -> int | None:
    if trajectory is None:
        return None
    if trajectory.complex_maneuver is not None:
        return trajectory.complex_maneuver.lane_index
    return trajectory.lateral[-1].end_lane if trajectory.lateral else None
