"""The route as plug-ins see it: :class:`RouteView`, its span types and a test route.

Route properties are piecewise constant along the route, so a route answers span
queries (``speed_limit_spans``, ``lane_spans``) besides point look-ups; plug-ins plan
with the spans instead of sampling.  :class:`PiecewiseRoute` is a small self-contained
implementation for plug-in tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from carma.guidance.errors import PluginError

__all__ = ["SpeedLimitSpan", "LaneSpan", "RouteView", "PiecewiseRoute", "split_at", "merge_equal"]


@dataclass(frozen=True, slots=True)
class SpeedLimitSpan:
    """A stretch ``[start_dist_m, end_dist_m)`` of route with one speed limit [m/s]."""

    start_dist_m: float
    end_dist_m: float
    speed_limit_mps: float


@dataclass(frozen=True, slots=True)
class LaneSpan:
    """A stretch ``[start_dist_m, end_dist_m)`` of route with one lane layout.

    ``required_lane`` is the lane the route requires there (0 = rightmost), None if any.
    """

    start_dist_m: float
    end_dist_m: float
    lane_count: int
    required_lane: int | None


@runtime_checkable
class RouteView(Protocol):
    """The active route as plug-ins see it.

    Route properties are piecewise constant along the route (they change at waypoints
    and at override boundaries), so besides point look-ups a route answers *span*
    queries: the pieces of ``[start_m, end_m]`` over which a property is constant.
    Plan with the spans, not by sampling: they are exact and cost one entry per change.
    Guidance hands plug-ins :class:`carma.guidance.route_view.RouteAdapter` over the
    route package's ``Route``; tests can use :class:`PiecewiseRoute`.
    """

    @property
    def length_m(self) -> float:
        """Total route length [m]."""
        ...

    def speed_limit_at(self, downtrack_m: float, now: float) -> float:
        """Upper speed limit at ``downtrack_m`` at time ``now`` (overrides included) [m/s]."""
        ...

    def lane_count_at(self, downtrack_m: float) -> int:
        """Number of lanes at ``downtrack_m``."""
        ...

    def required_lane_at(self, downtrack_m: float) -> int | None:
        """Lane the route requires at ``downtrack_m`` (0 = rightmost), None if any lane."""
        ...

    def speed_limit_spans(self, start_m: float, end_m: float, now: float) -> Sequence[SpeedLimitSpan]:
        """Where the speed limit changes between ``start_m`` and ``end_m`` at time ``now``.

        Contiguous spans in downtrack order covering exactly ``[start_m, end_m]``,
        adjacent equal limits merged; the limit of each is ``speed_limit_at`` anywhere
        inside it.
        """
        ...

    def lane_spans(self, start_m: float, end_m: float) -> Sequence[LaneSpan]:
        """Where the lane count or required lane changes between ``start_m`` and ``end_m``.

        Contiguous spans in downtrack order covering exactly ``[start_m, end_m]``,
        adjacent equal layouts merged.
        """
        ...

    def lane_center_crosstrack_m(self, downtrack_m: float, lane: int) -> float:
        """Crosstrack of the centre of ``lane`` at ``downtrack_m`` [m, positive left]."""
        ...

    def lane_end_m(self, downtrack_m: float, lane: int) -> float | None:
        """Downtrack where ``lane`` (numbered as at ``downtrack_m``) ends -- an acceleration
        lane, a lane drop -- or None when it runs to the end of the route."""
        ...

    def locate_geodetic(self, latitude_deg: float, longitude_deg: float) -> tuple[float, float] | None:
        """``(downtrack_m, crosstrack_m)`` of a WGS-84 point (e.g. a MAP's stop line), None
        when it cannot be placed on the route."""
        ...

    def locate_ecef(self, x_m: float, y_m: float, z_m: float) -> tuple[float, float] | None:
        """``(downtrack_m, crosstrack_m)`` of an ECEF point [m] (a mobility message's
        location, e.g. an RSU's), None when it cannot be placed on the route."""
        ...

    def is_algorithm_disabled_at(self, downtrack_m: float, algorithm: str) -> bool:
        """True when the route disables guidance ``algorithm`` (e.g. ``"PLATOONING"``,
        case-insensitive) on the segment at ``downtrack_m``."""
        ...


class PiecewiseRoute:
    """A straight, self-contained :class:`RouteView` built from property steps (for tests).

    ``speed_limits`` are ``(start_m, limit_mps)`` steps and ``lanes`` ``(start_m,
    lane_count, required_lane)`` steps, each in force from its start to the next one
    (the first also before it).  As in route files, lane ``k``'s centre is at crosstrack
    ``(k - (lane_count - 1) / 2) * lane_width_m`` (the route line on the roadbed centre)
    or, with ``reference_lane``, at ``(k - reference_lane) * lane_width_m`` (the route
    line on that lane's centre).  ``limit_overrides`` holds ``(start_m, end_m,
    limit_mps)`` caps (like variable speed limits), applied whatever ``now``.
    """

    def __init__(self, length_m: float = 5000.0,
                 speed_limits: Sequence[tuple[float, float]] = ((0.0, 25.0),),
                 lanes: Sequence[tuple[float, int, int | None]] = ((0.0, 2, None),),
                 lane_width_m: float = 3.7, reference_lane: int | None = None,
                 lane_ends: dict[int, float] | None = None,
                 disabled: Sequence[tuple[float, float, str]] = ()) -> None:
        if not (math.isfinite(length_m) and length_m > 0.0):
            raise PluginError(f"PiecewiseRoute: length_m must be > 0, got {length_m!r}")
        if not speed_limits or not lanes:
            raise PluginError("PiecewiseRoute: need at least one speed limit step and one lane step")
        if not (math.isfinite(lane_width_m) and lane_width_m > 0.0):
            raise PluginError(f"PiecewiseRoute: lane_width_m must be > 0, got {lane_width_m!r}")
        self._length_m = float(length_m)
        self.lane_width_m = float(lane_width_m)
        if reference_lane is not None and (not isinstance(reference_lane, int) or reference_lane < 0):
            raise PluginError(f"PiecewiseRoute: reference_lane must be an int >= 0, got {reference_lane!r}")
        self.reference_lane = reference_lane
        self._limits = _steps("speed_limits", [(float(s), (float(v),)) for s, v in speed_limits])
        for _, (limit,) in self._limits:
            if not (math.isfinite(limit) and limit >= 0.0):
                raise PluginError(f"PiecewiseRoute: speed limits must be finite and >= 0, got {limit!r}")
        self._lanes = _steps("lanes", [(float(s), (int(n), None if r is None else int(r))) for s, n, r in lanes])
        for start, (count, required) in self._lanes:
            if count < 1 or (required is not None and not 0 <= required < count):
                raise PluginError(f"PiecewiseRoute: bad lane step at {start} m: {count} lanes, required {required}")
        self.limit_overrides: list[tuple[float, float, float]] = []  # (start_m, end_m, limit_mps)
        self.lane_ends: dict[int, float] = {int(k): float(v) for k, v in (lane_ends or {}).items()}
        #: ``(start_m, end_m, ALGORITHM)``: where the route disables a guidance algorithm.
        self.disabled: list[tuple[float, float, str]] = [(float(a), float(b), str(n).upper()) for a, b, n in disabled]

    @property
    def length_m(self) -> float:
        return self._length_m

    def speed_limit_at(self, downtrack_m: float, now: float | None = None) -> float:
        limit = _step_value(self._limits, downtrack_m)[0]
        for start, end, cap in self.limit_overrides:
            if start <= downtrack_m < end:
                limit = min(limit, cap)
        return limit

    def lane_count_at(self, downtrack_m: float) -> int:
        return _step_value(self._lanes, downtrack_m)[0]

    def required_lane_at(self, downtrack_m: float) -> int | None:
        return _step_value(self._lanes, downtrack_m)[1]

    def speed_limit_spans(self, start_m: float, end_m: float, now: float | None = None) -> list[SpeedLimitSpan]:
        edges = [s for s, _ in self._limits] + [e for o in self.limit_overrides for e in o[:2]]
        return [SpeedLimitSpan(a, b, self.speed_limit_at(0.5 * (a + b), now))
                for a, b in merge_equal(split_at(start_m, end_m, edges),
                                          lambda a, b: self.speed_limit_at(0.5 * (a + b), now))]

    def lane_spans(self, start_m: float, end_m: float) -> list[LaneSpan]:
        def layout(a: float, b: float) -> tuple[int, int | None]:
            return _step_value(self._lanes, 0.5 * (a + b))

        return [LaneSpan(a, b, *layout(a, b))
                for a, b in merge_equal(split_at(start_m, end_m, [s for s, _ in self._lanes]), layout)]

    def is_algorithm_disabled_at(self, downtrack_m: float, algorithm: str) -> bool:
        name = algorithm.upper()
        return any(a <= downtrack_m < b and n == name for a, b, n in self.disabled)

    def lane_end_m(self, downtrack_m: float, lane: int) -> float | None:
        end = self.lane_ends.get(lane)
        return end if end is not None and end >= downtrack_m else None

    def lane_center_crosstrack_m(self, downtrack_m: float, lane: int) -> float:
        count = self.lane_count_at(downtrack_m)
        if not 0 <= lane < count:
            raise PluginError(f"PiecewiseRoute: lanes at {downtrack_m:.1f} m are 0..{count - 1}, not {lane}")
        if self.reference_lane is not None:
            return (lane - self.reference_lane) * self.lane_width_m
        return (lane - (count - 1) / 2.0) * self.lane_width_m


def _steps(what: str, steps: list[tuple[float, tuple[Any, ...]]]) -> list[tuple[float, tuple[Any, ...]]]:
    starts = [s for s, _ in steps]
    if any(not math.isfinite(s) for s in starts) or starts != sorted(starts) or len(set(starts)) != len(starts):
        raise PluginError(f"PiecewiseRoute: {what} starts must be finite and strictly increasing, got {starts}")
    return steps


def _step_value(steps: list[tuple[float, tuple[Any, ...]]], downtrack_m: float) -> tuple[Any, ...]:
    value = steps[0][1]
    for start, v in steps:
        if downtrack_m >= start:
            value = v
        else:
            break
    return value


def split_at(start_m: float, end_m: float, edges: Sequence[float]) -> list[tuple[float, float]]:
    """``[start_m, end_m]`` cut at every edge strictly inside it, as ``(a, b)`` pieces in order."""
    if not (math.isfinite(start_m) and math.isfinite(end_m)) or end_m < start_m:
        raise PluginError(f"route spans: need finite start <= end, got [{start_m}, {end_m}]")
    cuts = sorted({start_m, end_m, *(e for e in edges if start_m < e < end_m)})
    if len(cuts) == 1:
        return [(start_m, end_m)]
    return list(zip(cuts, cuts[1:]))


def merge_equal(pieces: list[tuple[float, float]], value: Callable[[float, float], Any]) -> list[tuple[float, float]]:
    """Join adjacent ``pieces`` on which ``value(a, b)`` is equal."""
    merged: list[tuple[float, float]] = []
    last_value: Any = None
    for a, b in pieces:
        v = value(a, b)
        if merged and v == last_value:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
            last_value = v
    return merged
