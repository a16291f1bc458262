"""The cooperative merge strategy's parameter strings (CARMA v2, REFERENCE.md "Cooperative ramp merge").

Strategy ``"Carma/CooperativeMerge"``; four strings, each ``KIND|KEY:value,KEY:value``:

* ``INFO|RADIUS:%.2f,MERGE_DIST:%.2f,MERGE_LENGTH:%.2f`` -- the RSU's broadcast
  MobilityRequest, 2 Hz.  The request's location is the meter (the RSU stands at it);
  ``RADIUS`` is how close to the meter [m] a vehicle counts as *at* it, ``MERGE_DIST`` the
  distance from the meter to the merge point [m] (where the lane change starts),
  ``MERGE_LENGTH`` the length of the merge zone after the merge point [m] (to the end of
  the acceleration lane).
* ``MERGE|MAX_ACCEL:%.2f,LAG:%.2f,DIST:%.2f`` -- the vehicle's unicast MobilityRequest
  answering an INFO: its usable acceleration [m/s^2], its driver (lateral) lag [s] and
  its distance to the meter [m].
* ``COMMAND|SPEED:%.2f,ACCEL:%.2f,STEERING_ANGLE:%.2f`` -- the RSU's unicast
  MobilityOperation to the vehicle it meters, 10 Hz: target speed [m/s], acceleration
  magnitude to reach it with [m/s^2], steering angle [deg] (0: the RSU does not steer;
  the vehicle changes lanes at the merge point).
* ``STATUS|METER_DIST:%.2f,MERGE_DIST:%.2f,SPEED:%.2f,LANE:%d`` -- the vehicle's unicast
  MobilityOperation back, 10 Hz: distance to the meter and to the merge point [m]
  (negative once past), speed [m/s], lane index (0 = the ramp / acceleration lane).

One definition for both ends: the RSU's ramp meter (:mod:`carma.infrastructure.ramp_meter`)
and the vehicle's plug-in (:mod:`carma.plugins.cooperative_merge`) import it from ``msgs``,
the layer both may use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from carma.msgs.mobility_params import MobilityParamsError, split_params

__all__ = [
    "STRATEGY",
    "Command",
    "Info",
    "MergeProtocolError",
    "MergeRequest",
    "Status",
    "format_command",
    "format_info",
    "format_merge",
    "format_status",
    "parse_command",
    "parse_info",
    "parse_merge",
    "parse_status",
]

#: Mobility strategy string of cooperative merge messages.
STRATEGY = "Carma/CooperativeMerge"


class MergeProtocolError(ValueError):
    """A cooperative merge parameter string is malformed (one line naming the string and the field)."""


@dataclass(frozen=True)
class Info:
    radius_m: float
    merge_dist_m: float
    merge_length_m: float


@dataclass(frozen=True)
class MergeRequest:
    max_accel_mps2: float
    lag_s: float
    dist_m: float


@dataclass(frozen=True)
class Command:
    speed_mps: float
    accel_mps2: float
    steering_angle_deg: float


@dataclass(frozen=True)
class Status:
    meter_dist_m: float
    merge_dist_m: float
    speed_mps: float
    lane: int


def _num(kind: str, key: str, value: float) -> str:
    if not math.isfinite(value):
        raise MergeProtocolError(f"{kind}: {key} must be finite, got {value!r}")
    return f"{value:.2f}"


def format_info(radius_m: float, merge_dist_m: float, merge_length_m: float) -> str:
    return (f"INFO|RADIUS:{_num('INFO', 'RADIUS', radius_m)},MERGE_DIST:{_num('INFO', 'MERGE_DIST', merge_dist_m)},"
            f"MERGE_LENGTH:{_num('INFO', 'MERGE_LENGTH', merge_length_m)}")


def format_merge(max_accel_mps2: float, lag_s: float, dist_m: float) -> str:
    return (f"MERGE|MAX_ACCEL:{_num('MERGE', 'MAX_ACCEL', max_accel_mps2)},LAG:{_num('MERGE', 'LAG', lag_s)},"
            f"DIST:{_num('MERGE', 'DIST', dist_m)}")


def format_command(speed_mps: float, accel_mps2: float, steering_angle_deg: float = 0.0) -> str:
    return (f"COMMAND|SPEED:{_num('COMMAND', 'SPEED', speed_mps)},ACCEL:{_num('COMMAND', 'ACCEL', accel_mps2)},"
            f"STEERING_ANGLE:{_num('COMMAND', 'STEERING_ANGLE', steering_angle_deg)}")


def format_status(meter_dist_m: float, merge_dist_m: float, speed_mps: float, lane: int) -> str:
    return (f"STATUS|METER_DIST:{_num('STATUS', 'METER_DIST', meter_dist_m)},"
            f"MERGE_DIST:{_num('STATUS', 'MERGE_DIST', merge_dist_m)},SPEED:{_num('STATUS', 'SPEED', speed_mps)},"
            f"LANE:{int(lane):d}")


def _fields(kind: str, text: object, keys: tuple[str, ...]) -> dict[str, str]:
    try:
        return split_params(text, kind + "|", keys)
    except MobilityParamsError as exc:
        raise MergeProtocolError(f"{kind}: {exc}") from None


def _float(kind: str, key: str, value: str) -> float:
    try:
        number = float(value)
    except ValueError:
        raise MergeProtocolError(f"{kind}: {key} {value!r} is not a number") from None
    if not math.isfinite(number):
        raise MergeProtocolError(f"{kind}: {key} must be finite, got {value!r}")
    return number


def parse_info(text: str) -> Info:
    f = _fields("INFO", text, ("RADIUS", "MERGE_DIST", "MERGE_LENGTH"))
    info = Info(*(_float("INFO", k, f[k]) for k in ("RADIUS", "MERGE_DIST", "MERGE_LENGTH")))
    if info.radius_m <= 0.0 or info.merge_length_m <= 0.0:
        raise MergeProtocolError(f"INFO: RADIUS and MERGE_LENGTH must be > 0 in {text!r}")
    return info


def parse_merge(text: str) -> MergeRequest:
    f = _fields("MERGE", text, ("MAX_ACCEL", "LAG", "DIST"))
    req = MergeRequest(*(_float("MERGE", k, f[k]) for k in ("MAX_ACCEL", "LAG", "DIST")))
    if req.max_accel_mps2 <= 0.0 or req.lag_s < 0.0:
        raise MergeProtocolError(f"MERGE: MAX_ACCEL must be > 0 and LAG >= 0 in {text!r}")
    return req


def parse_command(text: str) -> Command:
    f = _fields("COMMAND", text, ("SPEED", "ACCEL", "STEERING_ANGLE"))
    cmd = Command(*(_float("COMMAND", k, f[k]) for k in ("SPEED", "ACCEL", "STEERING_ANGLE")))
    if cmd.speed_mps < 0.0 or cmd.accel_mps2 < 0.0:
        raise MergeProtocolError(f"COMMAND: SPEED and ACCEL must be >= 0 in {text!r}")
    return cmd


def parse_status(text: str) -> Status:
    f = _fields("STATUS", text, ("METER_DIST", "MERGE_DIST", "SPEED", "LANE"))
    try:
        lane = int(f["LANE"])
    except ValueError:
        raise MergeProtocolError(f"STATUS: LANE {f['LANE']!r} is not an integer") from None
    return Status(_float("STATUS", "METER_DIST", f["METER_DIST"]), _float("STATUS", "MERGE_DIST", f["MERGE_DIST"]),
                  _float("STATUS", "SPEED", f["SPEED"]), lane)
