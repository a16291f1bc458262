"""CARMA v2's platooning states, the events between them and an explicit transition table.

The table (:data:`TRANSITIONS`) is the whole behaviour: an event fired in a state it does
not list raises :class:`PlatoonStateError`, so a plug-in bug shows at the call instead of
as a vehicle in a state nobody planned.  The machine also owns the platoon id -- the
UUID every STATUS / INFO / DEPART carries as its header's plan id -- and records every
transition with its time for the report.  Pure: time comes in as ``now_s``.
"""

from __future__ import annotations

import enum
import uuid
from collections.abc import Callable
from dataclasses import dataclass

from carma.guidance.plugins import PluginError

__all__ = [
    "TRANSITIONS",
    "PlatoonEvent",
    "PlatoonState",
    "PlatoonStateError",
    "PlatoonStateMachine",
    "Transition",
]


class PlatoonStateError(PluginError):
    """An event was fired in a state where the transition table does not allow it."""


class PlatoonState(enum.Enum):
    """CARMA v2's platooning states."""

    STANDBY = "standby"
    LEADER = "leader"
    LEADER_WAITING = "leader_waiting"
    CANDIDATE_FOLLOWER = "candidate_follower"
    FOLLOWER = "follower"


class PlatoonEvent(enum.Enum):
    """What moves the platooning state machine."""

    ACTIVATE = "activate"                  # the plug-in starts: a lone leader
    DEACTIVATE = "deactivate"              # the plug-in stops, from any state
    JOIN_ACKED = "join_acked"              # our join request was accepted
    JOIN_FAILED = "join_failed"            # NACK, timeout, or the candidate never arrived
    JOINED = "joined"                      # the candidate reached the rear
    ACCEPTED_JOINER = "accepted_joiner"    # as leader, we accepted someone's request
    JOINER_ARRIVED = "joiner_arrived"      # the joiner's STATUS arrived under our platoon id
    WAIT_ENDED = "wait_ended"              # the joiner did not arrive in time
    LEAVE = "leave"                        # the host leaves its platoon
    PROMOTED = "promoted"                  # the leaving leader handed the platoon to us
    PLATOON_LOST = "platoon_lost"          # dissolved, or our leader went silent


S, E = PlatoonState, PlatoonEvent
#: (state, event) -> next state.  Anything absent is an error (DEACTIVATE is allowed everywhere).
TRANSITIONS: dict[tuple[PlatoonState, PlatoonEvent], PlatoonState] = {
    (S.STANDBY, E.ACTIVATE): S.LEADER,
    (S.LEADER, E.JOIN_ACKED): S.CANDIDATE_FOLLOWER,
    (S.LEADER, E.ACCEPTED_JOINER): S.LEADER_WAITING,
    (S.LEADER, E.LEAVE): S.LEADER,
    (S.LEADER_WAITING, E.JOINER_ARRIVED): S.LEADER,
    (S.LEADER_WAITING, E.WAIT_ENDED): S.LEADER,
    (S.LEADER_WAITING, E.LEAVE): S.LEADER,
    (S.CANDIDATE_FOLLOWER, E.JOINED): S.FOLLOWER,
    (S.CANDIDATE_FOLLOWER, E.JOIN_FAILED): S.LEADER,
    (S.FOLLOWER, E.LEAVE): S.LEADER,
    (S.FOLLOWER, E.PROMOTED): S.LEADER,
    (S.FOLLOWER, E.PLATOON_LOST): S.LEADER,
    **{(state, E.DEACTIVATE): S.STANDBY for state in S},
}
#: Transitions after which the host is a lone leader of a fresh platoon id.
_FRESH_PLATOON = {E.ACTIVATE, E.LEAVE, E.PLATOON_LOST}


@dataclass(frozen=True, slots=True)
class Transition:
    """One recorded state change (for the report)."""

    at_s: float
    event: PlatoonEvent
    from_state: PlatoonState
    to_state: PlatoonState
    platoon_id: str
    detail: str = ""


class PlatoonStateMachine:
    """CARMA v2's platooning states over :data:`TRANSITIONS`, with the platoon id.

    Guards: ``JOIN_ACKED`` needs a platoon of one (a platoon of several does not join at
    the rear as a whole here), ``JOINED`` needs the id of the platoon joined.  A new lone
    platoon gets a fresh UUID from ``new_platoon_id`` (inject the router's RNG-drawn ids
    for reproducible runs).
    """

    def __init__(self, new_platoon_id: Callable[[], str] | None = None) -> None:
        self._new_id = new_platoon_id or (lambda: str(uuid.uuid4()))
        self.state = PlatoonState.STANDBY
        self.platoon_id = ""
        self.history: list[Transition] = []

    def can_fire(self, event: PlatoonEvent) -> bool:
        return (self.state, event) in TRANSITIONS

    def fire(self, event: PlatoonEvent, now_s: float, *, platoon_id: str | None = None, platoon_size: int = 1,
             detail: str = "") -> Transition:
        """Apply ``event``; raises :class:`PlatoonStateError` when not allowed or a guard fails."""
        target = TRANSITIONS.get((self.state, event))
        if target is None:
            raise PlatoonStateError(f"platoon state machine: event {event.name} not allowed in {self.state.name}")
        if event is E.JOIN_ACKED and platoon_size != 1:
            raise PlatoonStateError(f"platoon state machine: JOIN_ACKED needs a lone leader, platoon has "
                                    f"{platoon_size} members")
        if event is E.JOINED and not platoon_id:
            raise PlatoonStateError("platoon state machine: JOINED needs the joined platoon's id")
        if event is E.JOINED:
            self.platoon_id = platoon_id or ""
        elif event in _FRESH_PLATOON:
            self.platoon_id = self._new_id()
        elif event is E.DEACTIVATE:
            self.platoon_id = ""
        record = Transition(now_s, event, self.state, target, self.platoon_id, detail)
        self.state = target
        self.history.append(record)
        return record
