"""The guidance state machine (CARMA v2 names and transitions).

::

    STARTUP --FOUND_DRIVERS--> DRIVERS_READY --ACTIVATE--> ACTIVE --START_ROUTE--> ENGAGED
    ENGAGED --ROBOT_DISABLED--> INACTIVE --START_ROUTE--> ENGAGED
    ACTIVE / INACTIVE / ENGAGED --DISENGAGE | LEFT_ROUTE | FINISH_ROUTE--> DRIVERS_READY
    any state --PANIC | SHUTDOWN--> SHUTDOWN

ACTIVATE is the operator's engage request (an active route is required), START_ROUTE
the controller reporting robotic control active, ROBOT_DISABLED the driver taking
over, DISENGAGE the operator's disengage, LEFT_ROUTE / FINISH_ROUTE the route, PANIC a
FATAL system alert.  Events not listed for a state are ignored (v2 behaviour) and
reported as such.  Each transition yields a :class:`GuidanceAction` telling the
components what to do.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass


class GuidanceState(enum.Enum):
    """States of guidance."""

    STARTUP = "STARTUP"
    DRIVERS_READY = "DRIVERS_READY"
    ACTIVE = "ACTIVE"
    ENGAGED = "ENGAGED"
    INACTIVE = "INACTIVE"
    SHUTDOWN = "SHUTDOWN"


class GuidanceEvent(enum.Enum):
    """Events guidance reacts to."""

    FOUND_DRIVERS = "FOUND_DRIVERS"
    ACTIVATE = "ACTIVATE"
    START_ROUTE = "START_ROUTE"
    FINISH_ROUTE = "FINISH_ROUTE"
    LEFT_ROUTE = "LEFT_ROUTE"
    DISENGAGE = "DISENGAGE"
    ROBOT_DISABLED = "ROBOT_DISABLED"
    PANIC = "PANIC"
    SHUTDOWN = "SHUTDOWN"


class GuidanceAction(enum.Enum):
    """What a transition asks the guidance components to do."""

    INITIALIZE = "INITIALIZE"  # drivers ready: start plug-ins
    ACTIVATE = "ACTIVATE"  # engage requested: arm the controller
    ENGAGE = "ENGAGE"  # robotic control active: plan and execute
    DEACTIVATE = "DEACTIVATE"  # driver took over: stop commanding, keep the route
    RESTART = "RESTART"  # back to DRIVERS_READY: drop trajectories, release the controller
    PANIC_SHUTDOWN = "PANIC_SHUTDOWN"
    SHUTDOWN = "SHUTDOWN"


S, E, A = GuidanceState, GuidanceEvent, GuidanceAction
_LEAVE_ROUTE = (E.LEFT_ROUTE, E.DISENGAGE, E.FINISH_ROUTE)

#: (state, event) -> (next state, action) for every transition that is not ignored.
GUIDANCE_TRANSITIONS: dict[tuple[GuidanceState, GuidanceEvent], tuple[GuidanceState, GuidanceAction]] = {
    (S.STARTUP, E.FOUND_DRIVERS): (S.DRIVERS_READY, A.INITIALIZE),
    (S.DRIVERS_READY, E.ACTIVATE): (S.ACTIVE, A.ACTIVATE),
    (S.ACTIVE, E.START_ROUTE): (S.ENGAGED, A.ENGAGE),
    (S.INACTIVE, E.START_ROUTE): (S.ENGAGED, A.ENGAGE),
    (S.ENGAGED, E.ROBOT_DISABLED): (S.INACTIVE, A.DEACTIVATE),
    **{(state, event): (S.DRIVERS_READY, A.RESTART) for state in (S.ACTIVE, S.INACTIVE, S.ENGAGED) for event in _LEAVE_ROUTE},
    **{(state, E.PANIC): (S.SHUTDOWN, A.PANIC_SHUTDOWN) for state in GuidanceState if state is not S.SHUTDOWN},
    **{(state, E.SHUTDOWN): (S.SHUTDOWN, A.SHUTDOWN) for state in GuidanceState if state is not S.SHUTDOWN},
}
del S, E, A

#: States an engage request has already reached: ACTIVE (waiting for robotic control) and
#: ENGAGED -- the targets of the table's ACTIVATE and START_ROUTE transitions.
ENGAGE_REQUESTED_STATES: frozenset[GuidanceState] = frozenset(
    target for (_, event), (target, _) in GUIDANCE_TRANSITIONS.items()
    if event in (GuidanceEvent.ACTIVATE, GuidanceEvent.START_ROUTE))


@dataclass(frozen=True)
class GuidanceTransition:
    """The outcome of one event: ``action`` is None when the event was ignored."""

    previous: GuidanceState
    event: GuidanceEvent
    state: GuidanceState
    action: GuidanceAction | None

    @property
    def changed(self) -> bool:
        """True when the event moved the state machine."""
        return self.action is not None


Listener = Callable[[GuidanceTransition], None]


class GuidanceStateMachine:
    """Holds guidance's state; listeners hear about every transition that is not ignored."""

    def __init__(self) -> None:
        self._state = GuidanceState.STARTUP
        self._listeners: list[Listener] = []

    @property
    def state(self) -> GuidanceState:
        """Current state."""
        return self._state

    def add_listener(self, listener: Listener) -> None:
        """Call ``listener(transition)`` after each transition."""
        self._listeners.append(listener)

    def can(self, event: GuidanceEvent) -> bool:
        """True when ``event`` would cause a transition now."""
        return (self._state, event) in GUIDANCE_TRANSITIONS

    @property
    def engage_requested(self) -> bool:
        """True when an engage request has already been acted on (ACTIVE or ENGAGED)."""
        return self._state in ENGAGE_REQUESTED_STATES

    def can_engage(self) -> bool:
        """True when an engage request can move guidance toward ENGAGED now (or already has)."""
        return self.engage_requested or self.can(GuidanceEvent.ACTIVATE) or self.can(GuidanceEvent.START_ROUTE)

    def handle(self, event: GuidanceEvent) -> GuidanceTransition:
        """Apply ``event``; ignored events return a transition with ``action`` None."""
        previous = self._state
        entry = GUIDANCE_TRANSITIONS.get((previous, event))
        if entry is None:
            return GuidanceTransition(previous, event, previous, None)
        self._state, action = entry
        transition = GuidanceTransition(previous, event, self._state, action)
        for listener in list(self._listeners):
            listener(transition)
        return transition


__all__ = [
    "GuidanceState",
    "GuidanceEvent",
    "GuidanceAction",
    "GUIDANCE_TRANSITIONS",
    "ENGAGE_REQUESTED_STATES",
    "GuidanceTransition",
    "GuidanceStateMachine",
]
