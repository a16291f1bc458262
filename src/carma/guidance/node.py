"""The guidance node: ``guidance`` in ``/<vehicle>/guidance``, a shell over guidance's parts.

Subscribes
    ``/<veh>/environment/{host_state,route_state,route_event,roadway_obstacles,active_route}``,
    ``/<veh>/system_alert``, ``/<veh>/drivers/controller/robot_status``,
    ``/<veh>/interface_manager/capabilities``, ``/<veh>/ui/speed_limit`` (the operator's limit
    for the plug-ins; a change asks for a replan) and the Message node's
    ``.../mobility_{request,response,path,operation}_inbound``, routed by the mobility router.
Publishes
    ``state`` (GuidanceState), ``plan`` (TrajectoryPlan), ``safety_intervention``
    (SafetyIntervention, on every level change of the forward-collision guard),
    ``/<veh>/system_alert``, ``/<veh>/ui/instructions`` (UiInstruction), the controller
    commands (:mod:`~carma.guidance.controller_link`: SpeedAccel and LateralControl on the
    ``.../cmd`` topics of the ``lon_controller`` and ``lat_controller`` drivers, defaults
    ``/<veh>/drivers/controller/cmd`` and ``/<veh>/drivers/steering/cmd``) and
    ``.../environment/mobility_{request,response,path,operation}_outbound`` (the router's
    requests, answers, host path and operations; the Message node fills hostBSMId).
Serves
    ``engage`` (SetGuidanceEngaged), ``set_plugin_activation`` (SetPluginActivation),
    ``get_plugins`` (GetPlugins).
Calls
    ``/<veh>/interface_manager/get_drivers_with_capability`` and the controller's
    ``enable_robotic`` (SetEnableRobotic).

The parts: ``engagement`` (state machine events, ``engage_blocker``), ``cycle`` (planning,
replans, route end, the arbitrator's state machine, the shared host path), ``supervisor``
(forward-collision guard and capabilities, docs/SAFETY.md), ``plugin_host``, ``host_view``.
The interface manager re-announces readiness every ``state_alert_period_s`` (without one,
set ``drivers_ready_at_start``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

from carma import msgs
from carma.core.node import Node
from carma.core.vehicle import VehicleCharacteristics
from carma.guidance import messages, plugin_host, state_machine
from carma.guidance.conflict_detector import ConflictDetector
from carma.guidance.controller_link import ControllerLink
from carma.guidance.cycle import PlanningCycle, lateral_within_capability
from carma.guidance.engagement import Engagement, engage_blocker
from carma.guidance.host_path import MobilityRouterSeam, planned_crosstrack_m
from carma.guidance.host_view import HostView
from carma.guidance.instructions import OperatorChannel
from carma.guidance.messages import MOBILITY_KINDS, trajectory_plan_msg
from carma.guidance.mobility_link import make_mobility_router
from carma.guidance.params import GuidanceParams
from carma.guidance.planner import ManeuverPlanner
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.plugins.registry import discover_plugins
from carma.guidance.plugins.route import RouteView
from carma.guidance.plugins.services import InstructionAction, InstructionType
from carma.guidance.route_view import as_route_view
from carma.guidance.state_machine import GuidanceAction, GuidanceEvent, GuidanceState
from carma.guidance.supervisor import SafetyCallbacks, SafetySupervisor
from carma.msgs import carma_msgs, topics

__all__ = ["GuidanceNode", "trajectory_plan_msg", "planned_crosstrack_m", "MOBILITY_KINDS"]

_TAKE_CONTROL = (InstructionType.ACK_REQUIRED, InstructionAction.TAKE_CONTROL)


class GuidanceNode(Node):
    """Guidance: state machine, plug-ins, planning cycle and safety supervision on topics.

    Extra arguments (``Context.add_node(..., mobility_router=...)``): ``mobility_router`` (a
    :class:`MobilityRouterSeam`; default a MobilityRouter on the Message node's topics unless
    ``mobility_enabled`` is false) and ``conflict_detector`` for plug-ins; ``timer``, the
    monotonic timer that measures planning; ``routes`` (name -> route-package ``Route`` or
    whole ``RouteView``, picked by the RouteState's name) instead of the route node's
    ``active_route``; ``vehicle`` (VehicleCharacteristics, default the shipped car), where
    every unset limit comes from; ``static_id``, the vehicle's V2X identity (the Message
    node's ``static_id``; default the vehicle id).
    """

    Params = GuidanceParams

    def __init__(self, context: Any, name: str = "guidance", namespace: str = "/", params: Any = None, *,
                 mobility_router: MobilityRouterSeam | None = None, conflict_detector: Any = None,
                 timer: Callable[[], float] = time.perf_counter, routes: dict[str, RouteView] | None = None,
                 vehicle: VehicleCharacteristics | None = None, static_id: str | None = None,
                 **kwargs: Any) -> None:
        super().__init__(context, name, namespace, params, **kwargs)
        self.characteristics = vehicle if vehicle is not None else VehicleCharacteristics()
        # every unset limit from the vehicle; one above it is refused here, at load time
        self.params = self.params.with_vehicle(self.characteristics, kwargs.get("params_source") or self.fqn,
                                               kwargs.get("params_origins"), kwargs.get("params_prefix") or "")
        self._given = (mobility_router, conflict_detector, timer, routes)
        self._static_id = static_id
        # where plugin_params sits in the configuration: plug-in parameter errors name the layer
        self._plugin_params_at = (kwargs.get("params_origins"),
                                  ".".join(filter(None, (kwargs.get("params_prefix"), "plugin_params"))))

    # ------------------------------------------------------------------ setup
    def on_configure(self) -> None:
        p: GuidanceParams = self.params
        router, detector, timer, given_routes = self._given
        self.require_vehicle()
        self.base = base = self.vehicle_ns
        self.state_machine = state_machine.GuidanceStateMachine()
        self.state_machine.add_listener(self._on_transition)
        self.maneuver_planner = ManeuverPlanner(p.vehicle_limits(self.characteristics))
        self.safety = SafetySupervisor(p, self.characteristics, SafetyCallbacks(
            intervention=lambda d, v: self.intervention_pub.publish(messages.intervention_msg(d, self.now(), v)),
            alert=lambda level, text: self.raise_alert(int(level), text), warn=self.log.warn, note=self._note,
            takeover=self._takeover, disengage=lambda: self.state_machine.handle(GuidanceEvent.DISENGAGE)))
        # the V2X identity is the Message node's (platform passes it); alone: the vehicle id
        self.static_id = self._static_id or self.vehicle_id
        self.conflict_detector = detector or ConflictDetector()
        self.message = ""
        self.last_command: Any = None  # what the controller was last sent (plug-ins read it)
        given = None if given_routes is None else {name: as_route_view(r) for name, r in given_routes.items()}
        self.host = HostView(given, self.log)
        self.mobility_router: MobilityRouterSeam | None = router
        if router is None and p.mobility_enabled:
            self.mobility_router = make_mobility_router(
                self, base, self.static_id, p.mobility_request_timeout_s, p.host_path_period_s,
                self.conflict_detector, lambda: self.host.route, self.rng)
        # Outputs first: loading plug-ins may already raise alerts.
        self.state_pub = self.create_publisher(carma_msgs.GuidanceState, topics.GUIDANCE_STATE.under(base))
        self.plan_pub = self.create_publisher(carma_msgs.TrajectoryPlan, topics.GUIDANCE_PLAN.under(base))
        self.alert_pub = self.create_publisher(carma_msgs.SystemAlert, topics.SYSTEM_ALERT.under(base))
        self.operator = OperatorChannel(self, topics.UI_INSTRUCTIONS.under(base))
        self.intervention_pub = self.create_publisher(carma_msgs.SafetyIntervention,
                                                      topics.SAFETY_INTERVENTION.under(base))
        world = plugin_host.node_world(self)
        # wall-time budgets, sim_budget_scale times longer on a simulated clock (load must not change a run)
        self.plugin_manager = PluginManager(lambda name: plugin_host.plugin_services(self, world, name),
                                            lambda level, text: plugin_host.plugin_alert(self, level, text),
                                            required=p.required_plugins, default_active=p.default_plugin_active,
                                            budget_scale=p.sim_budget_scale if self.context.simulated_time else 1.0,
                                            threaded_calls=not self.context.simulated_time,
                                            params_origins=self._plugin_params_at[0],
                                            params_prefix=self._plugin_params_at[1])
        self.plugin_manager.load(p.plugins or None, {**discover_plugins(), **p.extra_plugins})
        self.cycle = PlanningCycle.build(p, self.plugin_manager, self.mobility_router, timer, self.log)
        self.arbitrator = self.cycle.arbitrator
        if p.conflict_handler and p.conflict_handler not in self.plugin_manager.names():
            self.log.warn(f"conflict handler plug-in {p.conflict_handler!r} is not loaded; conflicts go unhandled")
        self.engagement = Engagement(self.state_machine, self._note, lambda on: self.controllers.set_robotic(on),
                                     self.engage_blocker, self.publish_state, own_source=self.fqn)
        for spec, callback in (
                (topics.HOST_STATE, lambda m: self.host.on_host_state(m, self.now(), self.safety.capabilities)),
                (topics.ROUTE_STATE, self._on_route_state),
                (topics.ROUTE_EVENT, lambda m: self.engagement.route_event(m.event, m.route_name)),
                (topics.ROADWAY_OBSTACLES, self.host.on_obstacles),
                (topics.ACTIVE_ROUTE, self.host.on_active_route),
                (topics.SYSTEM_ALERT, lambda m: self.engagement.system_alert(m.type, m.source, m.description)),
                (topics.CAPABILITIES, self._on_capabilities),
                (topics.OPERATOR_SPEED_LIMIT, self._on_speed_limit)):
            self.create_subscription(spec.msg_type, spec.under(base), callback)
        self.controllers = ControllerLink(  # binds the controller topics from the capability answer
            self, base, p.service_timeout_s, self._note,
            lambda m: self.engagement.robot_status(bool(m.robot_enabled), bool(m.driver_override)))
        self.create_service(carma_msgs.SetGuidanceEngaged, "engage", lambda r: carma_msgs.SetGuidanceEngaged.Response(
            **dataclasses.asdict(self.engagement.request(bool(r.engage)))))
        self.create_service(carma_msgs.SetPluginActivation, "set_plugin_activation",
                            lambda r: plugin_host.activation_response(self.plugin_manager, r.name, bool(r.activated)))
        self.create_service(carma_msgs.GetPlugins, "get_plugins",
                            lambda r: plugin_host.plugins_response(self.plugin_manager))
        self.create_timer(1.0 / p.executor_rate_hz, self.tick)
        self.create_timer(p.state_period_s, self.publish_state)

    def on_activate(self) -> None:
        if self.params.drivers_ready_at_start:
            self.state_machine.handle(GuidanceEvent.FOUND_DRIVERS)
        self.publish_state()

    def on_shutdown(self) -> None:
        # after a failed configure some parts were never built: shut down what exists
        machine, manager = getattr(self, "state_machine", None), getattr(self, "plugin_manager", None)
        if machine is not None and machine.state is not GuidanceState.SHUTDOWN:
            machine.handle(GuidanceEvent.SHUTDOWN)
        if manager is not None:
            manager.terminate_all()

    # the parts, for tests and tools
    executor = property(lambda self: self.cycle.executor, doc="The trajectory executor.")
    plan_count = property(lambda self: self.cycle.plan_count, doc="Trajectories planned so far.")
    vehicle = property(lambda self: self.host.vehicle, doc="The host in route space, as guidance knows it.")
    guard = property(lambda self: self.safety.guard, doc="The forward-collision guard.")
    takeover_requested = property(lambda self: self.safety.takeover_requested, doc="A take-over request is out.")
    instructions = property(lambda self: self.operator.board, doc="Instructions awaiting the operator, answers.")

    # ------------------------------------------------------------------ outputs
    def raise_alert(self, alert_type: int, description: str) -> None:
        """Publish a SystemAlert from guidance."""
        self.alert_pub.publish(carma_msgs.SystemAlert(header=msgs.header(self.now()), type=alert_type,
                                                      source=self.fqn, description=description))

    def instruct(self, text: str, kind: InstructionType = InstructionType.INFO,
                 action: InstructionAction = InstructionAction.NONE, source: str = "") -> None:
        """Publish an operator instruction (an ACK_REQUIRED one waits for its answer)."""
        self.operator.instruct(text, kind, action, source or self.fqn)

    def publish_state(self) -> None:
        """Publish GuidanceState now."""
        state, out, cycle, safety = self.state_machine.state, self.cycle.last_output, self.cycle, self.safety
        self.state_pub.publish(carma_msgs.GuidanceState(
            header=msgs.header(self.now()), state=messages.STATE_CODES[state], state_name=state.value,
            arbitrator_state=cycle.arbitrator_state.value,
            horizon_m=self.arbitrator.horizon.length_m(self.host.speed_mps),
            usable_plugins=self.arbitrator.planning_order(),
            unavailable_plugins=self.plugin_manager.unavailable_plugins(),
            longitudinal_maneuver=out.longitudinal_maneuver if out else "",
            lateral_maneuver=out.lateral_maneuver if out else "", message=self.message,
            engage_blocker="" if state is GuidanceState.ENGAGED else self.engage_blocker(),
            takeover_requested=safety.takeover_requested, planning_failures=cycle.planning_failures,
            safety_interventions=safety.safety_interventions))

    def engage_blocker(self) -> str:
        """Why guidance cannot engage now ("" when it can)."""
        return engage_blocker(self.state_machine, self.safety.collision_blocker, self.safety.capability_problem(),
                              self.host.route_state, self.arbitrator.planning_order())

    def _note(self, text: str) -> None:
        self.message = text

    def _takeover(self, text: str) -> None:
        self.instruct(text, *_TAKE_CONTROL)
        self.publish_state()

    # ------------------------------------------------------------------ inputs
    def _on_route_state(self, msg: Any) -> None:
        self.host.on_route_state(msg, self.now(), self.safety.capabilities)
        self.cycle.set_route(self.host.route, self.host.route_name, float(msg.route_length_m))

    def _on_speed_limit(self, msg: Any) -> None:
        topic = topics.OPERATOR_SPEED_LIMIT.under(self.base)
        if self.host.on_speed_limit(msg, topic):
            limit = self.host.speed_limit
            what = (f"{limit.speed_mps:.2f} m/s" if limit is not None else "cleared")
            self.log.info(f"operator speed limit {what} (from {msg.source or 'an unnamed source'})")
            self.cycle.request_replan("operator", f"speed limit {what}")

    def _on_capabilities(self, msg: Any) -> None:
        self.safety.on_capabilities(msg, self.now(), self.state_machine.state is GuidanceState.ENGAGED)
        self.host.update(self.now(), msg)
        self.publish_state()

    # ------------------------------------------------------------------ state changes and the loop
    def _on_transition(self, transition: state_machine.GuidanceTransition) -> None:
        action = transition.action
        self.log.info(f"guidance {transition.previous.value} --{transition.event.value}--> {transition.state.value}")
        if action is GuidanceAction.INITIALIZE:
            self.plugin_manager.initialize_all()
            self.controllers.discover()
        elif action is GuidanceAction.ENGAGE:
            self.safety.engaged()
            self.cycle.engage()
            self.message = "engaged"
        elif action in (GuidanceAction.DEACTIVATE, GuidanceAction.RESTART):
            self.cycle.stop(self.now(), reset_horizon=action is GuidanceAction.RESTART)
            if action is GuidanceAction.RESTART:
                self.controllers.set_robotic(False)
        elif action in (GuidanceAction.PANIC_SHUTDOWN, GuidanceAction.SHUTDOWN):
            self.cycle.stop(self.now())
            self.controllers.set_robotic(False)
            self.plugin_manager.terminate_all()
            if action is GuidanceAction.PANIC_SHUTDOWN:
                self.instruct("Guidance shut down after a fatal alert: take control", *_TAKE_CONTROL)
        self.publish_state()

    def tick(self) -> None:
        """One executor period: plug-in loops, the planning cycle, the guard, the commands."""
        now = self.now()
        if self.state_machine.state is not GuidanceState.STARTUP:
            self.plugin_manager.tick(now)
        if self.mobility_router is not None:
            self.mobility_router.tick(now)
        if self.state_machine.state is not GuidanceState.ENGAGED:
            return
        out = self.cycle.step(now, self.vehicle, self.host.objects)
        if out.message is not None:
            self.message = out.message
        if out.plan is not None:
            self.plan_pub.publish(messages.plan_msg(out.plan, now, self.cycle.route_name))
        for alert in out.alerts:
            self.raise_alert(int(alert.level), alert.text)
        for instruction in out.instructions:
            self.instruct(instruction.text, instruction.kind, instruction.action)
        if out.disengage:
            self.state_machine.handle(GuidanceEvent.DISENGAGE)
            return
        decision = self.safety.guarded(now, out.commands, self.vehicle, self.host.objects)
        if decision is not None and self.state_machine.state is not GuidanceState.ENGAGED:
            return  # the guard's reaction disengaged guidance
        commands = out.commands
        lon = decision.command if decision is not None else commands.longitudinal
        self.last_command = lon
        self.controllers.send(now, lon, lateral_within_capability(commands.lateral, self.vehicle),
                              bool(decision and decision.safety_override))
        self.cycle.finish(now, self.vehicle)
