"""The cooperative merge strategy strings as the vehicle reads and writes them.

Strategy ``"Carma/CooperativeMerge"`` (REFERENCE.md, "Cooperative ramp merge in CARMA v2"):
the RSU's INFO request and COMMAND operations, the vehicle's MERGE request and STATUS
operations.  The meaning of every field is in docs/COOPERATIVE_MERGE.md.  A plug-in imports
only the plug-in API, so this is the vehicle's own copy of the formats; a test checks it
against the RSU's (:mod:`carma.infrastructure.ramp_meter.protocol`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "STRATEGY",
    "Command",
    "Info",
    "MergeMessageError",
    "ecef_to_geodetic",
    "format_merge",
    "format_status",
    "parse_command",
    "parse_info",
]

STRATEGY = "Carma/CooperativeMerge"


class MergeMessageError(ValueError):
    """A malformed cooperative merge string (one line naming it and the field)."""


@dataclass(frozen=True)
class Info:
    """The RSU's INFO: meter radius, meter -> merge point, merge zone length [m]."""

    radius_m: float
    merge_dist_m: float
    merge_length_m: float


@dataclass(frozen=True)
class Command:
    """An RSU COMMAND: target speed [m/s], acceleration magnitude [m/s^2], steering angle [deg]."""

    speed_mps: float
    accel_mps2: float
    steering_angle_deg: float


def _values(kind: str, text: object, keys: tuple[str, ...]) -> list[float]:
    if not isinstance(text, str) or not text.startswith(kind + "|"):
        raise MergeMessageError(f"{kind}: expected a string starting {kind + '|'!r}, got {text!r:.80}")
    items = [item.partition(":") for item in text[len(kind) + 1:].split(",")]
    if tuple(k.strip() for k, _, _ in items) != keys or any(not sep for _, sep, _ in items):
        raise MergeMessageError(f"{kind}: expected fields {', '.join(keys)} in {text!r:.80}")
    out = []
    for key, _, value in items:
        try:
            number = float(value)
        except ValueError:
            raise MergeMessageError(f"{kind}: {key} {value!r} is not a number") from None
        if not math.isfinite(number):
            raise MergeMessageError(f"{kind}: {key} must be finite, got {value!r}")
        out.append(number)
    return out


def parse_info(text: str) -> Info:
    info = Info(*_values("INFO", text, ("RADIUS", "MERGE_DIST", "MERGE_LENGTH")))
    if info.radius_m <= 0.0 or info.merge_length_m <= 0.0 or info.merge_dist_m <= 0.0:
        raise MergeMessageError(f"INFO: RADIUS, MERGE_DIST and MERGE_LENGTH must be > 0 in {text!r}")
    return info


def parse_command(text: str) -> Command:
    cmd = Command(*_values("COMMAND", text, ("SPEED", "ACCEL", "STEERING_ANGLE")))
    if cmd.speed_mps < 0.0 or cmd.accel_mps2 < 0.0:
        raise MergeMessageError(f"COMMAND: SPEED and ACCEL must be >= 0 in {text!r}")
    return cmd


def format_merge(max_accel_mps2: float, lag_s: float, dist_m: float) -> str:
    return f"MERGE|MAX_ACCEL:{max_accel_mps2:.2f},LAG:{lag_s:.2f},DIST:{dist_m:.2f}"


def format_status(meter_dist_m: float, merge_dist_m: float, speed_mps: float, lane: int) -> str:
    return f"STATUS|METER_DIST:{meter_dist_m:.2f},MERGE_DIST:{merge_dist_m:.2f},SPEED:{speed_mps:.2f},LANE:{lane:d}"


_A_M = 6_378_137.0
_F = 1.0 / 298.257_223_563
_E2 = _F * (2.0 - _F)
_B_M = _A_M * (1.0 - _F)
_EP2 = (_A_M**2 - _B_M**2) / _B_M**2


def ecef_to_geodetic(x_m: float, y_m: float, z_m: float) -> tuple[float, float]:
    """WGS-84 ``(latitude_deg, longitude_deg)`` of an ECEF point (Bowring's closed form: well
    under a millimetre near the Earth's surface)."""
    p = math.hypot(x_m, y_m)
    theta = math.atan2(z_m * _A_M, p * _B_M)
    lat = math.atan2(z_m + _EP2 * _B_M * math.sin(theta) ** 3, p - _E2 * _A_M * math.cos(theta) ** 3)
    return math.degrees(lat), math.degrees(math.atan2(y_m, x_m))
