"""Platoon states and the join-at-rear negotiation, as pure objects (CARMA v2's rules).

:class:`~carma.plugins.platooning.states.PlatoonStateMachine` (re-exported here) holds
CARMA v2's five states and an explicit transition table.  :class:`PlatoonNegotiator` is
one vehicle's side of platooning -- it decides when to ask to join, answers join requests
as a leader, tracks the negotiation's 5 s timeout, admits the joiner, handles departures
and member loss -- and returns what to send as small typed values (:class:`OutgoingRequest`, :class:`OutgoingResponse`,
:class:`OutgoingOperation`) instead of sending anything.  A guidance plug-in drives it
through the mobility router: it passes each incoming Carma/Platooning message and the
host's state in, with the time as ``now_s``, and sends what comes back
(``router.request(..., timeout_s=...)`` for a request, a
:class:`~carma.guidance.plugins.RequestDecision` for a response, a MobilityOperation whose
header plan id is the platoon id for an operation).

The join at the rear (REFERENCE "Platooning in CARMA v2"):

1. A lone leader (a platoon of one) hears an INFO whose REAR is the vehicle just ahead of
   it and unicasts a joinPlatoonAtRear request to that platoon's leader (urgency 50,
   params ``SIZE:%d,SPEED:%.2f,DTD:%.2f``), unless the sizes cannot fit anyway.
2. The leader accepts when the combined size fits the maximum (10) and the gap from its
   rear member to the joiner is under 90 m or under 15 s at the joiner's speed; it then
   waits (LEADER_WAITING) for the joiner's STATUS under the platoon id.
3. The joiner, on ACK, becomes CANDIDATE_FOLLOWER, closes the gap and, once within
   ``join_gap_m`` of the rear, takes the platoon id (FOLLOWER) and starts its STATUS.
   A NACK (with the leader's reason) leaves it a lone leader; no answer in 5 s is a
   timeout.  A candidate that does not arrive within ``join_completion_timeout_s`` gives up
   (and the waiting leader stops waiting) -- this bound is this platform's, not v2's.
   After a NACK the joiner does not ask the same leader again for 5 s, after a "busy" NACK
   or a timeout (most often a lost frame) for 1 s (also this platform's choice: INFO arrives
   every 200 ms and would otherwise re-trigger it).

The router assigns the request's plan id; the plug-in reports it with
:meth:`PlatoonNegotiator.request_sent`.  Only the first answer from the asked leader under
that plan id counts: answers for other plans, from other senders, repeated or arriving
after the timeout are ignored (and counted in ``log.ignored_responses``).  A leader
answers a repeated request of the joiner it waits for -- or of a current member -- with
the same ACK, since the first answer may have been lost.  NACK reasons are in
:data:`NACK_REASONS` (full platoon, too far, busy, malformed params, joiner not behind).

Leaving: a member broadcasts ``DEPART|NEXT:...`` under the platoon id and becomes a lone
leader of a new platoon.  A leaving leader names the next member as leader when at least
two members remain, else it dissolves the platoon (``NEXT:NONE``).  A follower that loses
its leader (no STATUS for 3 periods) also becomes a lone leader, free to join again.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from carma.msgs import carma_msgs
from carma.plugins.platooning.operations import (
    PLATOONING_STRATEGY,
    InfoParams,
    PlatoonParamsError,
    format_departure,
    format_join_params,
    parse_departure,
    parse_join_params,
    parse_status,
)
from carma.plugins.platooning.roster import (
    MAX_PLATOON_SIZE,
    MISSED_STATUS_PERIODS,
    PlatoonRoster,
)
from carma.plugins.platooning.states import (
    TRANSITIONS,
    PlatoonEvent,
    PlatoonState,
    PlatoonStateError,
    PlatoonStateMachine,
    Transition,
)

__all__ = [
    "JOIN_URGENCY",
    "NACK_REASONS",
    "TRANSITIONS",
    "NegotiationConfig",
    "NegotiationLog",
    "NegotiationOutcome",
    "OutcomeKind",
    "OutgoingOperation",
    "OutgoingRequest",
    "OutgoingResponse",
    "PlatoonEvent",
    "PlatoonNegotiator",
    "PlatoonState",
    "PlatoonStateError",
    "PlatoonStateMachine",
    "Transition",
]

_REQ = carma_msgs.MobilityRequest
_RESP = carma_msgs.MobilityResponse
S, E = PlatoonState, PlatoonEvent
#: Urgency of a join request (CARMA v2).
JOIN_URGENCY = 50


@dataclass(frozen=True, slots=True)
class NegotiationConfig:
    """Negotiation rules (CARMA v2 values unless noted)."""

    max_size: int = MAX_PLATOON_SIZE
    max_join_gap_m: float = 90.0
    max_join_time_gap_s: float = 15.0
    negotiation_timeout_s: float = 5.0
    #: This platform's bound on closing the gap after an ACK (v2 waits on its own timers).
    join_completion_timeout_s: float = 30.0
    #: A candidate becomes a follower within this downtrack gap to the rear (platform choice).
    join_gap_m: float = 30.0
    #: Below this speed the time-gap rule is not used (the gap rule alone decides).
    min_speed_for_time_gap_mps: float = 0.5
    #: After a "busy" NACK (the leader waits for another joiner) or a timeout (a lost frame)
    #: ask that leader again after this long; after other refusals after ``negotiation_timeout_s``.
    busy_retry_s: float = 1.0
    #: A member is lost after this many missed STATUS periods (CARMA v2: 3).
    member_timeout_periods: int = MISSED_STATUS_PERIODS

    def __post_init__(self) -> None:
        if isinstance(self.max_size, bool) or not isinstance(self.max_size, int) or self.max_size < 2:
            raise PlatoonParamsError(f"negotiation config: max_size must be an int >= 2, got {self.max_size!r}")
        if (isinstance(self.member_timeout_periods, bool) or not isinstance(self.member_timeout_periods, int)
                or self.member_timeout_periods < 1):
            raise PlatoonParamsError(f"negotiation config: member_timeout_periods must be an int >= 1, got "
                                     f"{self.member_timeout_periods!r}")
        for name in ("max_join_gap_m", "max_join_time_gap_s", "negotiation_timeout_s",
                     "join_completion_timeout_s", "join_gap_m", "min_speed_for_time_gap_mps", "busy_retry_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise PlatoonParamsError(f"negotiation config: {name} must be > 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class OutgoingRequest:
    """A MobilityRequest to send (the router assigns its plan id: report it with ``request_sent``)."""

    recipient_id: str
    plan_type: int
    urgency: int
    params: str
    timeout_s: float
    strategy: str = PLATOONING_STRATEGY


@dataclass(frozen=True, slots=True)
class OutgoingResponse:
    """The answer to a request: accepted or not, with a MobilityResponse reason code and why."""

    recipient_id: str
    plan_id: str
    accepted: bool
    reason: int
    detail: str
    plan_type: int = _REQ.PLAN_JOIN_PLATOON_AT_REAR
    urgency: int = JOIN_URGENCY


@dataclass(frozen=True, slots=True)
class OutgoingOperation:
    """A MobilityOperation to broadcast; ``plan_id`` is the platoon id the header must carry."""

    plan_id: str
    params: str
    strategy: str = PLATOONING_STRATEGY


class OutcomeKind(enum.Enum):
    ACCEPTED = "accepted"
    REJECTED = "rejected"
    TIMED_OUT = "timed_out"


@dataclass(frozen=True, slots=True)
class NegotiationOutcome:
    """How the host's join request ended (``reason`` is the leader's code on REJECTED)."""

    kind: OutcomeKind
    plan_id: str
    leader_id: str
    platoon_id: str
    at_s: float
    reason: int | None = None


@dataclass(slots=True)
class _OwnRequest:
    leader_id: str
    platoon_id: str
    rear_bsm_id: str
    deadline_s: float
    plan_id: str | None = None


@dataclass(slots=True)
class _Waiting:
    joiner_id: str
    plan_id: str
    deadline_s: float


@dataclass(slots=True)
class _Candidate:
    leader_id: str
    platoon_id: str
    deadline_s: float


@dataclass(slots=True)
class NegotiationLog:
    """What the report shows: the host's join outcomes, the answers it gave, members it lost (time, id)."""

    outcomes: list[NegotiationOutcome] = field(default_factory=list)
    answered: list[OutgoingResponse] = field(default_factory=list)
    lost: list[tuple[float, str]] = field(default_factory=list)
    ignored_responses: int = 0


#: Reason codes a leader NACKs with (MobilityResponse.REASON_*), by cause.
NACK_REASONS = {
    "busy": _RESP.REASON_OTHERWISE_ENGAGED,      # not a free leader (waiting, candidate, follower)
    "malformed": _RESP.REASON_PLAN_UNCLEAR,      # the request's params did not parse
    "full": _RESP.REASON_PLAN_CONFLICT,          # the combined size exceeds the maximum
    "too_far": _RESP.REASON_INSUFFICIENT_TIME,   # the gap is 90 m or more and 15 s or more
    "not_behind": _RESP.REASON_SAFETY_VIOLATION, # the joiner is not behind the rear member
}


class PlatoonNegotiator:
    """One vehicle's platooning logic: states, roster and negotiations; see the module docstring.

    Feed it the host's state (:meth:`update_host`), every Carma/Platooning message
    (:meth:`on_info`, :meth:`on_status`, :meth:`on_join_request`, :meth:`on_response`,
    :meth:`on_departure`), the candidate's gap (:meth:`candidate_progress`) and the clock
    (:meth:`tick`).  Malformed STATUS / DEPART strings raise :class:`PlatoonParamsError`
    (the caller counts and drops them); a malformed join request is NACKed instead.
    """

    def __init__(self, host_static_id: str, host_bsm_id: str = "", config: NegotiationConfig | None = None,
                 new_platoon_id: Callable[[], str] | None = None) -> None:
        self.config = config or NegotiationConfig()
        self.host_static_id = host_static_id
        self.machine = PlatoonStateMachine(new_platoon_id)
        self.roster = PlatoonRoster(host_static_id, host_bsm_id, self.config.max_size,
                                    missed_periods=self.config.member_timeout_periods)
        self.log = NegotiationLog()
        self._own: _OwnRequest | None = None
        self._waiting: _Waiting | None = None
        self._candidate: _Candidate | None = None
        self._leader_id = host_static_id
        self._follower_since_s = 0.0
        self._blocked_until_s: dict[str, float] = {}

    # -- state ----------------------------------------------------------------------------
    @property
    def state(self) -> PlatoonState:
        return self.machine.state

    @property
    def platoon_id(self) -> str:
        return self.machine.platoon_id

    @property
    def pending_request(self) -> str | None:
        """Plan id of the host's join request still waiting for an answer (None: none)."""
        return self._own.plan_id if self._own is not None else None

    @property
    def leader_id(self) -> str:
        """Static id of the host's platoon leader (the host itself unless it follows)."""
        return self._leader_id

    def activate(self, now_s: float) -> Transition:
        """The plug-in starts: the host is the lone leader of a fresh platoon."""
        self._leader_id = self.host_static_id
        return self.machine.fire(E.ACTIVATE, now_s)

    def deactivate(self, now_s: float) -> Transition:
        """The plug-in stops: drop every negotiation and member (announce with :meth:`leave` first)."""
        self._own = self._waiting = self._candidate = None
        self.roster.clear()
        return self.machine.fire(E.DEACTIVATE, now_s)

    def update_host(self, downtrack_m: float, speed_mps: float, cmd_speed_mps: float, now_s: float,
                    accel_mps2: float | None = None) -> None:
        self.roster.update_host(downtrack_m, speed_mps, cmd_speed_mps, now_s, accel_mps2)

    # -- joiner side ----------------------------------------------------------------------
    def on_info(self, sender_id: str, plan_id: str, info: InfoParams, front_bsm_id: str | None,
                now_s: float) -> OutgoingRequest | None:
        """A leader's INFO: ask to join its platoon when its rear is the vehicle just ahead of the host."""
        host = self.roster.get(self.host_static_id)
        if (self.state is not S.LEADER or self.roster.size != 1 or self._own is not None or self._waiting
                or host is None or not plan_id or plan_id == self.platoon_id or not front_bsm_id
                or info.rear_bsm_id != front_bsm_id or info.downtrack_m <= host.downtrack_m
                or info.size + 1 > self.config.max_size or now_s < self._blocked_until_s.get(sender_id, -math.inf)):
            return None
        self._own = _OwnRequest(sender_id, plan_id, info.rear_bsm_id, now_s + self.config.negotiation_timeout_s)
        return OutgoingRequest(sender_id, _REQ.PLAN_JOIN_PLATOON_AT_REAR, JOIN_URGENCY,
                               format_join_params(1, host.speed_mps, host.downtrack_m),
                               self.config.negotiation_timeout_s)

    def request_sent(self, plan_id: str, now_s: float) -> None:
        """The request from :meth:`on_info` went out under ``plan_id`` (the router's id for it)."""
        if self._own is None:
            raise PlatoonStateError(f"platoon negotiator: request_sent({plan_id!r}) with no join request pending")
        self._own.plan_id = plan_id

    def on_response(self, sender_id: str, plan_id: str, accepted: bool, reason: int,
                    now_s: float) -> NegotiationOutcome | None:
        """The leader's answer.  Responses for other plans, from others, duplicates and late ones are ignored."""
        own = self._own
        if own is None or own.plan_id is None or plan_id != own.plan_id or sender_id != own.leader_id:
            self.log.ignored_responses += 1
            return None
        self._own = None
        if accepted:
            self.machine.fire(E.JOIN_ACKED, now_s, platoon_size=self.roster.size, detail=f"leader {sender_id}")
            self._candidate = _Candidate(sender_id, own.platoon_id, now_s + self.config.join_completion_timeout_s)
            return self._outcome(OutcomeKind.ACCEPTED, own, plan_id, now_s)
        # a busy leader (waiting for another joiner) is worth asking again soon; any other
        # refusal would come again, so the same leader is left alone for the timeout
        wait = self.config.busy_retry_s if reason == _RESP.REASON_OTHERWISE_ENGAGED else \
            self.config.negotiation_timeout_s
        self._blocked_until_s[sender_id] = now_s + wait
        return self._outcome(OutcomeKind.REJECTED, own, plan_id, now_s, reason)

    def candidate_progress(self, gap_to_rear_m: float, now_s: float) -> bool:
        """The candidate's gap to the platoon's rear (m); True once it has joined (now a FOLLOWER)."""
        candidate = self._candidate
        if self.state is not S.CANDIDATE_FOLLOWER or candidate is None:
            return False
        if not (math.isfinite(gap_to_rear_m) and gap_to_rear_m <= self.config.join_gap_m):
            return False
        self._candidate = None
        self.machine.fire(E.JOINED, now_s, platoon_id=candidate.platoon_id, detail=f"leader {candidate.leader_id}")
        self._leader_id = candidate.leader_id
        self._follower_since_s = now_s
        return True

    def _outcome(self, kind: OutcomeKind, own: _OwnRequest, plan_id: str, now_s: float,
                 reason: int | None = None) -> NegotiationOutcome:
        outcome = NegotiationOutcome(kind, plan_id, own.leader_id, own.platoon_id, now_s, reason)
        self.log.outcomes.append(outcome)
        return outcome

    # -- leader side ----------------------------------------------------------------------
    def on_join_request(self, sender_id: str, plan_id: str, params: str, now_s: float) -> OutgoingResponse:
        """Answer a joinPlatoonAtRear request by CARMA v2's rules (size fits; gap < 90 m or < 15 s)."""
        waiting = self._waiting
        if waiting is not None and waiting.joiner_id == sender_id:
            # the joiner asks again: our ACK was lost (or it timed out waiting for it); answer
            # the new plan id too, and count the wait from now
            waiting.plan_id = plan_id
            waiting.deadline_s = now_s + self.config.join_completion_timeout_s
            return self._answer(sender_id, plan_id, True, _RESP.REASON_ACCEPTED, "accepted (repeated request)")
        if sender_id in self.roster and sender_id != self.host_static_id:
            return self._answer(sender_id, plan_id, True, _RESP.REASON_ACCEPTED, "already a member")
        if self.state is not S.LEADER or self._own is not None:
            return self._nack(sender_id, plan_id, "busy", f"not a free leader ({self.state.name})")
        try:
            join = parse_join_params(params)
        except PlatoonParamsError as exc:
            return self._nack(sender_id, plan_id, "malformed", str(exc))
        combined = self.roster.size + join.size
        if combined > self.config.max_size:
            return self._nack(sender_id, plan_id, "full",
                              f"platoon full: {self.roster.size} + {join.size} > {self.config.max_size}")
        rear = self.roster.rear
        if rear is None:
            return self._nack(sender_id, plan_id, "busy", "host state unknown")
        gap_m = rear.downtrack_m - join.downtrack_m
        if gap_m < 0.0:
            return self._nack(sender_id, plan_id, "not_behind", f"joiner {-gap_m:.1f} m ahead of the rear")
        time_gap_s = gap_m / join.speed_mps if join.speed_mps >= self.config.min_speed_for_time_gap_mps else math.inf
        if not (gap_m < self.config.max_join_gap_m or time_gap_s < self.config.max_join_time_gap_s):
            return self._nack(sender_id, plan_id, "too_far", f"gap {gap_m:.1f} m / {time_gap_s:.1f} s")
        self.machine.fire(E.ACCEPTED_JOINER, now_s, detail=f"joiner {sender_id}")
        self._waiting = _Waiting(sender_id, plan_id, now_s + self.config.join_completion_timeout_s)
        return self._answer(sender_id, plan_id, True, _RESP.REASON_ACCEPTED,
                            f"accepted: gap {gap_m:.1f} m, size {combined}")

    def _nack(self, sender_id: str, plan_id: str, cause: str, detail: str) -> OutgoingResponse:
        return self._answer(sender_id, plan_id, False, NACK_REASONS[cause], detail)

    def _answer(self, sender_id: str, plan_id: str, accepted: bool, reason: int, detail: str) -> OutgoingResponse:
        response = OutgoingResponse(sender_id, plan_id, accepted, reason, detail)
        self.log.answered.append(response)
        return response

    # -- every member ---------------------------------------------------------------------
    def on_status(self, sender_id: str, sender_bsm_id: str, plan_id: str, params: str, now_s: float) -> bool:
        """A STATUS: recorded when it carries the host's platoon id.  True if recorded."""
        if not plan_id or plan_id != self.platoon_id or self.state is S.STANDBY:
            return False
        status = parse_status(params)
        if not self.roster.update_status(sender_id, sender_bsm_id, status, now_s):
            return False
        waiting = self._waiting
        if self.state is S.LEADER_WAITING and waiting is not None and waiting.joiner_id == sender_id:
            self._waiting = None
            self.machine.fire(E.JOINER_ARRIVED, now_s, detail=f"joiner {sender_id}")
        return True

    def on_departure(self, sender_id: str, plan_id: str, params: str, now_s: float) -> Transition | None:
        """A member's ``DEPART`` notice under the host's platoon id."""
        if not plan_id or plan_id != self.platoon_id or sender_id == self.host_static_id:
            return None
        departure = parse_departure(params)
        self.roster.remove(sender_id)
        if self.state is not S.FOLLOWER or sender_id != self._leader_id:
            return None
        if departure.next_leader_id == self.host_static_id:
            self._leader_id = self.host_static_id
            return self.machine.fire(E.PROMOTED, now_s, detail=f"from {sender_id}")
        if departure.next_leader_id is None:
            return self._lose_platoon(now_s, f"dissolved by {sender_id}")
        self._leader_id = departure.next_leader_id
        return None

    def leave(self, now_s: float, dissolve: bool = False) -> OutgoingOperation | None:
        """The host leaves: the departure notice to broadcast (None when alone; a candidate just gives up).

        A leaving leader hands the platoon to the next member, or with ``dissolve`` (or only one
        member left) dissolves it: every member becomes a lone vehicle again."""
        if self.state is S.CANDIDATE_FOLLOWER:
            self._candidate = None
            self.machine.fire(E.JOIN_FAILED, now_s, detail="left before joining")
            return None
        if self.state not in (S.FOLLOWER, S.LEADER, S.LEADER_WAITING) or self.roster.size < 2:
            return None
        next_id: str | None = None
        if self.state is not S.FOLLOWER and self.roster.size >= 3 and not dissolve:
            next_id = self.roster.members[1].static_id
        notice = OutgoingOperation(self.platoon_id, format_departure(next_id))
        self._waiting = None
        self.roster.clear()
        self._leader_id = self.host_static_id
        self.machine.fire(E.LEAVE, now_s, detail=f"next leader {next_id or 'none'}")
        return notice

    def _lose_platoon(self, now_s: float, detail: str) -> Transition:
        self.roster.clear()
        self._leader_id = self.host_static_id
        return self.machine.fire(E.PLATOON_LOST, now_s, detail=detail)

    def tick(self, now_s: float) -> list[NegotiationOutcome]:
        """Apply timeouts: the join request (5 s), the candidate and the waiting leader, lost members."""
        outcomes: list[NegotiationOutcome] = []
        own = self._own
        if own is not None and now_s >= own.deadline_s:
            self._own = None
            # no answer at all is most often a lost frame: ask again soon
            self._blocked_until_s[own.leader_id] = now_s + self.config.busy_retry_s
            outcomes.append(self._outcome(OutcomeKind.TIMED_OUT, own, own.plan_id or "", now_s))
        if self._candidate is not None and now_s >= self._candidate.deadline_s:
            self._candidate = None
            self.machine.fire(E.JOIN_FAILED, now_s, detail="did not reach the rear in time")
        if self._waiting is not None and now_s >= self._waiting.deadline_s:
            joiner = self._waiting.joiner_id
            self._waiting = None
            self.machine.fire(E.WAIT_ENDED, now_s, detail=f"joiner {joiner} did not arrive")
        lost = self.roster.expire(now_s)
        self.log.lost.extend((now_s, member.static_id) for member in lost)
        if self.state is S.FOLLOWER:
            leader_gone = any(m.static_id == self._leader_id for m in lost) or (
                self._leader_id not in self.roster
                and now_s - self._follower_since_s > self.roster.member_timeout_s + 1e-9)
            if leader_gone:
                self._lose_platoon(now_s, f"leader {self._leader_id} silent")
        return outcomes

