"""Geometric checks of a loaded route: the mistakes a file can make while every value is valid.

:func:`geometry_problems` looks at the waypoints as a driver would and reports, with
the waypoint index and by how much:

* **swapped latitude/longitude** -- a waypoint far from its neighbours that, with its
  two coordinates exchanged, would sit between them;
* **jumps** -- a segment far longer than the route's typical spacing (a typo in a
  coordinate, a missing stretch);
* **reversals** -- the route turning back on itself (a turn above ``reversal_deg``);
* **kinks** -- a turn sharper than the road allows at its speed limit: the tightest arc
  that fits the corner (tangent to both segments at their midpoints) has a radius below
  ``speed^2 / max_lateral_accel_mps2``;
* **length** -- the route's length far from the length its description states
  (``"2 km"``, ``"850 m long"``; any of the stated lengths may match; other distances
  such as ``"R 400 m"`` are not lengths).

Each problem is a :class:`RouteFileError` (``FILE: waypoint N: geometry: reason``), so
``carma route check`` prints them like the file's other problems.  The scenario loader
can use :func:`position_problem` to check that a vehicle's start is on its route.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from carma.environment.route.errors import RouteError, RouteFileError
from carma.environment.route.route import Route

__all__ = ["GeometryLimits", "geometry_problems", "position_problem", "described_lengths_m"]

_KEY = "geometry"
_LENGTH = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?)\s*(?:(km)\b|m\s+long\b)")


@dataclass(frozen=True, slots=True)
class GeometryLimits:
    """Thresholds of :func:`geometry_problems`.

    ``jump_factor`` x the median segment length (and at least ``min_jump_m``) makes a
    jump; ``max_lateral_accel_mps2`` bounds the curve radius at the speed limit (about
    0.3 g: looser than road design, so only mistakes trip it); ``length_tolerance``
    is the relative difference from a described length that is still fine.
    """

    jump_factor: float = 10.0
    min_jump_m: float = 500.0
    reversal_deg: float = 150.0
    max_lateral_accel_mps2: float = 3.0
    min_turn_deg: float = 1.0
    length_tolerance: float = 0.1


def described_lengths_m(description: str) -> list[float]:
    """Lengths a description states, in metres ("2 km" -> 2000.0, "850 m long" -> 850.0)."""
    return [float(n) * (1000.0 if km else 1.0) for n, km in _LENGTH.findall(description or "")]


def _turn_deg(yaw_a: float, yaw_b: float) -> float:
    return abs(math.degrees((yaw_b - yaw_a + math.pi) % (2.0 * math.pi) - math.pi))


def _swapped_fits(route: Route, i: int, reach_m: float) -> bool:
    """Would waypoint ``i`` with latitude and longitude exchanged lie near its neighbours?"""
    wp = route.waypoints[i]
    lat, lon = wp.longitude_deg, wp.latitude_deg
    if not -90.0 <= lat <= 90.0:
        return False
    east, north, _ = route.frame.to_enu(lat, lon, wp.altitude_m)
    pts = route.polyline.points  # in the route frame, as the swapped point is
    neighbours = [pts[j] for j in (i - 1, i + 1) if 0 <= j < len(pts)]
    return bool(neighbours) and all(math.hypot(east - p[0], north - p[1]) <= reach_m for p in neighbours)


def geometry_problems(route: Route, limits: GeometryLimits | None = None) -> list[RouteFileError]:
    """Every geometric mistake of ``route`` (empty when it looks like a road)."""
    lim = limits or GeometryLimits()
    source = route.source or route.name
    lengths = np.asarray(route.polyline.segment_lengths_m, dtype=float)
    problems: list[RouteFileError] = []
    median = float(np.median(lengths)) if len(lengths) else 0.0
    jump_m = max(lim.jump_factor * median, lim.min_jump_m)
    swapped: set[int] = set()
    for i in range(len(route.waypoints)):
        far = [lengths[k] for k in (i - 1, i) if 0 <= k < len(lengths)]
        if far and min(far) > jump_m and _swapped_fits(route, i, jump_m):
            swapped.add(i)
            wp = route.waypoints[i]
            problems.append(RouteFileError(
                source, f"latitude and longitude look swapped ({wp.latitude_deg:.6f}, {wp.longitude_deg:.6f}): "
                        f"{min(far) / 1000.0:.0f} km from its neighbours, exchanged it would lie between them",
                i, _KEY))
    for k, length in enumerate(lengths):
        if length > jump_m and k not in swapped and k + 1 not in swapped:
            problems.append(RouteFileError(
                source, f"jumps {length:.0f} m to waypoint {k + 1} ({length / max(median, 1e-9):.0f} x the median "
                        f"spacing {median:.0f} m)", k, _KEY))
    segs = route.segments
    for k in range(1, len(segs)):
        if {k - 1, k, k + 1} & swapped:
            continue
        a, b = segs[k - 1], segs[k]
        turn = _turn_deg(a.yaw_rad, b.yaw_rad)
        if turn >= lim.reversal_deg:
            problems.append(RouteFileError(source, f"reverses: turns {turn:.0f} deg back on the route", k, _KEY))
            continue
        if turn < lim.min_turn_deg:
            continue
        radius = 0.5 * min(a.length_m, b.length_m) / math.tan(math.radians(turn) / 2.0)
        speed = max(a.speed_limit_mps, b.speed_limit_mps)
        needed = speed * speed / lim.max_lateral_accel_mps2
        if radius < needed:
            problems.append(RouteFileError(
                source, f"kink: turns {turn:.1f} deg, the tightest arc through it has radius {radius:.0f} m; "
                        f"{speed:.1f} m/s needs at least {needed:.0f} m "
                        f"(lateral acceleration {lim.max_lateral_accel_mps2:.1f} m/s^2)", k, _KEY))
    stated = described_lengths_m(route.description)
    if stated and not swapped:
        closest = min(stated, key=lambda s: abs(s - route.length_m))
        if abs(closest - route.length_m) > lim.length_tolerance * closest:
            problems.append(RouteFileError(
                source, f"{_KEY}: length {route.length_m:.0f} m is {abs(route.length_m - closest):.0f} m "
                        f"({100.0 * abs(route.length_m - closest) / closest:.0f} %) from the {closest:.0f} m "
                        f"the description states"))
    return problems


def position_problem(route: Route, latitude_deg: float, longitude_deg: float, what: str = "position") -> str | None:
    """Why ``what`` at (latitude, longitude) is not on ``route`` (outside its crosstrack bounds,
    before its start or past its end), or None when it is on it."""
    try:
        pos = route.locate(latitude_deg, longitude_deg)
    except RouteError as exc:
        return f"{what}: {exc}"
    if pos.downtrack_m < 0.0 or pos.downtrack_m > route.length_m:
        return (f"{what} is {pos.downtrack_m:.1f} m along route {route.name!r}, outside 0..{route.length_m:.1f} m")
    if not pos.in_bounds:
        lo, hi = route.segments[pos.segment_index].bounds_at(pos.segment_downtrack_m)
        return (f"{what} is {pos.crosstrack_m:.2f} m across route {route.name!r} at {pos.downtrack_m:.1f} m, "
                f"outside its bounds [{lo:.2f}, {hi:.2f}] m")
    return None
