"""The server's HTTP endpoints, once, for both transports.

:data:`ENDPOINTS` lists every route (method, path pattern, handler); :func:`dispatch` answers
one request (method, path, body bytes) at ``now_s`` with a :class:`Reply`.  The Starlette app
mounts the same handlers as its routes and the simulated infrastructure app calls
:func:`dispatch` for every request frame, so both answer alike.

Endpoints (REFERENCE.md, "Speed harmonization in CARMA v2"):

=========  ======================  =======================================================
POST       ``/vehicles``           201, ``Location: /vehicles/<id>``, ``{"id": "<id>"}``
DELETE     ``/vehicles/{id}``      204
POST       ``/status/{id}``        204 (the status body: ``service.STATUS_FIELDS``)
GET        ``/commands/{id}``      200 ``{"speedCommand", "commandConfidence", "timestamp"}``
GET        ``/``                   200, the server's counters and slow-zone estimate
=========  ======================  =======================================================

Errors: 4xx with ``{"error": "<what is wrong>"}``; the state is unchanged (400 bad JSON or
field, 404 unknown id or path, 405 wrong method, 409 command before any status, 413 body
too large, 503 too many sessions).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from carma.infrastructure.speed_harmonization.errors import RequestError
from carma.infrastructure.speed_harmonization.service import SpeedHarmonizationService

__all__ = ["Reply", "Endpoint", "ENDPOINTS", "MAX_BODY_BYTES", "dispatch", "parse_json"]

#: Largest request body accepted [bytes].
MAX_BODY_BYTES = 16_384


@dataclass(frozen=True)
class Reply:
    """An answer: HTTP status, JSON body (None: empty), extra headers."""

    status: int
    body: Any = None
    headers: tuple[tuple[str, str], ...] = ()

    def body_bytes(self) -> bytes:
        return b"" if self.body is None else json.dumps(self.body, separators=(",", ":")).encode("utf-8")


Handler = Callable[[SpeedHarmonizationService, float, str, bytes], Reply]


def parse_json(body: bytes, where: str) -> Any:
    """``body`` as JSON (None when empty); 400/413 naming ``where`` otherwise."""
    if len(body) > MAX_BODY_BYTES:
        raise RequestError(413, f"{where}: body of {len(body)} bytes exceeds {MAX_BODY_BYTES}")
    if not body.strip():
        return None
    try:
        return json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RequestError(400, f"{where}: body is not JSON ({exc})") from None


def _register(service: SpeedHarmonizationService, now_s: float, _vid: str, body: bytes) -> Reply:
    vid = service.register(now_s, parse_json(body, "POST /vehicles"))
    return Reply(201, {"id": vid}, (("Location", f"/vehicles/{vid}"),))


def _deregister(service: SpeedHarmonizationService, now_s: float, vid: str, _body: bytes) -> Reply:
    service.deregister(now_s, vid)
    return Reply(204)


def _status(service: SpeedHarmonizationService, now_s: float, vid: str, body: bytes) -> Reply:
    payload = parse_json(body, f"POST /status/{vid}")
    service.post_status(now_s, vid, payload)
    return Reply(204)


def _command(service: SpeedHarmonizationService, now_s: float, vid: str, _body: bytes) -> Reply:
    return Reply(200, service.command(now_s, vid))


def _info(service: SpeedHarmonizationService, now_s: float, _vid: str, _body: bytes) -> Reply:
    return Reply(200, service.snapshot(now_s))


@dataclass(frozen=True)
class Endpoint:
    """One route: ``path`` in Starlette syntax (``{id}``), its counter name and handler."""

    method: str
    path: str
    name: str
    handler: Handler

    @property
    def pattern(self) -> re.Pattern[str]:
        return re.compile("^" + re.sub(r"\{id\}", r"(?P<id>[^/]+)", self.path) + "$")


ENDPOINTS: tuple[Endpoint, ...] = (
    Endpoint("POST", "/vehicles", "register", _register),
    Endpoint("DELETE", "/vehicles/{id}", "deregister", _deregister),
    Endpoint("POST", "/status/{id}", "status", _status),
    Endpoint("GET", "/commands/{id}", "commands", _command),
    Endpoint("GET", "/", "info", _info),
)
_PATTERNS = tuple((e, e.pattern) for e in ENDPOINTS)


def run_endpoint(service: SpeedHarmonizationService, endpoint: Endpoint, now_s: float, vid: str,
                 body: bytes) -> Reply:
    """Call one endpoint, counting it; a refused request becomes its 4xx JSON error."""
    service.count(endpoint.name)
    try:
        return endpoint.handler(service, now_s, vid, body)
    except RequestError as exc:
        return error_reply(service, exc.status, str(exc))


def error_reply(service: SpeedHarmonizationService, status: int, message: str) -> Reply:
    """A counted error answer ``{"error": message}``."""
    service.count_error(status)
    return Reply(status, {"error": message})


def dispatch(service: SpeedHarmonizationService, method: str, path: str, body: bytes, now_s: float) -> Reply:
    """Answer one request (the transport-free router)."""
    path = path.split("?", 1)[0]
    allowed = []
    for endpoint, pattern in _PATTERNS:
        match = pattern.match(path)
        if match is None:
            continue
        if endpoint.method != method.upper():
            allowed.append(endpoint.method)
            continue
        return run_endpoint(service, endpoint, now_s, match.groupdict().get("id", ""), body)
    if allowed:
        return error_reply(service, 405, f"{method} {path}: method not allowed (use {', '.join(sorted(allowed))})")
    return error_reply(service, 404, f"{method} {path}: no such endpoint")
