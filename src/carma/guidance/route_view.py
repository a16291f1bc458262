"""The plug-ins' view of the active route.

:class:`RouteAdapter` implements :class:`carma.guidance.plugins.RouteView` over an
:class:`~carma.environment.route.active.ActiveRoute` (the route node's active route: the
shared, frozen ``Route`` and the overrides in force at one revision, as the
``active_route`` topic carries it): the point look-ups delegate to it, the span queries walk
its segments and the boundaries of the overrides in force, and it converts between route
space and ECEF for the mobility router.  Guidance builds a new adapter for every revision,
so an override the route node accepted shows in the next plan.
"""

from __future__ import annotations

import bisect
import math
from typing import Any

import numpy as np

from carma.environment.geometry import ecef_to_geodetic, ecef_to_geodetic_batch, geodetic_to_ecef
from carma.environment.route import Route, RouteError
from carma.environment.route.active import ActiveRoute
from carma.guidance.errors import GuidanceConfigError, GuidanceError
from carma.guidance.plugins.route import LaneSpan, RouteView, SpeedLimitSpan, merge_equal, split_at

__all__ = ["RouteAdapter", "as_route_view", "RouteConversionError"]

_VIEW_METHODS = ("speed_limit_at", "lane_count_at", "required_lane_at", "speed_limit_spans", "lane_spans",
                 "lane_center_crosstrack_m")


class RouteConversionError(GuidanceError):
    """A position could not be converted between route space and ECEF."""


class RouteAdapter:
    """A :class:`RouteView` (plus ECEF conversions) over an :class:`ActiveRoute` (a bare
    ``Route`` is taken as active with no overrides)."""

    def __init__(self, route: ActiveRoute | Route) -> None:
        if isinstance(route, Route):
            route = ActiveRoute(route)
        if not isinstance(route, ActiveRoute):
            raise GuidanceConfigError(
                f"RouteAdapter needs an ActiveRoute or a carma.environment.route.Route, got {type(route).__name__}")
        self.active = route
        self.route = route.route
        self.name = route.name
        self._starts = [seg.start_downtrack_m for seg in route.segments]
        self._altitudes_m = np.array([w.altitude_m for w in self.route.waypoints], dtype=float)

    def __repr__(self) -> str:
        return f"RouteAdapter({self.active!r})"

    # -- point look-ups --------------------------------------------------------------
    @property
    def length_m(self) -> float:
        """Total route length [m]."""
        return self.route.length_m

    def speed_limit_at(self, downtrack_m: float, now: float | None = None) -> float:
        """Speed limit at ``downtrack_m`` with the overrides in force at ``now`` [m/s]."""
        return self.active.speed_limit_at(downtrack_m, now)

    def lane_count_at(self, downtrack_m: float) -> int:
        """Number of lanes at ``downtrack_m``."""
        return self.route.lane_count_at(downtrack_m)

    def required_lane_at(self, downtrack_m: float) -> int | None:
        """Lane the route requires at ``downtrack_m``, None if any."""
        return self.route.required_lane_at(downtrack_m)

    def lane_center_crosstrack_m(self, downtrack_m: float, lane: int) -> float:
        """Crosstrack of the centre of ``lane`` at ``downtrack_m`` [m]; RouteError for a lane not there."""
        return self.route.lane_center_crosstrack_at(downtrack_m, lane)

    def lane_end_m(self, downtrack_m: float, lane: int) -> float | None:
        """Downtrack where ``lane`` (numbered as at ``downtrack_m``) ends; None if it does not."""
        return self.route.lane_end_m(downtrack_m, lane)

    # -- span queries ----------------------------------------------------------------
    def is_algorithm_disabled_at(self, downtrack_m: float, algorithm: str) -> bool:
        """True when the route file disables ``algorithm`` on the segment at ``downtrack_m``."""
        return self.active.is_algorithm_disabled_at(downtrack_m, algorithm)

    def _segment_edges(self, start_m: float, end_m: float) -> list[float]:
        lo = bisect.bisect_right(self._starts, start_m)
        hi = bisect.bisect_left(self._starts, end_m)
        return self._starts[lo:hi]

    def speed_limit_spans(self, start_m: float, end_m: float, now: float | None = None) -> list[SpeedLimitSpan]:
        """Where the limit changes in ``[start_m, end_m]``: segment limits lowered by overrides at ``now``."""
        edges = self._segment_edges(start_m, end_m)
        edges.extend(self.active.speed_change_points_m(start_m, end_m, now))

        def limit(a: float, b: float) -> float:
            return self.active.speed_limit_at(0.5 * (a + b), now)

        return [SpeedLimitSpan(a, b, limit(a, b)) for a, b in merge_equal(split_at(start_m, end_m, edges), limit)]

    def lane_spans(self, start_m: float, end_m: float) -> list[LaneSpan]:
        """Where the lane count or required lane changes in ``[start_m, end_m]``."""

        def layout(a: float, b: float) -> tuple[int, int | None]:
            seg = self.route.segment_at(0.5 * (a + b))
            return seg.lane_count, seg.required_lane

        return [LaneSpan(a, b, *layout(a, b))
                for a, b in merge_equal(split_at(start_m, end_m, self._segment_edges(start_m, end_m)), layout)]

    def locate_geodetic(self, latitude_deg: float, longitude_deg: float) -> tuple[float, float] | None:
        """``(downtrack_m, crosstrack_m)`` of a WGS-84 point, None when it cannot be located."""
        try:
            pos = self.route.locate(float(latitude_deg), float(longitude_deg))
        except (RouteError, ValueError):
            return None
        return pos.downtrack_m, pos.crosstrack_m

    def locate_ecef(self, x_m: float, y_m: float, z_m: float) -> tuple[float, float] | None:
        """``(downtrack_m, crosstrack_m)`` of an ECEF point [m] (a mobility message's
        location), None when it cannot be located."""
        try:
            return self.to_route_space((float(x_m), float(y_m), float(z_m)))
        except RouteConversionError:
            return None

    # -- conversions for the mobility router -------------------------------------------
    def to_route_space(self, ecef_xyz: tuple[float, float, float]) -> tuple[float, float]:
        """``(downtrack_m, crosstrack_m)`` of an ECEF position [m]."""
        try:
            lat, lon, _alt = ecef_to_geodetic(*ecef_xyz)
            pos = self.route.locate(float(lat), float(lon))
        except (RouteError, ValueError) as exc:
            raise RouteConversionError(f"route {self.name!r}: cannot locate ECEF {ecef_xyz}: {exc}") from exc
        return pos.downtrack_m, pos.crosstrack_m

    def to_route_space_many(self, ecef_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(downtrack_m, crosstrack_m)`` arrays of ECEF positions (an (N, 3) array, m) in one
        vectorised pass; element by element the same bits as :meth:`to_route_space`."""
        try:
            pos = self.route.locate_ecef_many(ecef_m)
        except (RouteError, ValueError) as exc:
            raise RouteConversionError(f"route {self.name!r}: cannot locate an ECEF path: {exc}") from exc
        return pos.downtrack_m, pos.crosstrack_m

    def to_ecef(self, downtrack_m: float, crosstrack_m: float) -> tuple[float, float, float]:
        """ECEF position [m] of a route-space position (altitude interpolated along the segment)."""
        if not (math.isfinite(downtrack_m) and math.isfinite(crosstrack_m)):
            raise RouteConversionError(f"route {self.name!r}: non-finite route position ({downtrack_m}, {crosstrack_m})")
        seg = self.route.segment_at(downtrack_m)
        frac = min(max((downtrack_m - seg.start_downtrack_m) / seg.length_m, 0.0), 1.0) if seg.length_m > 0 else 0.0
        alt = seg.start.altitude_m + frac * (seg.end.altitude_m - seg.start.altitude_m)
        lat, lon = self.route.point_at(downtrack_m, crosstrack_m)
        x, y, z = geodetic_to_ecef(lat, lon, alt)
        return float(x), float(y), float(z)

    def to_ecef_many(self, downtrack_m: np.ndarray, crosstrack_m: np.ndarray) -> np.ndarray:
        """ECEF positions [m] (an (N, 3) array) of route-space positions, in one vectorised
        pass; row by row the same bits as :meth:`to_ecef`."""
        down = np.asarray(downtrack_m, dtype=float).reshape(-1)
        cross = np.asarray(crosstrack_m, dtype=float).reshape(-1)
        if down.shape != cross.shape:
            raise RouteConversionError(f"route {self.name!r}: {down.size} downtracks but {cross.size} crosstracks")
        if not (np.all(np.isfinite(down)) and np.all(np.isfinite(cross))):
            bad = int(np.flatnonzero(~(np.isfinite(down) & np.isfinite(cross)))[0])
            raise RouteConversionError(
                f"route {self.name!r}: non-finite route position ({down[bad]}, {cross[bad]}) (point {bad})")
        poly = self.route.polyline
        seg = np.searchsorted(poly.cumulative_m, down, side="right") - 1
        seg = np.minimum(np.maximum(seg, 0), poly.segment_count - 1)
        start_m = poly.cumulative_m[seg]
        length_m = poly.segment_lengths_m[seg]
        frac = np.minimum(np.maximum((down - start_m) / length_m, 0.0), 1.0)
        alts = self._altitudes_m
        alt = alts[seg] + frac * (alts[seg + 1] - alts[seg])
        east, north = poly.points_at(down, cross)
        frame = self.route.frame
        lat, lon, _ = ecef_to_geodetic_batch(*frame.enu_to_ecef(east, north, np.zeros_like(east)))
        x, y, z = geodetic_to_ecef(lat, lon, alt)
        return np.column_stack([x, y, z])


def as_route_view(route: Any) -> RouteView:
    """The :class:`RouteView` guidance hands plug-ins for ``route``.

    A route-package ``Route`` or an ``ActiveRoute`` is wrapped in a :class:`RouteAdapter`; an object that
    already implements every RouteView method (a test route) is used as is; anything
    else is refused with :class:`GuidanceConfigError`.
    """
    if isinstance(route, (Route, ActiveRoute)):
        return RouteAdapter(route)
    missing = [name for name in _VIEW_METHODS if not callable(getattr(route, name, None))]
    if missing or not hasattr(route, "length_m"):
        raise GuidanceConfigError(
            f"route object {type(route).__name__} is not a RouteView: missing {', '.join(missing) or 'length_m'}")
    return route
