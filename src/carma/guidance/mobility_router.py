"""Mobility router: routes mobility messages inside Guidance and answers requests.

Incoming messages are first filtered: a message is for this host when its recipient is
the host's static id or the broadcast id; anything else (and the host's own messages
echoed back) is dropped.  What remains is routed by strategy string
("Carma/LaneChange", "Carma/Platooning", ...) to the handlers registered for it.

Requests.  Before the handlers see an incoming request, its trajectory (if any) is
checked against the host plan by the :class:`ConflictDetector`; each handler gets the
request and the conflicts found and returns a :class:`RequestDecision` -- ACK, NACK or
no response.  Several handlers for one strategy combine as: any NACK wins, else any
ACK, else no response.  A request that is not NACKed is stored in the detector as a
requested path, so the conflict handler (Yield) plans around what the host agreed to.

Outgoing requests.  :meth:`MobilityRouter.send_request` publishes a request and tracks
it by plan id until it resolves.  A unicast request resolves on its first ACK or NACK,
and as *rejected* when no answer arrives in time; a broadcast request resolves as
*rejected* on the first NACK and otherwise as *accepted* when the wait ends.

Host path.  :meth:`MobilityRouter.set_host_plan` gives the router the host's planned
path in route space.  The router publishes it as a MobilityPath on change and every
``path_period_s`` (3 s), sampled 0.1 s apart from "now", at most 60 points.

Transport.  The router never touches a transport: it gets an :class:`MobilityOutbox`
of publish functions and a :class:`MobilityMessages` adapter that builds and reads the
message objects; the guidance node provides both (through the plug-in service locator).
Time is passed in (``now``, seconds).
"""

from __future__ import annotations

import math
import uuid
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from carma.guidance.conflict_detector import (
    PATH_POINT_PERIOD_S,
    ConflictDetector,
    ConflictSpace,
    RoutePath,
    ToRouteSpace,
    ToRouteSpaceMany,
    route_path_from_ecef,
)
from carma.guidance.errors import GuidanceError
from carma.guidance.mobility_messages import (
    DEFAULT_REQUEST_EXPIRATION_S,
    CarmaMobilityMessages,
    MobilityAnswer,
    MobilityMessages,
    PathGeometry,
    RequestDecision,
    ResponseReason,
    ResponseRepeat,
)

__all__ = [
    "MobilityRouterError",
    "MobilityAnswer",
    "ResponseReason",
    "ResponseRepeat",
    "RequestDecision",
    "RequestOutcome",
    "MobilityRouterConfig",
    "MobilityOutbox",
    "MobilityMessages",
    "CarmaMobilityMessages",
    "PathGeometry",
    "ToEcef",
    "ToEcefMany",
    "RequestHandler",
    "MobilityRouter",
    "sample_host_path",
    "DEFAULT_REQUEST_EXPIRATION_S",
]


class MobilityRouterError(GuidanceError):
    """A mobility message, handler registration or router configuration is invalid."""


@dataclass(frozen=True, slots=True)
class RequestOutcome:
    """How an outgoing request resolved."""

    plan_id: str
    accepted: bool
    broadcast: bool
    timed_out: bool
    acked_by: tuple[str, ...]
    nacked_by: tuple[str, ...]
    responses: tuple[Any, ...]


@dataclass(frozen=True, slots=True)
class MobilityRouterConfig:
    """Router settings (CARMA v2 defaults)."""

    host_static_id: str
    host_bsm_id: str = "00000000"
    broadcast_ids: tuple[str, ...] = ("UNSET", "")
    request_timeout_s: float = 1.5
    path_period_s: float = 3.0
    path_max_points: int = 60
    path_point_period_s: float = PATH_POINT_PERIOD_S

    def __post_init__(self) -> None:
        if not self.host_static_id or self.host_static_id in self.broadcast_ids:
            raise MobilityRouterError(
                f"mobility router config: host_static_id must be a non-broadcast id, got {self.host_static_id!r}"
            )
        for name in ("request_timeout_s", "path_period_s", "path_point_period_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise MobilityRouterError(f"mobility router config: {name} must be > 0, got {value!r}")
        if self.path_max_points < 1:
            raise MobilityRouterError(
                f"mobility router config: path_max_points must be >= 1, got {self.path_max_points!r}"
            )

    @property
    def broadcast_id(self) -> str:
        """The recipient id this host writes on broadcast messages."""
        return self.broadcast_ids[0]


@dataclass(frozen=True, slots=True)
class MobilityOutbox:
    """Publish functions for the four outgoing mobility message kinds."""

    request: Callable[[Any], None]
    response: Callable[[Any], None]
    path: Callable[[Any], None]
    operation: Callable[[Any], None] = lambda _msg: None


class ToEcef(Protocol):
    """Converts route space (downtrack_m, crosstrack_m) to ECEF (m)."""

    def __call__(self, downtrack_m: float, crosstrack_m: float) -> tuple[float, float, float]: ...


class ToEcefMany(Protocol):
    """Converts route-space arrays (downtrack_m, crosstrack_m) to ECEF positions: an (N, 3) array (m)."""

    def __call__(self, downtrack_m: np.ndarray, crosstrack_m: np.ndarray) -> np.ndarray: ...


#: A request handler gets the request and the conflicts its path has with the host plan.
#: It returns a RequestDecision or MobilityAnswer, or -- what plug-ins, which do not
#: import this module, return -- True (ACK), False (NACK; reason planConflict when the
#: path conflicts) or None (no response).
RequestHandler = Callable[[Any, Sequence[ConflictSpace]], "RequestDecision | MobilityAnswer | bool | None"]
MessageHandler = Callable[[Any], None]
OutcomeCallback = Callable[[RequestOutcome], None]


def sample_host_path(plan: RoutePath, now: float, period_s: float = PATH_POINT_PERIOD_S,
                     max_points: int = 60) -> RoutePath:
    """The part of ``plan`` from ``now`` (or its start, if later), ``period_s`` apart, at most ``max_points``.

    Downtrack and crosstrack are interpolated linearly in time; nothing past the plan's end.
    """
    if len(plan) == 0 or plan.end_time_s < now:
        return RoutePath.empty()
    t0 = max(now, float(plan.time_s[0]))
    n = min(max_points, int(math.floor((plan.end_time_s - t0) / period_s + 1e-9)) + 1)
    times = t0 + period_s * np.arange(n)
    if len(plan) == 1:
        return RoutePath(times[:1], plan.downtrack_m[:1], plan.crosstrack_m[:1])
    return RoutePath(times, np.interp(times, plan.time_s, plan.downtrack_m),
                     np.interp(times, plan.time_s, plan.crosstrack_m))


@dataclass
class _Pending:
    plan_id: str
    strategy: str
    broadcast: bool
    deadline_s: float
    on_outcome: OutcomeCallback | None
    acked_by: list[str] = field(default_factory=list)
    nacked_by: list[str] = field(default_factory=list)
    responses: list[Any] = field(default_factory=list)
    message: Any = None


@dataclass
class RouterStats:
    """Counters of what the router did with incoming messages."""

    received: int = 0
    dropped_not_for_host: int = 0
    dropped_own: int = 0
    unhandled: int = 0
    acks_sent: int = 0
    nacks_sent: int = 0
    paths_published: int = 0
    handler_errors: int = 0
    unlocated_paths: int = 0


class MobilityRouter:
    """Routes incoming mobility messages to per-strategy handlers and answers requests.

    ``to_route_space`` converts incoming paths for the conflict detector point by point,
    ``to_route_space_many`` (preferred when given) a whole path in one call; ``to_ecef``
    (point by point) or ``to_ecef_many`` (preferred, one call) converts the host plan for
    publication; they come from the route package and may
    raise a :class:`GuidanceError` (no active route): the path is then treated as absent.  Plan ids
    are drawn from ``rng`` (default: seeded from the host id, so runs repeat).  A handler
    that raises is reported to ``on_handler_error(strategy, exc)`` and counts as no
    response (without that callback the exception propagates).  Without
    either converter incoming paths are not checked; without either ECEF converter no host path
    is published.
    """

    def __init__(self, config: MobilityRouterConfig, outbox: MobilityOutbox, messages: MobilityMessages,
                 conflict_detector: ConflictDetector | None = None,
                 to_route_space: ToRouteSpace | None = None,
                 to_ecef: ToEcef | None = None, rng: np.random.Generator | None = None,
                 on_handler_error: Callable[[str, Exception], None] | None = None,
                 to_route_space_many: ToRouteSpaceMany | None = None,
                 to_ecef_many: ToEcefMany | None = None) -> None:
        self.config = config
        self._on_handler_error = on_handler_error
        self._rng = rng if rng is not None else np.random.default_rng(zlib.crc32(config.host_static_id.encode()))
        self._host_plan_id = ""
        self.outbox = outbox
        self.messages = messages
        self.conflict_detector = conflict_detector if conflict_detector is not None else ConflictDetector()
        self.to_route_space = to_route_space
        self.to_route_space_many = to_route_space_many
        self.to_ecef = to_ecef
        self.to_ecef_many = to_ecef_many
        self.stats = RouterStats()
        self._request_handlers: dict[str, list[RequestHandler]] = {}
        self._response_handlers: dict[str, list[MessageHandler]] = {}
        self._operation_handlers: dict[str, list[MessageHandler]] = {}
        self._path_handlers: list[MessageHandler] = []
        self._pending: dict[str, _Pending] = {}
        self._host_plan = RoutePath.empty()
        self._last_path_pub_s = -math.inf
        self._path_dirty = False

    # -- registration ---------------------------------------------------------------
    def register_request_handler(self, strategy: str, handler: RequestHandler) -> None:
        """Call ``handler(request, conflicts)`` for each incoming request of ``strategy``."""
        self._check_strategy(strategy)
        self._request_handlers.setdefault(strategy, []).append(handler)

    def register_response_handler(self, strategy: str, handler: MessageHandler) -> None:
        """Call ``handler(response)`` for responses to this host's requests of ``strategy``."""
        self._check_strategy(strategy)
        self._response_handlers.setdefault(strategy, []).append(handler)

    def register_operation_handler(self, strategy: str, handler: MessageHandler) -> None:
        """Call ``handler(operation)`` for each incoming MobilityOperation of ``strategy``."""
        self._check_strategy(strategy)
        self._operation_handlers.setdefault(strategy, []).append(handler)

    def register_path_handler(self, handler: MessageHandler) -> None:
        """Call ``handler(path)`` for each incoming MobilityPath (after the detector has it)."""
        self._path_handlers.append(handler)

    def unregister(self, handler: Callable[..., Any]) -> None:
        """Remove ``handler`` from every registration."""
        for table in (self._request_handlers, self._response_handlers, self._operation_handlers):
            for handlers in table.values():
                while handler in handlers:
                    handlers.remove(handler)
        while handler in self._path_handlers:
            self._path_handlers.remove(handler)

    @staticmethod
    def _check_strategy(strategy: str) -> None:
        if not isinstance(strategy, str) or not (2 <= len(strategy) <= 50):
            raise MobilityRouterError(f"mobility router: strategy must be a 2..50 character string, got {strategy!r}")

    # -- filtering ------------------------------------------------------------------
    def is_broadcast(self, recipient_id: str) -> bool:
        """True if ``recipient_id`` addresses everyone."""
        return recipient_id in self.config.broadcast_ids

    def is_broadcast_message(self, msg: Any) -> bool:
        """True if ``msg`` is addressed to everyone (so silence answers yes)."""
        return self.is_broadcast(self.messages.recipient(msg))

    def _accept(self, msg: Any) -> bool:
        self.stats.received += 1
        if self.messages.sender(msg) == self.config.host_static_id:
            self.stats.dropped_own += 1
            return False
        recipient = self.messages.recipient(msg)
        if recipient != self.config.host_static_id and not self.is_broadcast(recipient):
            self.stats.dropped_not_for_host += 1
            return False
        return True

    # -- incoming -------------------------------------------------------------------
    def handle_request(self, request: Any, now: float) -> RequestDecision | None:
        """Route an incoming request; publish the combined answer.  Returns it (None if dropped)."""
        if not self._accept(request):
            return None
        strategy = self.messages.strategy(request)
        handlers = list(self._request_handlers.get(strategy, ()))
        if not handlers:
            self.stats.unhandled += 1
            return None
        path = self._route_path(request)
        conflicts = self.conflict_detector.check(path, now, self.messages.sender(request)) if path else []
        decisions = []
        for handler in handlers:
            try:
                decisions.append(_as_decision(handler(request, conflicts), bool(conflicts)))
            except Exception as exc:  # a plug-in's handler failed: isolate it from the others
                self._handler_failed(strategy, exc)
        decision = _combine(decisions)
        if decision.answer is not MobilityAnswer.NACK and path is not None and len(path):
            self.conflict_detector.add_requested_path(
                self.messages.plan_id(request), self.messages.sender(request), path, now)
        if decision.answer is not MobilityAnswer.NO_RESPONSE:
            self.outbox.response(self.messages.make_response(
                request, self.config.host_static_id, self.config.host_bsm_id, decision, now))
            if decision.answer is MobilityAnswer.ACK:
                self.stats.acks_sent += 1
            else:
                self.stats.nacks_sent += 1
        return decision

    def handle_response(self, response: Any, now: float) -> None:
        """Record a response to one of this host's requests and resolve it when decided."""
        if not self._accept(response):
            return
        pending = self._pending.get(self.messages.plan_id(response))
        if pending is None:
            self.stats.unhandled += 1
            return
        sender = self.messages.sender(response)
        pending.responses.append(response)
        for handler in list(self._response_handlers.get(pending.strategy, ())):
            self._call(pending.strategy, handler, response)
        if self.messages.is_accepted(response):
            pending.acked_by.append(sender)
            if not pending.broadcast:
                self._resolve(pending, accepted=True, timed_out=False)
        else:
            pending.nacked_by.append(sender)
            self._resolve(pending, accepted=False, timed_out=False)

    def handle_path(self, path_msg: Any, now: float) -> list[ConflictSpace]:
        """Store a neighbour's MobilityPath in the detector; route it to path handlers."""
        if not self._accept(path_msg):
            return []
        path = self._route_path(path_msg)
        conflicts: list[ConflictSpace] = []
        if path is not None and len(path):
            conflicts = self.conflict_detector.add_mobility_path(self.messages.sender(path_msg), path, now)
        for handler in list(self._path_handlers):
            self._call("path", handler, path_msg)
        return conflicts

    def handle_operation(self, operation: Any, now: float) -> None:
        """Route an incoming MobilityOperation by strategy."""
        if not self._accept(operation):
            return
        handlers = list(self._operation_handlers.get(self.messages.strategy(operation), ()))
        if not handlers:
            self.stats.unhandled += 1
        for handler in handlers:
            self._call(self.messages.strategy(operation), handler, operation)

    def _call(self, strategy: str, handler: MessageHandler, msg: Any) -> None:
        try:
            handler(msg)
        except Exception as exc:  # a plug-in's handler failed: isolate it from the others
            self._handler_failed(strategy, exc)

    def _handler_failed(self, strategy: str, exc: Exception) -> None:
        self.stats.handler_errors += 1
        if self._on_handler_error is None:
            raise exc
        self._on_handler_error(strategy, exc)

    def _route_path(self, msg: Any) -> RoutePath | None:
        if self.to_route_space is None and self.to_route_space_many is None:
            return None
        geometry = self.messages.geometry(msg)
        if geometry is None:
            return None
        try:
            return route_path_from_ecef(geometry.start_ecef_m, geometry.offsets_m, geometry.start_time_s,
                                        self.to_route_space, self.config.path_point_period_s,
                                        to_route_space_many=self.to_route_space_many)
        except GuidanceError:  # no route to locate it on, or a malformed path: treat as no path
            self.stats.unlocated_paths += 1
            return None

    # -- outgoing -------------------------------------------------------------------
    def send_request(self, request: Any, now: float, on_outcome: OutcomeCallback | None = None,
                     timeout_s: float | None = None) -> str:
        """Publish ``request`` and track it by its plan id; returns the plan id."""
        plan_id = self.messages.plan_id(request)
        if not plan_id:
            raise MobilityRouterError("mobility router: outgoing request has no plan_id")
        if plan_id in self._pending:
            raise MobilityRouterError(f"mobility router: request {plan_id} is already pending")
        wait = self.config.request_timeout_s if timeout_s is None else timeout_s
        if not (math.isfinite(wait) and wait > 0.0):
            raise MobilityRouterError(f"mobility router: timeout_s must be > 0, got {timeout_s!r}")
        self._pending[plan_id] = _Pending(
            plan_id=plan_id, strategy=self.messages.strategy(request),
            broadcast=self.is_broadcast(self.messages.recipient(request)),
            deadline_s=now + wait, on_outcome=on_outcome, message=request)
        self.outbox.request(request)
        return plan_id

    def resend(self, plan_id: str) -> bool:
        """Publish a pending unicast request again, unchanged (same plan id, same expiry): over
        a lossy radio the request or its answer may have been lost, and the recipient answers
        a repeat of the plan it already answered.  False when ``plan_id`` is not pending."""
        pending = self._pending.get(plan_id)
        if pending is None or pending.message is None:
            return False
        self.outbox.request(pending.message)
        return True

    def request(self, strategy: str, plan_type: int, now: float,
                path: Sequence[tuple[float, float, float]] | None = None, recipient_id: str | None = None,
                params: str = "", urgency: int = 0, on_outcome: OutcomeCallback | None = None,
                timeout_s: float | None = None) -> str:
        """Build, publish and track a new request; returns its plan id.

        ``path`` is the host's intended path in route space as ``(time_s, downtrack_m,
        crosstrack_m)`` points; it is sent as ECEF, resampled 0.1 s apart from ``now``,
        at most ``path_max_points`` (omitted when the router has no ``to_ecef``).
        ``recipient_id`` None broadcasts.  ``params`` is the strategy's parameter string,
        2..1000 ASCII characters as the wire format requires (checked here, so a plug-in
        learns at the call rather than from a frame the radio node cannot encode).  This
        is the call plug-ins use: they build no message themselves.
        """
        self._check_strategy(strategy)
        if not isinstance(params, str) or not 2 <= len(params) <= 1000 or not params.isascii():
            raise MobilityRouterError(f"mobility router: params must be 2..1000 ASCII characters (J2735 "
                                      f"strategyParams), got {params!r:.60}")
        if not isinstance(urgency, int) or not 0 <= urgency <= 1000:
            raise MobilityRouterError(f"mobility router: urgency must be an int in 0..1000, got {urgency!r}")
        wait = self.config.request_timeout_s if timeout_s is None else timeout_s
        if not (math.isfinite(wait) and wait > 0.0):
            raise MobilityRouterError(f"mobility router: timeout_s must be > 0, got {timeout_s!r}")
        geometry = None
        if path is not None:
            geometry = self._geometry(RoutePath.from_points(path), now)
        recipient = self.config.broadcast_id if recipient_id is None else recipient_id
        plan_id = self.new_plan_id()
        # The request expires when the router stops waiting for answers.
        msg = self.messages.make_request(self.config.host_static_id, self.config.host_bsm_id, recipient, plan_id,
                                         strategy, plan_type, urgency, params, geometry, now,
                                         expiration_s=now + wait)
        return self.send_request(msg, now, on_outcome, wait)

    def send_operation(self, operation: Any) -> None:
        """Publish a MobilityOperation (no tracking: operations are not answered)."""
        self.outbox.operation(operation)

    def operation(self, strategy: str, plan_id: str, params: str, now: float,
                  recipient_id: str | None = None) -> None:
        """Build and publish a MobilityOperation: the call plug-ins use (they build no message).

        ``plan_id`` goes in the header (platooning puts its platoon id there); ``params`` is the
        strategy's parameter string, 2..1000 ASCII characters as on the wire; ``recipient_id``
        None broadcasts.
        """
        self._check_strategy(strategy)
        if not isinstance(params, str) or not 2 <= len(params) <= 1000 or not params.isascii():
            raise MobilityRouterError(f"mobility router: operation params must be 2..1000 ASCII characters "
                                      f"(J2735 strategyParams), got {params!r:.60}")
        if not isinstance(plan_id, str):
            raise MobilityRouterError(f"mobility router: operation plan_id must be a string, got {plan_id!r}")
        recipient = self.config.broadcast_id if recipient_id is None else recipient_id
        self.outbox.operation(self.messages.make_operation(self.config.host_static_id, self.config.host_bsm_id,
                                                           recipient, plan_id, strategy, params, now))

    def cancel_request(self, plan_id: str) -> bool:
        """Stop tracking ``plan_id`` without calling its callback.  True if it was pending."""
        return self._pending.pop(plan_id, None) is not None

    def pending_plan_ids(self) -> list[str]:
        """Plan ids of unresolved outgoing requests."""
        return list(self._pending)

    def new_plan_id(self) -> str:
        """A fresh plan id: a version-4 UUID string (36 characters) drawn from the router's RNG."""
        return str(uuid.UUID(bytes=self._rng.bytes(16), version=4))

    def _resolve(self, pending: _Pending, accepted: bool, timed_out: bool) -> None:
        self._pending.pop(pending.plan_id, None)
        outcome = RequestOutcome(
            plan_id=pending.plan_id, accepted=accepted, broadcast=pending.broadcast, timed_out=timed_out,
            acked_by=tuple(pending.acked_by), nacked_by=tuple(pending.nacked_by),
            responses=tuple(pending.responses))
        if pending.on_outcome is not None:
            pending.on_outcome(outcome)

    # -- host path ------------------------------------------------------------------
    def set_host_plan(self, plan: RoutePath, now: float, same_plan: bool = False) -> None:
        """Give the router the host's planned path; publishes at once if it changed.

        ``same_plan``: the path is the current plan predicted again from where the host is
        now (it keeps its plan id); otherwise a changed path is a new plan with a new id.
        """
        changed = not _same_path(plan, self._host_plan)
        self._host_plan = plan
        if changed:
            if not same_plan or not self._host_plan_id:
                self._host_plan_id = self.new_plan_id()
            self.conflict_detector.set_host_path(plan, now)
            self._path_dirty = True
            self._publish_host_path(now)

    def tick(self, now: float) -> None:
        """Resolve timed-out requests and republish the host path when it is due."""
        for pending in [p for p in self._pending.values() if p.deadline_s <= now]:
            # Silence: a broadcast request is accepted, a unicast one is not.
            self._resolve(pending, accepted=pending.broadcast, timed_out=True)
        if self._path_dirty or now - self._last_path_pub_s >= self.config.path_period_s - 1e-9:
            self._publish_host_path(now)

    def _geometry(self, plan: RoutePath, now: float) -> PathGeometry | None:
        if self.to_ecef is None and self.to_ecef_many is None:
            return None
        cfg = self.config
        sampled = sample_host_path(plan, now, cfg.path_point_period_s, cfg.path_max_points)
        if len(sampled) == 0:
            return None
        try:
            if self.to_ecef_many is not None:
                ecef = np.asarray(self.to_ecef_many(sampled.downtrack_m, sampled.crosstrack_m), dtype=float)
            else:
                ecef = np.array([self.to_ecef(float(d), float(c))
                                 for d, c in zip(sampled.downtrack_m, sampled.crosstrack_m)], dtype=float)
        except GuidanceError:  # no route to place the path on
            return None
        if ecef.shape != (len(sampled), 3):
            raise MobilityRouterError(f"mobility router: the ECEF converter returned shape {ecef.shape} "
                                      f"for {len(sampled)} points")
        return PathGeometry((float(ecef[0, 0]), float(ecef[0, 1]), float(ecef[0, 2])), np.diff(ecef, axis=0),
                            float(sampled.time_s[0]))

    def _publish_host_path(self, now: float) -> None:
        cfg = self.config
        geometry = self._geometry(self._host_plan, now)
        if geometry is None:
            return
        self.outbox.path(self.messages.make_path(cfg.host_static_id, cfg.host_bsm_id, self._host_plan_id,
                                                 geometry, now))
        self.stats.paths_published += 1
        self._last_path_pub_s = now
        self._path_dirty = False


def _as_decision(value: RequestDecision | MobilityAnswer | bool | None, conflicting: bool) -> RequestDecision:
    if value is None:
        return RequestDecision.no_response()
    if value is True:
        return RequestDecision.ack()
    if value is False:
        return RequestDecision.nack(ResponseReason.PLAN_CONFLICT if conflicting else ResponseReason.OTHER)
    if isinstance(value, MobilityAnswer):
        if value is MobilityAnswer.ACK:
            return RequestDecision.ack()
        if value is MobilityAnswer.NACK:
            return RequestDecision.nack(ResponseReason.PLAN_CONFLICT if conflicting else ResponseReason.OTHER)
        return RequestDecision.no_response()
    if isinstance(value, RequestDecision):
        return value
    raise MobilityRouterError(f"mobility router: request handler returned {value!r}, not a RequestDecision")


def _combine(decisions: Sequence[RequestDecision]) -> RequestDecision:
    for wanted in (MobilityAnswer.NACK, MobilityAnswer.ACK):
        found = [d for d in decisions if d.answer is wanted]
        if found:
            return max(found, key=lambda d: d.urgency)
    return RequestDecision.no_response()


def _same_path(a: RoutePath, b: RoutePath) -> bool:
    return (len(a) == len(b) and np.array_equal(a.time_s, b.time_s)
            and np.array_equal(a.downtrack_m, b.downtrack_m) and np.array_equal(a.crosstrack_m, b.crosstrack_m))
