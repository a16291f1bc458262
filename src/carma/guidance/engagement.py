"""Engagement: what moves the guidance state machine, and why guidance cannot engage.

:class:`Engagement` turns the operator's engage service, the controller's robot status,
route events and system alerts into :class:`~carma.guidance.state_machine.GuidanceEvent`\\ s.
Which event is possible is the state machine's own business: this module asks it
(``can``, ``can_engage``, ``engage_requested``) instead of restating its table.

Event sources: DRIVERS_READY alert -> FOUND_DRIVERS; engage service -> ACTIVATE (and
START_ROUTE when robotic control is already armed) / DISENGAGE; robot_status armed
(``robot_enabled`` without ``driver_override``) rising -> START_ROUTE, driver override
while engaged or armed falling -> ROBOT_DISABLED; route_event ROUTE_COMPLETED ->
FINISH_ROUTE, LEFT_ROUTE -> LEFT_ROUTE, ROUTE_ABORTED -> DISENGAGE; FATAL alert ->
PANIC; SHUTDOWN alert -> SHUTDOWN.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from carma.guidance.state_machine import (
    GuidanceEvent,
    GuidanceState,
    GuidanceStateMachine,
)
from carma.msgs import carma_msgs

__all__ = [
    "ROUTE_EVENTS",
    "ALERT_EVENTS",
    "CRITICAL_CAPABILITIES",
    "EngageReply",
    "Engagement",
    "capability_problem",
    "route_problem",
    "engage_blocker",
]

#: RouteEvent.event -> guidance event.
ROUTE_EVENTS: dict[int, GuidanceEvent] = {
    carma_msgs.RouteEvent.ROUTE_COMPLETED: GuidanceEvent.FINISH_ROUTE,
    carma_msgs.RouteEvent.LEFT_ROUTE: GuidanceEvent.LEFT_ROUTE,
    carma_msgs.RouteEvent.ROUTE_ABORTED: GuidanceEvent.DISENGAGE,
}

#: SystemAlert.type -> guidance event (alerts of other types do not move guidance).
ALERT_EVENTS: dict[int, GuidanceEvent] = {
    carma_msgs.SystemAlert.FATAL: GuidanceEvent.PANIC,
    carma_msgs.SystemAlert.SHUTDOWN: GuidanceEvent.SHUTDOWN,
    carma_msgs.SystemAlert.DRIVERS_READY: GuidanceEvent.FOUND_DRIVERS,
}

#: SystemCapability fields guidance cannot drive automated without.
CRITICAL_CAPABILITIES: tuple[str, ...] = ("position", "forward_sensing", "lon_control")


def capability_problem(capabilities: Any, drivers_ready_at_start: bool) -> str:
    """Why the vehicle cannot drive automated with ``capabilities`` (a SystemCapability, or
    None before the first report); "" when it can.  ``drivers_ready_at_start``: no
    interface manager is expected, so no report is no problem."""
    if capabilities is None:
        return "" if drivers_ready_at_start else "no capability report from the interface manager yet"
    missing = [name for name in CRITICAL_CAPABILITIES if not getattr(capabilities, name)]
    if not missing:
        return ""
    reasons = [r for r in capabilities.reasons if r.split(":", 1)[0].strip() in missing]
    return "; ".join(reasons) if reasons else f"{', '.join(missing)} unavailable"


def route_problem(route_state: Any) -> str:
    """Why the route does not allow engaging (a RouteState, or None); "" when it does."""
    if route_state is None or route_state.state != carma_msgs.RouteState.FOLLOWING_ROUTE:
        return "no active route: select and start a route first"
    if not route_state.position_valid:
        return "the host is not located on the route"
    return ""


def engage_blocker(state_machine: GuidanceStateMachine, collision: str, capability: str, route_state: Any,
                   planning_order: Sequence[str]) -> str:
    """Why guidance cannot engage now ("" when it can), first reason first.

    ``collision``: the collision that blocks engaging ("" for none); ``capability``: see
    :func:`capability_problem`; ``planning_order``: the usable strategic plug-ins.
    """
    if collision:
        return collision
    if capability:
        return capability
    if not state_machine.can_engage():
        return f"cannot engage in state {state_machine.state.value}"
    route = route_problem(route_state)
    if route:
        return route
    if not planning_order:
        return "no guidance plug-in is active and available"
    return ""


@dataclass(frozen=True)
class EngageReply:
    """The engage service's answer (``SetGuidanceEngaged.Response``)."""

    success: bool
    message: str


class Engagement:
    """Drives the guidance state machine from its event sources (see the module doc).

    ``note(text)`` sets guidance's status message (before the transition it explains, so
    the published state carries it); ``arm(enable)`` asks the controller to enable or
    release robotic control; ``blocker()`` says why guidance cannot engage ("" if it can);
    ``on_refused()`` runs when an engage request is refused (the node publishes its state);
    alerts from ``own_source`` (guidance's own) never move the state machine.
    """

    def __init__(self, state_machine: GuidanceStateMachine, note: Callable[[str], None],
                 arm: Callable[[bool], None], blocker: Callable[[], str], on_refused: Callable[[], None],
                 own_source: str = "") -> None:
        self.state_machine = state_machine
        self.own_source = own_source
        self._note = note
        self._arm = arm
        self._blocker = blocker
        self._on_refused = on_refused
        #: The controller reports robotic control armed (enabled, no driver override).
        self.robot_active = False

    def request(self, engage: bool) -> EngageReply:
        """The operator asks to engage (``engage`` True) or to disengage."""
        sm = self.state_machine
        state = sm.state
        if engage:
            if sm.engage_requested:
                return EngageReply(True, f"already {state.value}")
            problem = self._blocker()
            if problem:
                self._on_refused()
                return EngageReply(False, f"cannot engage: {problem}")
            if sm.can(GuidanceEvent.ACTIVATE):
                sm.handle(GuidanceEvent.ACTIVATE)
            self._arm(True)
            if self.robot_active and sm.can(GuidanceEvent.START_ROUTE):
                sm.handle(GuidanceEvent.START_ROUTE)
            return EngageReply(True, "engage requested; waiting for robotic control")
        if sm.can(GuidanceEvent.DISENGAGE):
            self._note("operator disengaged")
            sm.handle(GuidanceEvent.DISENGAGE)
            return EngageReply(True, "disengaged")
        return EngageReply(True, f"not engaged ({state.value})")

    def robot_status(self, robot_enabled: bool, driver_override: bool) -> None:
        """A RobotStatus: armed (``robot_enabled`` without override) is what guidance waits
        for -- the controller applies commands only once it receives them, so waiting for
        ``robot_active`` would wait forever."""
        sm = self.state_machine
        armed = robot_enabled and not driver_override
        was = self.robot_active
        self.robot_active = armed
        if driver_override and sm.state is GuidanceState.ENGAGED:
            self._note("driver override")
            sm.handle(GuidanceEvent.ROBOT_DISABLED)
        elif armed and not was:
            sm.handle(GuidanceEvent.START_ROUTE)
        elif was and not armed:
            sm.handle(GuidanceEvent.ROBOT_DISABLED)

    def route_event(self, event_code: int, route_name: str) -> None:
        """A RouteEvent: the route ended, was left or aborted."""
        event = ROUTE_EVENTS.get(event_code)
        if event is not None:
            self._note(f"route {route_name}: {event.value.lower()}")
            self.state_machine.handle(event)

    def system_alert(self, alert_type: int, source: str, description: str) -> None:
        """A SystemAlert (guidance's own, from ``own_source``, are ignored)."""
        if source == self.own_source:
            return
        event = ALERT_EVENTS.get(alert_type)
        if event is not None:
            if event is not GuidanceEvent.FOUND_DRIVERS:
                self._note(f"{source}: {description}")
            self.state_machine.handle(event)
