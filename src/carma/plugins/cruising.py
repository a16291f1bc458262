"""Cruising: the default longitudinal plan, following the route's speed limits.

The plug-in fills every longitudinal span the higher-priority plug-ins left free with
steady speeds and speed changes.  It slows down *before* a span where the limit drops
(so the limit is never exceeded) and speeds up only once a higher limit applies, within
the vehicle's acceleration limits; each span ends at the speed the next planned
maneuver starts with.  Being last in priority, it guarantees the trajectory is full.

The limits come from the route's span query (``route.speed_limit_spans``: one entry
per change of limit, overrides included), never from sampling.  The profile itself is
:func:`plan_speed_profile`, a pure function of the limits.

The operator's speed limit (``services.operator_speed_limit``, set on ``/<veh>/ui/speed_limit``)
caps the plan from the trajectory's start on, as one more span (min with the route's).  The
ramp to it uses the command's rates, never more than the vehicle's (0: the vehicle's): a
limit below the current speed brakes from the trajectory start at the command's decel, and
every speed-up while it is in force uses the command's accel.  Once it is cleared, cruising
returns to the route's limits at the accel of the limit that was in force, and uses the
vehicle's again once it is back at the route's limit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from carma.guidance.plugins import (
    Dimension,
    LongitudinalManeuver,
    PlanResponse,
    PluginError,
    PluginServices,
    SlowDown,
    SpeedLimitSpan,
    SpeedUp,
    SteadySpeed,
    StrategicPlugin,
    Trajectory,
)

__all__ = [
    "SpeedLimitSpan",
    "ProfilePiece",
    "plan_speed_profile",
    "profile_maneuvers",
    "CruisingPlugin",
]

#: Pieces shorter than this are merged into their neighbours [m].
_MIN_PIECE_M = 0.05
#: Speeds closer than this are one speed [m/s].
_SPEED_EPS_MPS = 1e-6
#: After the operator's limit is cleared, the plan is back at the route's limit this close [m/s].
_BACK_TOLERANCE_MPS = 0.1


@dataclass(frozen=True, slots=True)
class ProfilePiece:
    """A constant-acceleration piece of a speed profile."""

    start_dist_m: float
    end_dist_m: float
    start_speed_mps: float
    end_speed_mps: float

    @property
    def accel_mps2(self) -> float:
        """Constant acceleration of the piece [m/s^2]."""
        return (self.end_speed_mps**2 - self.start_speed_mps**2) / (2.0 * (self.end_dist_m - self.start_dist_m))


@dataclass(frozen=True, slots=True)
class _Line:
    """``u(d) = u0 + slope * (d - d0)`` (u is speed squared) on ``[lo, hi]``."""

    u0: float
    d0: float
    slope: float
    lo: float = -math.inf
    hi: float = math.inf

    def at(self, d: float) -> float:
        return self.u0 + self.slope * (d - self.d0)

    def covers(self, d: float) -> bool:
        return self.lo - 1e-9 <= d <= self.hi + 1e-9


def plan_speed_profile(start_dist_m: float, end_dist_m: float, entry_speed_mps: float,
                       limits: Sequence[SpeedLimitSpan], max_accel_mps2: float, max_decel_mps2: float,
                       speed_cap_mps: float, exit_speed_mps: float | None = None,
                       entry_decel_mps2: float | None = None) -> list[ProfilePiece]:
    """The fastest speed profile over ``[start, end]`` within limits and acceleration bounds.

    The profile never exceeds the speed limit at any point: it slows down *before* a
    span with a lower limit (at ``max_decel_mps2``) and speeds up only once the higher
    limit applies (at ``max_accel_mps2``).  Spans beyond ``end_dist_m`` still constrain
    the end speed, so the next plan can always slow down in time.  ``exit_speed_mps``
    makes the profile end at that speed when reachable (below it otherwise).  When the
    entry speed is above what is allowed, the profile brakes at ``entry_decel_mps2``
    (at most ``max_decel_mps2``, its default) until it is under -- the only case where a
    limit is exceeded, because it already was.

    Works on u = speed^2, where constant acceleration is a straight line: the profile is
    the lower envelope of the limit lines, the acceleration lines from the entry and from
    the end of every span, and the deceleration lines into the start of every span.
    Pieces are returned in order, contiguous, covering ``[start, end]``.
    """
    for name, value in (("start_dist_m", start_dist_m), ("end_dist_m", end_dist_m),
                        ("entry_speed_mps", entry_speed_mps), ("max_accel_mps2", max_accel_mps2),
                        ("max_decel_mps2", max_decel_mps2), ("speed_cap_mps", speed_cap_mps),
                        ("entry_decel_mps2", max_decel_mps2 if entry_decel_mps2 is None else entry_decel_mps2)):
        if not math.isfinite(value):
            raise PluginError(f"plan_speed_profile: {name} must be finite, got {value!r}")
    if entry_decel_mps2 is not None and not 0.0 < entry_decel_mps2 <= max_decel_mps2:
        raise PluginError(f"plan_speed_profile: entry_decel_mps2 must be in (0, max_decel_mps2 = "
                          f"{max_decel_mps2}], got {entry_decel_mps2!r}")
    if end_dist_m - start_dist_m < _MIN_PIECE_M:
        raise PluginError(f"plan_speed_profile: span [{start_dist_m}, {end_dist_m}] m is too short")
    if min(max_accel_mps2, max_decel_mps2, speed_cap_mps) <= 0.0 or entry_speed_mps < 0.0:
        raise PluginError("plan_speed_profile: accelerations and speed cap must be > 0, entry speed >= 0")
    a2, b2 = 2.0 * max_accel_mps2, 2.0 * max_decel_mps2
    lines: list[_Line] = [_Line(speed_cap_mps**2, 0.0, 0.0)]
    for span in limits:
        lim2 = max(min(span.speed_limit_mps, speed_cap_mps), 0.0) ** 2
        lines.append(_Line(lim2, span.start_dist_m, 0.0, span.start_dist_m, span.end_dist_m))
        lines.append(_Line(lim2, span.end_dist_m, a2, span.end_dist_m))  # speed up after it
        lines.append(_Line(lim2, span.start_dist_m, -b2, -math.inf, span.start_dist_m))  # slow before it
    if exit_speed_mps is not None:
        lines.append(_Line(max(exit_speed_mps, 0.0) ** 2, end_dist_m, -b2, -math.inf, end_dist_m))

    def envelope(d: float) -> _Line:
        return min((ln for ln in lines if ln.covers(d)), key=lambda ln: ln.at(d))

    entry2 = entry_speed_mps**2
    over: _Line | None = None
    if entry2 <= envelope(start_dist_m).at(start_dist_m) + 1e-9:
        lines.append(_Line(entry2, start_dist_m, a2, start_dist_m))
    else:
        entry_b2 = b2 if entry_decel_mps2 is None else 2.0 * entry_decel_mps2
        over = _Line(entry2, start_dist_m, -entry_b2, start_dist_m)  # too fast already: brake first

    def profile_line(d: float) -> _Line:
        env = envelope(d)
        if over is not None and over.at(d) > env.at(d):
            return over
        return env

    # Breakpoints: line domain edges and pairwise intersections inside (start, end).
    every = lines + ([over] if over is not None else [])
    points = {start_dist_m, end_dist_m}
    for ln in every:
        for edge in (ln.lo, ln.hi):
            if start_dist_m < edge < end_dist_m:
                points.add(edge)
    for i, l1 in enumerate(every):
        for l2 in every[i + 1:]:
            if abs(l1.slope - l2.slope) > 1e-12:
                d = (l2.at(0.0) - l1.at(0.0)) / (l1.slope - l2.slope)
                if start_dist_m < d < end_dist_m:
                    points.add(d)
    ordered = sorted(points)
    knots = [ordered[0]]
    for d in ordered[1:]:
        if d - knots[-1] >= _MIN_PIECE_M:
            knots.append(d)
    knots[-1] = end_dist_m

    pieces: list[ProfilePiece] = []
    u_p = entry2
    for p, q in zip(knots, knots[1:]):
        line = profile_line(0.5 * (p + q))
        # Follow the envelope, never steeper than the limits (continuity after merged knots).
        u_q = min(max(line.at(q), 0.0), u_p + a2 * (q - p))
        u_q = max(u_q, u_p - b2 * (q - p), 0.0)
        piece = ProfilePiece(p, q, math.sqrt(u_p), math.sqrt(u_q))
        if pieces and abs(_u_slope(pieces[-1]) - _u_slope(piece)) < 1e-6:
            last = pieces.pop()
            piece = ProfilePiece(last.start_dist_m, q, last.start_speed_mps, piece.end_speed_mps)
        pieces.append(piece)
        u_p = u_q
    return pieces


def _u_slope(piece: ProfilePiece) -> float:
    return (piece.end_speed_mps**2 - piece.start_speed_mps**2) / (piece.end_dist_m - piece.start_dist_m)


def profile_maneuvers(pieces: Sequence[ProfilePiece], max_accel_mps2: float, max_decel_mps2: float,
                      planner: str) -> list[LongitudinalManeuver]:
    """SpeedUp / SlowDown / SteadySpeed maneuvers for the profile ``pieces``."""
    maneuvers: list[LongitudinalManeuver] = []
    for piece in pieces:
        v0, v1 = piece.start_speed_mps, piece.end_speed_mps
        if abs(v1 - v0) <= _SPEED_EPS_MPS:
            maneuvers.append(SteadySpeed(piece.start_dist_m, piece.end_dist_m, start_speed_mps=v0,
                                         max_accel_mps2=max_accel_mps2, planner=planner))
        elif v1 > v0:
            maneuvers.append(SpeedUp(piece.start_dist_m, piece.end_dist_m, start_speed_mps=v0, end_speed_mps=v1,
                                     max_accel_mps2=max_accel_mps2, planner=planner))
        else:
            maneuvers.append(SlowDown(piece.start_dist_m, piece.end_dist_m, start_speed_mps=v0, end_speed_mps=v1,
                                      max_accel_mps2=max_decel_mps2, planner=planner))
    return maneuvers


class CruisingPlugin(StrategicPlugin):
    """Fills free longitudinal spans with the speed-limit profile of the route.

    Parameters: :class:`CruisingPlugin.Params`.  Without an active route it holds the
    entry speed (and reports itself unavailable).
    """

    name = "Cruising"
    version = "1.1.0"
    description = "Follows the route's speed limits with acceleration-limited ramps between segments."

    @dataclass(frozen=True)
    class Params:
        """Cruising's parameters (``guidance.plugin_params.Cruising``)."""

        #: Planned this far below the speed limit [m/s].
        speed_limit_margin_mps: float = field(default=0.0, metadata={"min": 0.0, "unit": "m/s"})

    def __init__(self, services: PluginServices) -> None:
        super().__init__(services)
        self._margin_mps = self.params.speed_limit_margin_mps
        #: After the operator's limit was cleared: the accel of the limit that was in force,
        #: used until the plan is back at the route's limit (None: the vehicle's accel).
        self._release_accel_mps2: float | None = None

    def loop(self) -> None:
        self.set_available(self.services.route is not None)

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        limits = self.services.maneuver_planner.limits
        route = self.services.route
        now = self.services.now()
        margin = self._margin_mps
        command = self.services.operator_speed_limit
        accel, decel = limits.max_accel_mps2, limits.max_decel_mps2
        entry_decel: float | None = None
        if command is not None:
            accel, entry_decel = _rate(command.accel_mps2, accel), _rate(command.decel_mps2, decel)
            self._release_accel_mps2 = accel
        elif self._release_accel_mps2 is not None:
            accel = min(self._release_accel_mps2, accel)
        for start, end in trajectory.free_spans(Dimension.LONGITUDINAL):
            entry = expected_entry_speed_mps
            if start > trajectory.start_dist_m:
                before = trajectory.planned_speed_at(start)
                entry = before if before is not None else entry
            exit_speed = _speed_entering(trajectory, end)
            if end - start < _MIN_PIECE_M:  # a sliver another plug-in left: too short to change speed in
                trajectory.add_maneuver(SteadySpeed(start, end, start_speed_mps=max(entry, 0.0),
                                                    max_accel_mps2=limits.max_accel_mps2, planner=self.name))
                continue
            if route is None:
                spans = [SpeedLimitSpan(start, end, max(entry, exit_speed or 0.0))]
            else:
                # Look far enough past the span to stop from the cap before any lower limit.
                reach = limits.speed_cap_mps**2 / (2.0 * limits.max_decel_mps2)
                look_end = min(end + reach, max(route.length_m, end))
                spans = [SpeedLimitSpan(span.start_dist_m, span.end_dist_m, max(span.speed_limit_mps - margin, 0.0))
                         for span in route.speed_limit_spans(start, look_end, now)]
                if command is None and self._release_accel_mps2 is not None and start <= trajectory.start_dist_m:
                    if entry >= _limit_at(spans, start, limits.speed_cap_mps) - _BACK_TOLERANCE_MPS:
                        self._release_accel_mps2 = None  # back at the route's limit: the vehicle's accel again
                        accel = limits.max_accel_mps2
            if command is not None:
                spans.append(SpeedLimitSpan(trajectory.start_dist_m, max(end, trajectory.end_dist_m) + 1.0,
                                            command.speed_mps))
            pieces = plan_speed_profile(start, end, entry, spans, accel, decel, limits.speed_cap_mps, exit_speed,
                                        entry_decel)
            for maneuver in profile_maneuvers(pieces, limits.max_accel_mps2, limits.max_decel_mps2, self.name):
                trajectory.add_maneuver(maneuver)
        return None


def _rate(commanded_mps2: float, vehicle_mps2: float) -> float:
    """A commanded rate within the vehicle's (0: the vehicle's)."""
    return min(commanded_mps2, vehicle_mps2) if commanded_mps2 > 0.0 else vehicle_mps2


def _limit_at(spans: Sequence[SpeedLimitSpan], downtrack_m: float, cap_mps: float) -> float:
    """The lowest limit of ``spans`` in force at ``downtrack_m`` (``cap_mps`` when none is)."""
    return min((s.speed_limit_mps for s in spans if s.start_dist_m <= downtrack_m < s.end_dist_m and
                s.speed_limit_mps < cap_mps), default=cap_mps)


def _speed_entering(trajectory: Trajectory, downtrack_m: float) -> float | None:
    """Start speed of whatever is planned from ``downtrack_m`` on, None if nothing is."""
    complex_maneuver = trajectory.complex_maneuver
    if complex_maneuver is not None and abs(complex_maneuver.start_dist_m - downtrack_m) < 0.01:
        return complex_maneuver.start_speed_mps
    nxt = trajectory.longitudinal_at(downtrack_m + 1e-6)
    if nxt is not None and abs(nxt.start_dist_m - downtrack_m) < 0.01:
        return nxt.start_speed_mps
    return None
