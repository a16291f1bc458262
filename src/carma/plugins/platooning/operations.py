"""The platooning strategy's parameter strings: STATUS, INFO, the join request and departure.

CARMA v2's platooning plug-in carries its data as text inside mobility messages (the
``operationParams`` of a MobilityOperation, the ``strategyParams`` of a MobilityRequest).
The formats are fixed by CARMA v2 so that this platform interoperates with it:

* ``STATUS|CMDSPEED:%.2f,DTD:%.2f,SPEED:%.2f`` -- every member, every 100 ms: its commanded
  speed (m/s), its downtrack distance on the route (m) and its measured speed (m/s).
  **Extension**: a CACC needs the acceleration the member *commands*, which is what makes
  a predecessor-feedforward law string stable (measured accelerations are not enough,
  REFERENCE "Standard platoon disturbance").  A STATUS may therefore end with
  ``,ACCEL:%.2f`` (m/s^2).  It is written only when the sender has one to give and read
  when present; without it the string is byte-for-byte CARMA v2, so v2 vehicles still
  parse it (they split on ``,`` and read the first three fields by position).
* ``INFO|REAR:<bsm id>,LENGTH:%.2f,SPEED:%.2f,SIZE:%d,DTD:%.2f`` -- the leader, every 200 ms:
  the BSM id of the platoon's rear vehicle, the platoon length (m), the leader's speed
  (m/s), the number of members and the leader's downtrack distance (m).
* ``SIZE:%d,SPEED:%.2f,DTD:%.2f`` -- the ``strategyParams`` of a joinPlatoonAtRear request:
  the joiner's own platoon size (1 for a lone vehicle), speed (m/s) and downtrack (m).
* ``DEPART|NEXT:<static id>`` -- this platform's departure notice (CARMA v2 has no
  operation for it): a member leaving broadcasts it with the platoon id as plan id;
  ``NEXT`` names the member that takes over as leader when the leader leaves, or is
  ``NONE`` (a follower leaving, or a leader dissolving the platoon).

Parsing is strict -- fields in the documented order, nothing missing or extra, numbers
finite -- because a silently misread downtrack moves a vehicle in a gap controller.
Every failure raises :class:`PlatoonParamsError` with one line naming the field and the
text.  Formatting checks its inputs the same way, so a plug-in never puts ``nan`` on air.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from carma.guidance.plugins import PluginError
from carma.msgs.mobility_params import MobilityParamsError, split_params

__all__ = [
    "INFO_PERIOD_S",
    "NO_NEXT_LEADER",
    "PLATOONING_STRATEGY",
    "STATUS_PERIOD_S",
    "DepartureParams",
    "InfoParams",
    "JoinParams",
    "PlatoonParamsError",
    "StatusParams",
    "format_departure",
    "format_info",
    "format_join_params",
    "format_status",
    "parse_departure",
    "parse_info",
    "parse_join_params",
    "parse_status",
]

#: The strategy string of every platooning message (CARMA v2).
PLATOONING_STRATEGY = "Carma/Platooning"
#: STATUS period (CARMA v2: 100 ms).
STATUS_PERIOD_S = 0.1
#: INFO period (CARMA v2: 200 ms).
INFO_PERIOD_S = 0.2
#: ``NEXT`` value of a departure notice that hands the platoon to nobody.
NO_NEXT_LEADER = "NONE"

_NUMBER = re.compile(r"-?[0-9]+(\.[0-9]+)?")
_INTEGER = re.compile(r"[0-9]+")
_ID = re.compile(r"[0-9A-Za-z_.\-]{1,16}")


class PlatoonParamsError(PluginError):
    """A platooning parameter string, a value to format into one, or a platooning setting is invalid."""


@dataclass(frozen=True, slots=True)
class StatusParams:
    """A member's STATUS: commanded speed, downtrack, speed, and (extension) commanded acceleration."""

    cmd_speed_mps: float
    downtrack_m: float
    speed_mps: float
    accel_mps2: float | None = None


@dataclass(frozen=True, slots=True)
class InfoParams:
    """The leader's INFO: rear vehicle's BSM id, platoon length, leader speed, size, leader downtrack."""

    rear_bsm_id: str
    length_m: float
    speed_mps: float
    size: int
    downtrack_m: float


@dataclass(frozen=True, slots=True)
class JoinParams:
    """A joinPlatoonAtRear request's parameters: the joiner's platoon size, speed and downtrack."""

    size: int
    speed_mps: float
    downtrack_m: float


@dataclass(frozen=True, slots=True)
class DepartureParams:
    """A departure notice: the static id of the member taking over, or None."""

    next_leader_id: str | None


# -- checks on values to format ------------------------------------------------------------
def _finite(kind: str, field: str, value: float, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PlatoonParamsError(f"platooning {kind}: {field} must be a finite number, got {value!r}")
    if minimum is not None and value < minimum:
        raise PlatoonParamsError(f"platooning {kind}: {field} must be >= {minimum}, got {value!r}")
    return float(value)


def _count(kind: str, field: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise PlatoonParamsError(f"platooning {kind}: {field} must be an int >= 1, got {value!r}")
    return value


def _ident(kind: str, field: str, value: str) -> str:
    if not isinstance(value, str) or not _ID.fullmatch(value):
        raise PlatoonParamsError(f"platooning {kind}: {field} must be 1..16 characters of [0-9A-Za-z_.-], "
                                 f"got {value!r}")
    return value


# -- parsing ------------------------------------------------------------------------------
def _fields(kind: str, text: object, prefix: str, keys: tuple[str, ...],
            optional_last: str | None = None) -> dict[str, str]:
    """Split ``<prefix>KEY:v,KEY:v`` into its values, checking order and presence of every key."""
    try:
        return split_params(text, prefix, keys, optional_last)
    except MobilityParamsError as exc:
        raise PlatoonParamsError(f"platooning {kind}: {exc}") from None


def _number(kind: str, key: str, value: str, text: str, minimum: float | None = None) -> float:
    if not _NUMBER.fullmatch(value):
        raise PlatoonParamsError(f"platooning {kind}: field {key} is not a number: {value!r} in {text!r:.120}")
    number = float(value)
    if minimum is not None and number < minimum:
        raise PlatoonParamsError(f"platooning {kind}: field {key} must be >= {minimum}: {value!r} in {text!r:.120}")
    return number


def _integer(kind: str, key: str, value: str, text: str) -> int:
    if not _INTEGER.fullmatch(value) or int(value) < 1:
        raise PlatoonParamsError(f"platooning {kind}: field {key} is not an integer >= 1: {value!r} "
                                 f"in {text!r:.120}")
    return int(value)


# -- STATUS -------------------------------------------------------------------------------
def format_status(cmd_speed_mps: float, downtrack_m: float, speed_mps: float,
                  accel_mps2: float | None = None) -> str:
    """``STATUS|CMDSPEED:%.2f,DTD:%.2f,SPEED:%.2f`` (plus ``,ACCEL:%.2f`` when ``accel_mps2`` is given)."""
    text = (f"STATUS|CMDSPEED:{_finite('STATUS', 'CMDSPEED', cmd_speed_mps, 0.0):.2f},"
            f"DTD:{_finite('STATUS', 'DTD', downtrack_m):.2f},"
            f"SPEED:{_finite('STATUS', 'SPEED', speed_mps, 0.0):.2f}")
    if accel_mps2 is not None:
        text += f",ACCEL:{_finite('STATUS', 'ACCEL', accel_mps2):.2f}"
    return text


def parse_status(text: str) -> StatusParams:
    """Read a STATUS string (CARMA v2's three fields, optionally ACCEL last)."""
    v = _fields("STATUS", text, "STATUS|", ("CMDSPEED", "DTD", "SPEED"), optional_last="ACCEL")
    return StatusParams(
        cmd_speed_mps=_number("STATUS", "CMDSPEED", v["CMDSPEED"], text, 0.0),
        downtrack_m=_number("STATUS", "DTD", v["DTD"], text),
        speed_mps=_number("STATUS", "SPEED", v["SPEED"], text, 0.0),
        accel_mps2=_number("STATUS", "ACCEL", v["ACCEL"], text) if "ACCEL" in v else None,
    )


# -- INFO ---------------------------------------------------------------------------------
def format_info(rear_bsm_id: str, length_m: float, speed_mps: float, size: int, downtrack_m: float) -> str:
    """``INFO|REAR:<bsm id>,LENGTH:%.2f,SPEED:%.2f,SIZE:%d,DTD:%.2f``."""
    return (f"INFO|REAR:{_ident('INFO', 'REAR', rear_bsm_id)},"
            f"LENGTH:{_finite('INFO', 'LENGTH', length_m, 0.0):.2f},"
            f"SPEED:{_finite('INFO', 'SPEED', speed_mps, 0.0):.2f},"
            f"SIZE:{_count('INFO', 'SIZE', size)},"
            f"DTD:{_finite('INFO', 'DTD', downtrack_m):.2f}")


def parse_info(text: str) -> InfoParams:
    """Read an INFO string."""
    v = _fields("INFO", text, "INFO|", ("REAR", "LENGTH", "SPEED", "SIZE", "DTD"))
    if not _ID.fullmatch(v["REAR"]):
        raise PlatoonParamsError(f"platooning INFO: field REAR is not a BSM id: {v['REAR']!r} in {text!r:.120}")
    return InfoParams(
        rear_bsm_id=v["REAR"],
        length_m=_number("INFO", "LENGTH", v["LENGTH"], text, 0.0),
        speed_mps=_number("INFO", "SPEED", v["SPEED"], text, 0.0),
        size=_integer("INFO", "SIZE", v["SIZE"], text),
        downtrack_m=_number("INFO", "DTD", v["DTD"], text),
    )


# -- join request -------------------------------------------------------------------------
def format_join_params(size: int, speed_mps: float, downtrack_m: float) -> str:
    """``SIZE:%d,SPEED:%.2f,DTD:%.2f`` (the strategyParams of a joinPlatoonAtRear request)."""
    return (f"SIZE:{_count('join request', 'SIZE', size)},"
            f"SPEED:{_finite('join request', 'SPEED', speed_mps, 0.0):.2f},"
            f"DTD:{_finite('join request', 'DTD', downtrack_m):.2f}")


def parse_join_params(text: str) -> JoinParams:
    """Read a join request's parameters."""
    v = _fields("join request", text, "", ("SIZE", "SPEED", "DTD"))
    return JoinParams(
        size=_integer("join request", "SIZE", v["SIZE"], text),
        speed_mps=_number("join request", "SPEED", v["SPEED"], text, 0.0),
        downtrack_m=_number("join request", "DTD", v["DTD"], text),
    )


# -- departure ----------------------------------------------------------------------------
def format_departure(next_leader_id: str | None) -> str:
    """``DEPART|NEXT:<static id>`` (``NEXT:NONE`` when nobody takes over)."""
    if next_leader_id is None:
        return f"DEPART|NEXT:{NO_NEXT_LEADER}"
    if next_leader_id == NO_NEXT_LEADER:
        raise PlatoonParamsError(f"platooning DEPART: NEXT may not be the reserved id {NO_NEXT_LEADER!r}")
    return f"DEPART|NEXT:{_ident('DEPART', 'NEXT', next_leader_id)}"


def parse_departure(text: str) -> DepartureParams:
    """Read a departure notice."""
    v = _fields("DEPART", text, "DEPART|", ("NEXT",))
    if not _ID.fullmatch(v["NEXT"]):
        raise PlatoonParamsError(f"platooning DEPART: field NEXT is not a static id: {v['NEXT']!r} in {text!r:.120}")
    return DepartureParams(None if v["NEXT"] == NO_NEXT_LEADER else v["NEXT"])
