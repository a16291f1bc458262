"""Roles, the operator token and what each role may do.

Every connection starts as an **observer**: it may subscribe, call read-only services (the
rosapi services and the platform's ``Get*``/``List*``/``Lookup*`` services) and set its
status level.  An **operator** may also advertise and publish (commands, instruction
acknowledgements) and call every other service (engage and disengage, plug-in activation,
route selection and start, robotic enable).  A connection becomes an operator with the
protocol's ``auth`` operation (roslibjs / roslibpy ``authenticate``), in one of two forms:

- rosauth's MAC: ``mac`` is the hex SHA-512 of ``token + client + dest + rand + int(t) +
  level + int(end)`` (``t`` and ``end`` in seconds since the epoch); ``t`` must be within
  ``allowed_time_delta_s`` of the server's clock and ``end`` in the future.  The token never
  crosses the wire; this is what a trusted web server hands a browser.
- the token itself as ``mac`` (other fields free): for scripts on the same machine, where
  the connection is loopback only.

``level`` ``observer`` asks for the observer role (a no-op); any other level with a valid
MAC or token gives the operator role.  A failed ``auth`` changes nothing.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import secrets
import time
from typing import Callable

from carma.core.errors import ConfigError
from carma.ui.protocol import Auth

__all__ = ["Role", "Authenticator", "READ_ONLY_SERVICE_TYPES", "is_read_only_service", "generate_token",
           "MIN_TOKEN_LENGTH"]

#: A configured token shorter than this is refused (it would be guessable).
MIN_TOKEN_LENGTH = 16


class Role(enum.Enum):
    OBSERVER = "observer"
    OPERATOR = "operator"


#: Services that only read: an observer may call them.  Every other service type (and every
#: service whose type is not known) needs the operator role: deny by default.
READ_ONLY_SERVICE_TYPES = frozenset({
    "carma_msgs/srv/GetAvailableRoutes",
    "carma_msgs/srv/GetDriverApi",
    "carma_msgs/srv/GetDriversWithCapability",
    "carma_msgs/srv/GetParameters",
    "carma_msgs/srv/GetPlugins",
    "carma_msgs/srv/GetStatus",
    "carma_msgs/srv/ListNodes",
    "carma_msgs/srv/LookupTransform",
})


def is_read_only_service(type_name: str) -> bool:
    """True for the service types an observer may call (``rosapi/*`` included)."""
    return type_name in READ_ONLY_SERVICE_TYPES or type_name.split("/")[0] in ("rosapi", "rosapi_msgs")


def generate_token() -> str:
    """A fresh operator token: 128 random bits, URL-safe text."""
    return secrets.token_urlsafe(16)


class Authenticator:
    """Checks ``auth`` operations against the operator token."""

    def __init__(self, token: str | None = None, *, allowed_time_delta_s: float = 5.0,
                 wall_clock: Callable[[], float] = time.time) -> None:
        if token is None:
            token = generate_token()
        if not isinstance(token, str) or len(token) < MIN_TOKEN_LENGTH or token != token.strip():
            raise ConfigError(f"ui operator token (CARMA_UI_TOKEN or --token): must be at least {MIN_TOKEN_LENGTH} characters without "
                             f"surrounding spaces (got {len(token) if isinstance(token, str) else type(token).__name__})")
        if not allowed_time_delta_s > 0:
            raise ConfigError(f"ui allowed_time_delta_s must be > 0 s, got {allowed_time_delta_s!r}")
        self.token = token
        self.allowed_time_delta_s = float(allowed_time_delta_s)
        self._wall = wall_clock

    @staticmethod
    def rosauth_mac(token: str, client: str, dest: str, rand: str, t_s: float, level: str, end_s: float) -> str:
        """rosauth's MAC of one request (what a trusted source computes for a client)."""
        text = f"{token}{client}{dest}{rand}{int(t_s)}{level}{int(end_s)}"
        return hashlib.sha512(text.encode("utf-8")).hexdigest()

    def check(self, op: Auth) -> tuple[Role | None, str]:
        """(the role granted, or None when refused; the reason in words)."""
        if op.level == Role.OBSERVER.value:
            return Role.OBSERVER, "observer"
        if hmac.compare_digest(op.mac.encode("utf-8"), self.token.encode("utf-8")):
            return Role.OPERATOR, "operator token"
        now = self._wall()
        if abs(op.t_s - now) > self.allowed_time_delta_s:
            return None, (f"auth refused: 't' is {op.t_s - now:+.1f} s from the server clock "
                          f"(allowed +-{self.allowed_time_delta_s:g} s) and 'mac' is not the operator token")
        if op.end_s <= now:
            return None, "auth refused: 'end' is in the past"
        expected = self.rosauth_mac(self.token, op.client, op.dest, op.rand, op.t_s, op.level, op.end_s)
        if hmac.compare_digest(op.mac.lower().encode("utf-8"), expected.encode("utf-8")):
            return Role.OPERATOR, "rosauth MAC"
        return None, "auth refused: 'mac' matches neither the operator token nor its rosauth MAC"
