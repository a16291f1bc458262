"""Recent ground truth of one vehicle, and true bumper-to-bumper gaps between two vehicles.

The world publishes ``/<vehicle>/sim/truth`` (SimVehicleTruth) every step: the footprint
centre in WGS-84, heading, speed and length.  :class:`TruthTrack` keeps the last few
seconds of it so that a gap can be measured at the stamp of a message published between
two world steps (positions interpolated linearly; the step is 0.1 s or less, over which a
vehicle's path is straight to well under a millimetre).  :func:`true_gap_m` is the
distance from the follower's front bumper to the predecessor's rear bumper along the
follower's heading -- the body-frame ``x`` of the predecessor, less the half lengths, the
same convention as the simulator's ``/<vehicle>/sim/surroundings`` and
:class:`carma.report.metrics.VehicleMetrics`.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from carma import msgs
from carma.environment.geometry import geodetic_to_ecef

__all__ = ["TruthPoint", "TruthTrack", "true_gap_m"]

MAX_BRACKET_S = 0.5
"""Truth samples further apart than this do not bracket a time (a gap in the truth)."""


@dataclass(frozen=True, slots=True)
class TruthPoint:
    """One vehicle's truth at one time, in ECEF, with its forward unit vector."""

    t_s: float
    ecef_m: tuple[float, float, float]
    forward: tuple[float, float, float]  # unit vector along the heading, ECEF axes
    speed_mps: float
    length_m: float


def _forward_ecef(lat_deg: float, lon_deg: float, heading_deg: float) -> tuple[float, float, float]:
    """Unit vector along a heading (clockwise from true north) at a position, in ECEF."""
    lat, lon, heading = math.radians(lat_deg), math.radians(lon_deg), math.radians(heading_deg)
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    east = (-so, co, 0.0)
    north = (-sl * co, -sl * so, cl)
    sh, ch = math.sin(heading), math.cos(heading)
    return (sh * east[0] + ch * north[0], sh * east[1] + ch * north[1], sh * east[2] + ch * north[2])


class TruthTrack:
    """The last ``window`` truth messages of one vehicle (raw; converted when a gap is asked)."""

    def __init__(self, vehicle_id: str, window: int = 64, default_length_m: float | None = None) -> None:
        if window < 2:
            raise ValueError(f"truth track {vehicle_id}: window must be at least 2 samples, got {window}")
        self.vehicle_id = vehicle_id
        self.default_length_m = default_length_m
        self._times: deque[float] = deque(maxlen=window)
        self._rows: deque[tuple[float, float, float, float, float, float]] = deque(maxlen=window)

    def add(self, msg: Any) -> None:
        """Keep one SimVehicleTruth (out-of-order or repeated stamps are dropped)."""
        t = msgs.to_seconds(msg.header.stamp)
        if self._times and t <= self._times[-1]:
            return
        self._times.append(t)
        self._rows.append((msg.latitude_deg, msg.longitude_deg, msg.altitude_m, msg.heading_deg,
                           msg.speed_mps, msg.length_m))

    @property
    def latest_s(self) -> float | None:
        return self._times[-1] if self._times else None

    def _point(self, t: float, row: tuple, heading_deg: float | None = None) -> TruthPoint:
        lat, lon, alt, heading, speed, length = row
        if not length > 0.0 and self.default_length_m is not None:
            length = self.default_length_m
        return TruthPoint(t, geodetic_to_ecef(float(lat), float(lon), float(alt)),
                          _forward_ecef(lat, lon, heading if heading_deg is None else heading_deg),
                          float(speed), float(length))

    def at(self, t_s: float, tolerance_s: float = 1e-6) -> TruthPoint | None:
        """The truth at ``t_s``: a stored sample within ``tolerance_s``, else interpolated
        between the two samples around it; ``None`` when the stored samples do not bracket it."""
        times = self._times
        if not times:
            return None
        i = bisect.bisect_right(times, t_s + tolerance_s) - 1
        if i >= 0 and abs(t_s - times[i]) <= tolerance_s:
            return self._point(t_s, self._rows[i])
        if i < 0 or i + 1 >= len(times) or times[i + 1] - times[i] > MAX_BRACKET_S:
            return None
        a, b = self._rows[i], self._rows[i + 1]
        w = (t_s - times[i]) / (times[i + 1] - times[i])
        row = tuple(a[k] + w * (b[k] - a[k]) for k in (0, 1, 2)) + (a[3], a[4] + w * (b[4] - a[4]), a[5])
        return self._point(t_s, row, heading_deg=(a if w < 0.5 else b)[3])


def true_gap_m(follower: TruthPoint, predecessor: TruthPoint) -> float:
    """Front bumper of ``follower`` to rear bumper of ``predecessor``, along the follower's
    heading [m] (negative when they overlap)."""
    d = [p - f for p, f in zip(predecessor.ecef_m, follower.ecef_m)]
    along = d[0] * follower.forward[0] + d[1] * follower.forward[1] + d[2] * follower.forward[2]
    return along - (follower.length_m + predecessor.length_m) / 2.0
