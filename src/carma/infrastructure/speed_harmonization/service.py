"""The speed harmonization service: sessions, status, commands -- no transport, time injected.

Both transports hand requests to one :class:`SpeedHarmonizationService`: the Starlette app
(:mod:`.http_app`, real HTTP) and the simulated infrastructure app (:mod:`.app`, HTTP/1.1
frames over the cellular link model).  Every method takes ``now_s`` (the caller's clock), so
the same requests at the same times give the same answers.

Sessions (REFERENCE.md, "Speed harmonization in CARMA v2"):

* ``register(now_s, body)`` -> the new vehicle id (``POST /vehicles``; the HTTP layers put
  ``/vehicles/<id>`` in the Location header).  ``body`` may name the vehicle
  (``{"name": "veh1"}``), shown in :meth:`stats`.
* ``deregister(now_s, vehicle_id)`` ends a session (``DELETE /vehicles/{id}``).
* ``post_status(now_s, vehicle_id, body)`` (``POST /status/{id}``, 1 Hz) with the fields of
  :data:`STATUS_FIELDS`.
* ``command(now_s, vehicle_id)`` -> ``{"speedCommand": m/s, "commandConfidence": 0..1,
  "timestamp": ms of the server clock}`` (``GET /commands/{id}``), from the algorithm
  (:mod:`.algorithm`) over every fresh status.

A bad request raises :class:`RequestError` (status 400, 404, 409 or 503 and a message naming
the field or the id) before anything changes.  Sessions that have not posted a status for
``session_timeout_s`` are dropped (counted in ``expired``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from carma.infrastructure.speed_harmonization.algorithm import (
    AlgorithmParams,
    QueueEstimate,
    Report,
    advisory_speed,
    estimate_queue,
    rate_limited,
)
from carma.infrastructure.speed_harmonization.corridor import Corridor
from carma.infrastructure.speed_harmonization.errors import RequestError

__all__ = ["AUTOMATION_STATES", "STATUS_FIELDS", "ServiceParams", "VehicleSession", "SpeedHarmonizationService"]

#: ``automatedControlState`` values (CARMA v2).
AUTOMATION_STATES = ("ENGAGED", "DISENGAGED", "ENGAGED_BUT_IGNORING")

#: Status body fields: name -> (required, lower bound, upper bound, unit/meaning).
STATUS_FIELDS: dict[str, tuple[bool, float, float, str]] = {
    "speed": (True, 0.0, 100.0, "m/s"),
    "lat": (True, -90.0, 90.0, "deg"),
    "lon": (True, -180.0, 180.0, "deg"),
    "heading": (True, 0.0, 360.0, "deg clockwise from north"),
    "accel": (True, -20.0, 20.0, "m/s^2"),
    "radarDistance": (False, 0.0, 1000.0, "m to the nearest radar object (null: none)"),
    "radarRelativeSpeed": (False, -100.0, 100.0, "m/s of that object relative to the host"),
}
#: ``latency`` members (all optional): what the vehicle measured of the link.
LATENCY_FIELDS: dict[str, tuple[float, float]] = {
    "roundTripMs": (0.0, 600_000.0),
    "commandAgeMs": (0.0, 600_000.0),
}


@dataclass(frozen=True)
class ServiceParams(AlgorithmParams):
    """The server's parameters: the algorithm's plus sessions and the corridor."""

    #: Route file (a name in data/routes or a path) giving the corridor and its limits.
    route: str = "speed_harmonization_lane0"
    #: Sessions without a status for this long are dropped [s].
    session_timeout_s: float = field(default=30.0, metadata={"min": 1.0, "unit": "s"})
    #: Largest number of open sessions (more: 503).
    max_vehicles: int = field(default=500, metadata={"min": 1})
    #: Reports farther than this from the corridor line are refused [m].
    max_offset_m: float = field(default=50.0, metadata={"min": 1.0, "unit": "m"})


@dataclass
class VehicleSession:
    """One registered vehicle: its latest status and the command it was last given."""

    vehicle_id: str
    name: str
    registered_s: float
    last_seen_s: float
    status: dict[str, Any] | None = None
    downtrack_m: float = math.nan
    status_time_s: float = -math.inf
    last_command_mps: float | None = None
    last_command_s: float = -math.inf
    statuses: int = 0
    commands: int = 0


@dataclass
class ServiceStats:
    """Request counts by endpoint and the refused ones (by HTTP status)."""

    requests: dict[str, int] = field(default_factory=dict)
    errors: dict[int, int] = field(default_factory=dict)
    registered: int = 0
    deregistered: int = 0
    expired: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {"requests": dict(sorted(self.requests.items())), "requests_total": sum(self.requests.values()),
                "errors": {str(k): v for k, v in sorted(self.errors.items())},
                "errors_total": sum(self.errors.values()), "registered": self.registered,
                "deregistered": self.deregistered, "expired": self.expired}


def _number(body: dict[str, Any], name: str, lo: float, hi: float, where: str) -> float:
    value = body[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RequestError(400, f"{where}: field {name!r} must be a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise RequestError(400, f"{where}: field {name!r} = {value} is outside [{lo}, {hi}]")
    return float(value)


class SpeedHarmonizationService:
    """Sessions, status and commands over one :class:`Corridor` (see the module docstring)."""

    def __init__(self, params: ServiceParams, corridor: Corridor) -> None:
        self.params = params
        self.corridor = corridor
        self.sessions: dict[str, VehicleSession] = {}
        self.stats = ServiceStats()
        self._next_id = 1
        self._queue_cache: tuple[float, QueueEstimate] | None = None

    # ------------------------------------------------------------------ bookkeeping
    def count(self, endpoint: str) -> None:
        """Count one request to ``endpoint`` (the HTTP layers call it for every request)."""
        self.stats.requests[endpoint] = self.stats.requests.get(endpoint, 0) + 1

    def count_error(self, status: int) -> None:
        """Count one refused request by its HTTP status."""
        self.stats.errors[status] = self.stats.errors.get(status, 0) + 1

    def _expire(self, now_s: float) -> None:
        timeout = self.params.session_timeout_s
        for vid in [v for v, s in self.sessions.items() if now_s - s.last_seen_s > timeout]:
            del self.sessions[vid]
            self.stats.expired += 1
            self._queue_cache = None

    def _session(self, vehicle_id: str, where: str) -> VehicleSession:
        session = self.sessions.get(vehicle_id)
        if session is None:
            raise RequestError(404, f"{where}: no vehicle session {vehicle_id!r} (register with POST /vehicles)")
        return session

    # ------------------------------------------------------------------ endpoints
    def register(self, now_s: float, body: Any = None) -> str:
        """Open a session; returns its id."""
        self._expire(now_s)
        name = ""
        if body is not None:
            if not isinstance(body, dict):
                raise RequestError(400, "POST /vehicles: the body must be a JSON object or empty")
            unknown = sorted(set(body) - {"name"})
            if unknown:
                raise RequestError(400, f"POST /vehicles: unknown field(s) {unknown} (only 'name')")
            name = body.get("name", "")
            if not isinstance(name, str) or len(name) > 64:
                raise RequestError(400, "POST /vehicles: field 'name' must be a string of at most 64 characters")
        if len(self.sessions) >= self.params.max_vehicles:
            raise RequestError(503, f"POST /vehicles: {self.params.max_vehicles} sessions are open (max_vehicles)")
        vid = str(self._next_id)
        self._next_id += 1
        self.sessions[vid] = VehicleSession(vid, name, now_s, now_s)
        self.stats.registered += 1
        return vid

    def deregister(self, now_s: float, vehicle_id: str) -> None:
        """End session ``vehicle_id``."""
        self._session(vehicle_id, f"DELETE /vehicles/{vehicle_id}")
        del self.sessions[vehicle_id]
        self.stats.deregistered += 1
        self._queue_cache = None
        self._expire(now_s)

    def validate_status(self, vehicle_id: str, body: Any) -> tuple[dict[str, Any], float]:
        """The checked status (and its downtrack) or :class:`RequestError`; changes nothing."""
        where = f"POST /status/{vehicle_id}"
        if not isinstance(body, dict):
            raise RequestError(400, f"{where}: the body must be a JSON object")
        known = set(STATUS_FIELDS) | {"automatedControlState", "latency"}
        unknown = sorted(set(body) - known)
        if unknown:
            raise RequestError(400, f"{where}: unknown field(s) {unknown}")
        out: dict[str, Any] = {}
        for name, (required, lo, hi, _unit) in STATUS_FIELDS.items():
            if body.get(name) is None:
                if required:
                    raise RequestError(400, f"{where}: missing field {name!r}")
                out[name] = None
                continue
            out[name] = _number(body, name, lo, hi, where)
        state = body.get("automatedControlState")
        if state not in AUTOMATION_STATES:
            raise RequestError(400, f"{where}: field 'automatedControlState' must be one of "
                               f"{list(AUTOMATION_STATES)}, got {state!r}")
        out["automatedControlState"] = state
        latency = body.get("latency") or {}
        if not isinstance(latency, dict):
            raise RequestError(400, f"{where}: field 'latency' must be an object")
        bad = sorted(set(latency) - set(LATENCY_FIELDS))
        if bad:
            raise RequestError(400, f"{where}: unknown latency field(s) {bad}")
        out["latency"] = {k: (None if latency.get(k) is None else _number(latency, k, *LATENCY_FIELDS[k],
                                                                          f"{where} latency"))
                          for k in LATENCY_FIELDS}
        downtrack, offset = self.corridor.locate(out["lat"], out["lon"])
        if offset > self.params.max_offset_m or not -self.params.max_offset_m <= downtrack <= (
                self.corridor.length_m + self.params.max_offset_m):
            raise RequestError(400, f"{where}: position ({out['lat']:.6f}, {out['lon']:.6f}) is {offset:.0f} m "
                               f"off the corridor {self.corridor.name!r} (max_offset_m {self.params.max_offset_m:g})")
        return out, downtrack

    def post_status(self, now_s: float, vehicle_id: str, body: Any) -> None:
        """Store one status of ``vehicle_id``."""
        session = self._session(vehicle_id, f"POST /status/{vehicle_id}")
        status, downtrack = self.validate_status(vehicle_id, body)
        session.status = status
        session.downtrack_m = downtrack
        session.status_time_s = now_s
        session.last_seen_s = now_s
        session.statuses += 1
        self._queue_cache = None
        self._expire(now_s)

    def queue(self, now_s: float) -> QueueEstimate:
        """The slow zone from every fresh status (cached until the next status or time step)."""
        if self._queue_cache is not None and self._queue_cache[0] == now_s:
            return self._queue_cache[1]
        reports = [Report(s.vehicle_id, s.downtrack_m, s.status["speed"], s.status_time_s)
                   for s in self.sessions.values() if s.status is not None]
        estimate = estimate_queue(reports, now_s, self.params, self.corridor.speed_limit_at)
        self._queue_cache = (now_s, estimate)
        return estimate

    def command(self, now_s: float, vehicle_id: str) -> dict[str, Any]:
        """The speed command of ``vehicle_id`` now."""
        session = self._session(vehicle_id, f"GET /commands/{vehicle_id}")
        if session.status is None:
            raise RequestError(409, f"GET /commands/{vehicle_id}: no status yet (POST /status/{vehicle_id} first)")
        queue = self.queue(now_s)
        limit = self.corridor.speed_limit_at(session.downtrack_m)
        advisory = advisory_speed(session.downtrack_m, queue, self.params, limit)
        speed = rate_limited(session.last_command_mps, advisory, now_s - session.last_command_s, self.params, limit)
        if now_s - session.status_time_s > self.params.status_timeout_s or queue.source == "none":
            confidence = 0.0
        else:
            confidence = 1.0 if queue.source == "reports" else self.params.configured_confidence
        session.last_command_mps = speed
        session.last_command_s = now_s
        session.commands += 1
        return {"speedCommand": round(speed, 3), "commandConfidence": round(confidence, 3),
                "timestamp": int(round(now_s * 1000.0))}

    def snapshot(self, now_s: float) -> dict[str, Any]:
        """Counters, open sessions and the current slow-zone estimate (for reports and ``GET /``)."""
        q = self.queue(now_s)
        return {
            "corridor": self.corridor.name,
            "sessions": len(self.sessions),
            "queue": {"source": q.source, "tail_m": None if math.isinf(q.tail_m) else round(q.tail_m, 1),
                      "target_speed_mps": None if math.isinf(q.target_speed_mps) else round(q.target_speed_mps, 2),
                      "slow_reports": q.slow_reports},
            **self.stats.as_dict(),
        }
