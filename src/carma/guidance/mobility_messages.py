"""Mobility message vocabulary: answers, reason codes, path geometry and the wire adapter.

What the :class:`~carma.guidance.mobility_router.MobilityRouter` says and reads, apart
from how it routes: the verdict types a request handler returns
(:class:`RequestDecision`), the path a message carries (:class:`PathGeometry`, ECEF
metres), the :class:`MobilityMessages` protocol that keeps field names out of the router,
and :class:`CarmaMobilityMessages`, that protocol over the ``carma_msgs`` Mobility* types.
The router re-exports every name, so ``carma.guidance.mobility_router`` stays the import.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from carma import msgs as _msgs
from carma.guidance.conflict_detector import PATH_POINT_PERIOD_S
from carma.msgs import carma_msgs, std_msgs

__all__ = [
    "MobilityAnswer",
    "ResponseReason",
    "ResponseRepeat",
    "RequestDecision",
    "PathGeometry",
    "MobilityMessages",
    "CarmaMobilityMessages",
    "DEFAULT_REQUEST_EXPIRATION_S",
]


class MobilityAnswer(enum.Enum):
    """How the host answers an incoming request."""

    ACK = "ack"
    NACK = "nack"
    NO_RESPONSE = "no_response"


class ResponseReason(enum.IntEnum):
    """MobilityResponse reason codes (CARMA's J2735-style extension)."""

    UNKNOWN = 0
    ACCEPTED = 1
    SAFETY_VIOLATION = 2
    INSUFFICIENT_TIME = 3
    PLAN_CONFLICT = 4
    OTHERWISE_ENGAGED = 5
    INSUFFICIENT_URGENCY = 6
    PLAN_UNCLEAR = 7
    OTHER = 8


class ResponseRepeat(enum.IntEnum):
    """MobilityResponse repeat codes: may the requester ask again?"""

    UNKNOWN = 0
    REQUEST_AGAIN = 1
    NEVER_REQUEST_AGAIN = 2


@dataclass(frozen=True, slots=True)
class RequestDecision:
    """A handler's verdict on an incoming request.

    Every response carries ``reason`` and ``repeat`` (CARMA's decoder reads both without
    checking that they are present): an ACK says accepted / unknown, a NACK says why and,
    by default, that the requester may ask again.
    """

    answer: MobilityAnswer
    reason: ResponseReason = ResponseReason.UNKNOWN
    urgency: int = 0
    repeat: ResponseRepeat = ResponseRepeat.UNKNOWN

    @classmethod
    def ack(cls, urgency: int = 0) -> RequestDecision:
        return cls(MobilityAnswer.ACK, ResponseReason.ACCEPTED, urgency, ResponseRepeat.UNKNOWN)

    @classmethod
    def nack(cls, reason: ResponseReason = ResponseReason.PLAN_CONFLICT, urgency: int = 0,
             repeat: ResponseRepeat = ResponseRepeat.REQUEST_AGAIN) -> RequestDecision:
        return cls(MobilityAnswer.NACK, reason, urgency, repeat)

    @classmethod
    def no_response(cls) -> RequestDecision:
        return cls(MobilityAnswer.NO_RESPONSE)


@dataclass(frozen=True, slots=True)
class PathGeometry:
    """A mobility path as carried on the wire: ECEF start (m), per-point offsets (m), start time (s)."""

    start_ecef_m: tuple[float, float, float]
    offsets_m: np.ndarray
    start_time_s: float


class MobilityMessages(Protocol):
    """Builds and reads mobility message objects, so the router holds no field names.

    ``sender``/``recipient``/``plan_id`` read the common header; ``geometry`` returns the
    path a request or MobilityPath carries (None when it has none).  ``make_request`` and
    ``make_response`` fill every optional field CARMA's decoder reads unconditionally
    (request: trajectory start, trajectory -- empty without geometry -- and expiration at
    ``expiration_s``; response: reason and repeat from the decision).
    """

    def sender(self, msg: Any) -> str: ...
    def recipient(self, msg: Any) -> str: ...
    def plan_id(self, msg: Any) -> str: ...
    def strategy(self, msg: Any) -> str: ...
    def is_accepted(self, msg: Any) -> bool: ...
    def geometry(self, msg: Any) -> PathGeometry | None: ...
    def make_request(self, sender_id: str, sender_bsm_id: str, recipient_id: str, plan_id: str, strategy: str,
                     plan_type: int, urgency: int, params: str, geometry: PathGeometry | None,
                     now: float, *, expiration_s: float | None = None) -> Any: ...
    def make_response(self, request: Any, sender_id: str, sender_bsm_id: str, decision: RequestDecision,
                      now: float) -> Any: ...
    def make_path(self, sender_id: str, sender_bsm_id: str, plan_id: str, geometry: PathGeometry,
                  now: float) -> Any: ...
    def make_operation(self, sender_id: str, sender_bsm_id: str, recipient_id: str, plan_id: str,
                       strategy: str, params: str, now: float) -> Any: ...


class CarmaMobilityMessages:
    """:class:`MobilityMessages` over the ``carma_msgs`` Mobility* types (SI, ECEF metres).

    Timestamps are ``now`` in ms (``timestamp_ms = round(now * 1000)``): the mobility
    time base is the injected clock, which is epoch-based on a real vehicle.  Paths are
    the location (or ``trajectory_start``) followed by absolute ECEF points 0.1 s apart;
    an unknown point ends the path.  Requests always carry a trajectory (the location and
    no points when there is no geometry) and an expiration (``expiration_s``, else
    ``now`` + :data:`DEFAULT_REQUEST_EXPIRATION_S`); responses always carry reason and repeat.
    """

    def sender(self, msg: Any) -> str:
        return msg.m_header.sender_id

    def recipient(self, msg: Any) -> str:
        return msg.m_header.recipient_id

    def plan_id(self, msg: Any) -> str:
        return msg.m_header.plan_id

    def strategy(self, msg: Any) -> str:
        return getattr(msg, "strategy", "")

    def is_accepted(self, msg: Any) -> bool:
        return bool(msg.is_accepted)

    def geometry(self, msg: Any) -> PathGeometry | None:
        if isinstance(msg, carma_msgs.MobilityPath):
            start, points = msg.location, msg.trajectory
        elif isinstance(msg, carma_msgs.MobilityRequest):
            if not msg.has_trajectory:
                return None
            start, points = msg.trajectory_start, msg.trajectory
        else:
            return None
        if not start.known:
            return None
        xyz = [(start.ecef_x_m, start.ecef_y_m, start.ecef_z_m)]
        for point in points:
            if not point.known:
                break
            xyz.append((point.ecef_x_m, point.ecef_y_m, point.ecef_z_m))
        arr = np.asarray(xyz, dtype=float)
        return PathGeometry((float(arr[0, 0]), float(arr[0, 1]), float(arr[0, 2])), np.diff(arr, axis=0),
                            start.timestamp_ms / 1000.0)

    @staticmethod
    def _header(sender_id: str, sender_bsm_id: str, recipient_id: str, plan_id: str, now: float) -> Any:
        return carma_msgs.MobilityHeader(
            header=std_msgs.Header(stamp=_msgs.stamp(now)), sender_id=sender_id, recipient_id=recipient_id,
            sender_bsm_id=sender_bsm_id, plan_id=plan_id, timestamp_ms=_ms(now))

    @staticmethod
    def _locations(geometry: PathGeometry, period_s: float = PATH_POINT_PERIOD_S) -> tuple[Any, list[Any]]:
        xyz = np.vstack([np.asarray(geometry.start_ecef_m, dtype=float)[None, :],
                         np.asarray(geometry.start_ecef_m, dtype=float)[None, :]
                         + np.cumsum(np.asarray(geometry.offsets_m, dtype=float).reshape(-1, 3), axis=0)])
        locs = [carma_msgs.MobilityLocation(ecef_x_m=float(x), ecef_y_m=float(y), ecef_z_m=float(z), known=True,
                                            timestamp_ms=_ms(geometry.start_time_s + i * period_s))
                for i, (x, y, z) in enumerate(xyz)]
        return locs[0], locs[1:]

    def make_request(self, sender_id: str, sender_bsm_id: str, recipient_id: str, plan_id: str, strategy: str,
                     plan_type: int, urgency: int, params: str, geometry: PathGeometry | None,
                     now: float, *, expiration_s: float | None = None) -> Any:
        expires = now + DEFAULT_REQUEST_EXPIRATION_S if expiration_s is None else expiration_s
        msg = carma_msgs.MobilityRequest(
            m_header=self._header(sender_id, sender_bsm_id, recipient_id, plan_id, now), strategy=strategy,
            plan_type=int(plan_type), urgency=int(urgency), strategy_params=params,
            has_trajectory=True, has_expiration=True, expiration_ms=_ms(expires))
        msg.location.timestamp_ms = _ms(now)
        if geometry is not None:
            start, points = self._locations(geometry)
            msg.location = start
            msg.trajectory_start = start
            msg.trajectory = points
        else:  # no path: the trajectory starts at the location and has no points
            msg.trajectory_start = carma_msgs.MobilityLocation(timestamp_ms=_ms(now))
            msg.trajectory = []
        return msg

    def make_response(self, request: Any, sender_id: str, sender_bsm_id: str, decision: RequestDecision,
                      now: float) -> Any:
        return carma_msgs.MobilityResponse(
            m_header=self._header(sender_id, sender_bsm_id, request.m_header.sender_id, request.m_header.plan_id,
                                  now),
            urgency=int(decision.urgency), is_accepted=decision.answer is MobilityAnswer.ACK,
            plan_type=int(request.plan_type), reason=int(decision.reason), repeat=int(decision.repeat))

    def make_path(self, sender_id: str, sender_bsm_id: str, plan_id: str, geometry: PathGeometry,
                  now: float) -> Any:
        start, points = self._locations(geometry)
        return carma_msgs.MobilityPath(
            m_header=self._header(sender_id, sender_bsm_id, carma_msgs.MobilityHeader.BROADCAST, plan_id, now),
            location=start, trajectory=points)

    def make_operation(self, sender_id: str, sender_bsm_id: str, recipient_id: str, plan_id: str,
                       strategy: str, params: str, now: float) -> Any:
        return carma_msgs.MobilityOperation(
            m_header=self._header(sender_id, sender_bsm_id, recipient_id, plan_id, now), strategy=strategy,
            operation_params=params)


#: How long a request built without an explicit expiration stays valid (the router passes
#: its own wait, ``request_timeout_s`` by default).
DEFAULT_REQUEST_EXPIRATION_S = 1.5


def _ms(t_s: float) -> int:
    return max(int(round(t_s * 1000.0)), 0)
