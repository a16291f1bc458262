"""A loaded, validated route: waypoints joined by straight segments, in route space.

Route space
-----------
*Downtrack* is the distance along the segments from the first waypoint: the lengths of
the earlier segments plus the perpendicular projection of the position onto the current
segment.  *Crosstrack* is the signed perpendicular offset from that segment, positive to
the left of travel.  Both come from :class:`carma.environment.geometry.Polyline` in the
route's own ENU frame (:attr:`Route.frame`, anchored at the first waypoint), so lateral
wander does not change downtrack.  Before the first waypoint and past the last the end
segments are extended (negative downtrack; downtrack above ``length_m``).

Segment properties
------------------
Segment ``i`` joins waypoints ``i`` and ``i + 1`` and takes its properties (lanes, speed
limits, required lane, crosstrack bounds, road type, disabled algorithms, closed lanes,
features) from waypoint ``i``, its *uptrack* waypoint: a waypoint's properties hold from
it to the next one.  The last waypoint's properties describe only the road past the end.

Lanes
-----
Lanes are counted from the right: lane 0 is the rightmost, ``lane_count - 1`` the
leftmost, each ``lane_width_m`` wide.  The waypoints lie on the centre line of the
*roadbed* (the middle of all ``lane_count`` lanes), as the seed's route definition says,
unless a waypoint names a ``reference_lane``: then they lie on the centre of that lane.
So lane ``k``'s centre is at crosstrack

* ``(k - (lane_count - 1) / 2) * lane_width_m`` (roadbed centre line), or
* ``(k - reference_lane) * lane_width_m`` (reference-lane centre line),

and a position is in lane ``floor((crosstrack - right_edge) / lane_width_m)``, where
``right_edge`` is the crosstrack of lane 0's right edge; outside the roadbed the lane
index is -1.

A segment whose route line crosses lanes (an on-ramp route going from the acceleration
lane to the mainline) says so with ``reference_lane_end``: the segment starts on the
centre of ``reference_lane`` and ends on the centre of ``reference_lane_end`` (in this
segment's lane numbering), the reference moving linearly between.  Lane centres, lane
indices and the crosstrack bounds (given relative to the route line at the segment's
start) move with it, so they stay lane-relative all along the segment.

``ending_lanes`` lists the lanes of a segment that end at its end (a lane drop, an
acceleration lane): they do not continue into the next segment.  Lanes are matched
from one segment to the next through the reference lanes (the route line stays on one
physical lane across a waypoint), else by index.  :meth:`Route.lane_end_m` gives where
a lane ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from carma.environment.geometry import (
    GeoPoint,
    GeometryError,
    LocalFrame,
    Polyline,
    ecef_to_geodetic_batch,
    enu_yaw_rad_to_heading_deg,
)
from carma.environment.route.errors import RouteError
from carma.environment.route.overrides import OverrideSet, OverrideType, RouteOverride

__all__ = ["Waypoint", "RouteSegment", "RoutePosition", "RoutePositions", "SpeedLimitRange", "Route", "ROAD_TYPES"]

ROAD_TYPES = ("freeway", "highway", "arterial", "local", "ramp", "intersection", "parking")
"""Road types a route file may name (case-insensitive, stored lower case)."""


@dataclass(frozen=True, slots=True)
class Waypoint:
    """One waypoint of a route file, with its properties in SI units."""

    index: int
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    speed_limit_mps: float
    lane_count: int
    lane_width_m: float
    min_crosstrack_m: float
    max_crosstrack_m: float
    road_type: str
    minimum_speed_mps: float = 0.0
    required_lane: int | None = None
    reference_lane: int | None = None
    reference_lane_end: int | None = None
    ending_lanes: frozenset[int] = field(default_factory=frozenset)
    disabled_algorithms: frozenset[str] = field(default_factory=frozenset)
    closed_lanes: frozenset[int] = field(default_factory=frozenset)
    features: tuple[str, ...] = ()
    nearest_mile_marker: float | None = None
    label: str = ""

    @property
    def geo(self) -> GeoPoint:
        return GeoPoint(self.latitude_deg, self.longitude_deg, self.altitude_m)


@dataclass(frozen=True, slots=True)
class RouteSegment:
    """Segment ``index`` from waypoint ``start`` to waypoint ``end``; properties from ``start``."""

    index: int
    start: Waypoint
    end: Waypoint
    start_downtrack_m: float
    length_m: float
    yaw_rad: float          # ENU, counter-clockwise from east
    # What lane_index / in_bounds need, read once from the uptrack waypoint (they run for
    # every position located on the route): lane count and width, lane 0's right edge,
    # the crosstrack bounds, and the lanes the route line moves left over the segment
    # (None when it does not).
    _lanes: tuple[int, float, float, float, float, int | None] = field(
        init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        ref, end = self.reference_lane, self.reference_lane_end
        moves = None if ref is None or end is None or end == ref or self.length_m <= 0.0 else end - ref
        object.__setattr__(self, "_lanes", (self.lane_count, self.lane_width_m, self.right_edge_crosstrack_m,
                                            self.min_crosstrack_m, self.max_crosstrack_m, moves))

    @property
    def end_downtrack_m(self) -> float:
        return self.start_downtrack_m + self.length_m

    @property
    def heading_deg(self) -> float:
        """Compass heading (clockwise from north) of the segment."""
        return enu_yaw_rad_to_heading_deg(self.yaw_rad)

    # properties of the uptrack waypoint
    @property
    def lane_count(self) -> int:
        return self.start.lane_count

    @property
    def lane_width_m(self) -> float:
        return self.start.lane_width_m

    @property
    def required_lane(self) -> int | None:
        return self.start.required_lane

    @property
    def reference_lane(self) -> int | None:
        return self.start.reference_lane

    @property
    def speed_limit_mps(self) -> float:
        return self.start.speed_limit_mps

    @property
    def minimum_speed_mps(self) -> float:
        return self.start.minimum_speed_mps

    @property
    def min_crosstrack_m(self) -> float:
        return self.start.min_crosstrack_m

    @property
    def max_crosstrack_m(self) -> float:
        return self.start.max_crosstrack_m

    @property
    def road_type(self) -> str:
        return self.start.road_type

    @property
    def disabled_algorithms(self) -> frozenset[str]:
        return self.start.disabled_algorithms

    @property
    def closed_lanes(self) -> frozenset[int]:
        return self.start.closed_lanes

    @property
    def features(self) -> tuple[str, ...]:
        return self.start.features

    @property
    def ending_lanes(self) -> frozenset[int]:
        """Lanes of this segment that end at its end."""
        return self.start.ending_lanes

    # lanes
    @property
    def reference_lane_end(self) -> int | None:
        """Lane whose centre the segment's end lies on (``reference_lane`` unless it crosses lanes)."""
        if self.start.reference_lane_end is not None:
            return self.start.reference_lane_end
        return self.reference_lane

    def reference_shift_lanes(self, segment_downtrack_m: float = 0.0) -> float:
        """How many lanes the route line has moved left of ``reference_lane`` at
        ``segment_downtrack_m`` along the segment (0 unless it crosses lanes)."""
        ref, end = self.reference_lane, self.reference_lane_end
        if ref is None or end is None or end == ref or self.length_m <= 0.0:
            return 0.0
        frac = min(max(segment_downtrack_m / self.length_m, 0.0), 1.0)
        return (end - ref) * frac

    def _shift_m(self, segment_downtrack_m: float) -> float:
        """``reference_shift_lanes(segment_downtrack_m) * lane_width_m`` (the same expression,
        from the constants kept in ``_lanes``): how far left the route line has moved."""
        w, moves = self._lanes[1], self._lanes[5]
        if moves is None:
            return 0.0 * w
        return moves * min(max(segment_downtrack_m / self.length_m, 0.0), 1.0) * w

    def right_edge_at(self, segment_downtrack_m: float = 0.0) -> float:
        """Crosstrack of the right edge of lane 0 at ``segment_downtrack_m`` along the segment."""
        return self._lanes[2] - self._shift_m(segment_downtrack_m)

    @property
    def right_edge_crosstrack_m(self) -> float:
        """Crosstrack of the right edge of lane 0 at the segment's start (see the module docstring)."""
        w = self.lane_width_m
        if self.reference_lane is None:
            return -self.lane_count * w / 2.0
        return -(self.reference_lane + 0.5) * w

    @property
    def left_edge_crosstrack_m(self) -> float:
        return self.right_edge_crosstrack_m + self.lane_count * self.lane_width_m

    def lane_index(self, crosstrack_m: float, segment_downtrack_m: float = 0.0) -> int:
        """Lane containing ``crosstrack_m`` (0 = rightmost), -1 outside the roadbed."""
        count, w, right_edge = self._lanes[:3]
        k = math.floor((crosstrack_m - (right_edge - self._shift_m(segment_downtrack_m))) / w)
        return k if 0 <= k < count else -1

    def lane_center_crosstrack_m(self, lane: int, segment_downtrack_m: float = 0.0) -> float:
        """Crosstrack of the centre of ``lane`` at ``segment_downtrack_m`` along the segment."""
        count, w, right_edge = self._lanes[:3]
        if not 0 <= lane < count:
            raise RouteError(f"segment {self.index} has lanes 0..{count - 1}, not {lane}")
        return (right_edge - self._shift_m(segment_downtrack_m)) + (lane + 0.5) * w

    def bounds_at(self, segment_downtrack_m: float = 0.0) -> tuple[float, float]:
        """``(min, max)`` crosstrack bounds at ``segment_downtrack_m`` along the segment."""
        shift = self.reference_shift_lanes(segment_downtrack_m) * self.lane_width_m
        return self.min_crosstrack_m - shift, self.max_crosstrack_m - shift

    def in_bounds(self, crosstrack_m: float, segment_downtrack_m: float = 0.0) -> bool:
        """True when ``crosstrack_m`` is inside this segment's [min, max] crosstrack there."""
        shift = self._shift_m(segment_downtrack_m)
        return self._lanes[3] - shift <= crosstrack_m <= self._lanes[4] - shift

    def next_lane(self, lane: int, following: "RouteSegment") -> int | None:
        """The lane of ``following`` (the next segment) that ``lane`` of this segment continues
        as; None when it ends here or has no counterpart there."""
        if lane in self.ending_lanes or not 0 <= lane < self.lane_count:
            return None
        end_ref, next_ref = self.reference_lane_end, following.reference_lane
        if end_ref is not None and next_ref is not None:
            mapped = lane + (next_ref - end_ref)
        else:
            mapped = lane - sum(1 for k in self.ending_lanes if k < lane)
        return mapped if 0 <= mapped < following.lane_count else None


@dataclass(frozen=True, slots=True)
class RoutePosition:
    """Where a position lies in route space."""

    downtrack_m: float
    crosstrack_m: float        # positive left of travel
    segment_index: int
    segment_downtrack_m: float  # along the current segment (unclamped on the end segments)
    lane_index: int            # 0 = rightmost, -1 outside the roadbed
    in_bounds: bool            # crosstrack within the segment's [min, max] crosstrack
    east_m: float              # in the route frame
    north_m: float


@dataclass(frozen=True, slots=True)
class RoutePositions:
    """Many points in route space (:meth:`Route.locate_enu_many`): parallel arrays.

    ``position(i)`` gives point ``i`` as the :class:`RoutePosition` that
    :meth:`Route.locate_enu` returns for it (lane and bounds computed on demand).
    """

    route: "Route"
    downtrack_m: np.ndarray
    crosstrack_m: np.ndarray
    segment_index: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray

    def __len__(self) -> int:
        return int(self.downtrack_m.size)

    def position(self, i: int) -> RoutePosition:
        """Point ``i`` as a :class:`RoutePosition`, the same values :meth:`Route.locate_enu` gives."""
        seg = self.route.segments[int(self.segment_index[i])]
        down = float(self.downtrack_m[i])
        ct = float(self.crosstrack_m[i])
        along = down - seg.start_downtrack_m
        return RoutePosition(downtrack_m=down, crosstrack_m=ct, segment_index=seg.index, segment_downtrack_m=along,
                             lane_index=seg.lane_index(ct, along), in_bounds=seg.in_bounds(ct, along),
                             east_m=float(self.east_m[i]), north_m=float(self.north_m[i]))


@dataclass(frozen=True, slots=True)
class SpeedLimitRange:
    """A stretch of route with one (static) speed limit."""

    start_downtrack_m: float
    end_downtrack_m: float
    speed_limit_mps: float


class Route:
    """A validated route.  Build it with :func:`carma.environment.route.load_route_file`
    or directly from :class:`Waypoint` objects.

    Overrides (:meth:`add_override`) are the only mutable state, and only on a private
    route.  The route store (:mod:`carma.environment.route.store`) shares one *frozen*
    route per file between every vehicle of a process (:meth:`freeze`): it holds no
    overrides and refuses any change; infrastructure overrides then live in the route
    node's :class:`~carma.environment.route.active.OverrideBook` and reach consumers in an
    :class:`~carma.environment.route.active.ActiveRoute`.  :meth:`private_copy` gives a
    mutable route that shares the (immutable) geometry without rebuilding it.
    """

    _frozen = False

    def __init__(self, name: str, waypoints: Sequence[Waypoint], *, description: str = "",
                 source: str | Path = "") -> None:
        if not name:
            raise RouteError("a route needs a non-empty name")
        if len(waypoints) < 2:
            raise RouteError(f"route {name!r} needs at least 2 waypoints, got {len(waypoints)}")
        self.name = name
        self.description = description
        self.source = str(source)
        self.waypoints: tuple[Waypoint, ...] = tuple(waypoints)
        self.frame = LocalFrame(self.waypoints[0].geo)
        lat = np.array([w.latitude_deg for w in self.waypoints])
        lon = np.array([w.longitude_deg for w in self.waypoints])
        alt = np.array([w.altitude_m for w in self.waypoints])
        east, north, _up = self.frame.to_enu(lat, lon, alt)
        try:
            self.polyline = Polyline(np.column_stack([east, north]))
        except GeometryError as exc:
            raise RouteError(f"route {name!r}: {exc}") from exc
        cumulative = self.polyline.cumulative_m
        self.segments: tuple[RouteSegment, ...] = tuple(
            RouteSegment(
                index=i,
                start=self.waypoints[i],
                end=self.waypoints[i + 1],
                start_downtrack_m=float(cumulative[i]),
                length_m=float(self.polyline.segment_lengths_m[i]),
                yaw_rad=self.polyline.segment_yaw(i),
            )
            for i in range(self.polyline.segment_count)
        )
        self.overrides = OverrideSet()

    def __setattr__(self, name: str, value: object) -> None:
        if self._frozen:
            raise RouteError(f"route {self.name!r} is shared by the route store and read-only "
                             f"(cannot set {name}); use private_copy() for a mutable one")
        object.__setattr__(self, name, value)

    def freeze(self) -> "Route":
        """Make this route read-only (no attribute changes, no overrides) and return it.

        Waypoints, segments and the frame are immutable values and the polyline's arrays
        are read-only, so a frozen route is safe to share between vehicles and threads."""
        if not self._frozen:
            if len(self.overrides):
                raise RouteError(f"route {self.name!r} holds overrides; a shared route cannot")
            self.overrides = OverrideSet(frozen=True)
            object.__setattr__(self, "_frozen", True)
        return self

    @property
    def frozen(self) -> bool:
        """True for a route shared by the route store (see :meth:`freeze`)."""
        return self._frozen

    def private_copy(self) -> "Route":
        """A mutable route with the same geometry (shared, not rebuilt) and no overrides."""
        copy = object.__new__(Route)
        state = dict(self.__dict__)
        state["overrides"] = OverrideSet()
        state.pop("_frozen", None)
        object.__setattr__(copy, "__dict__", state)
        return copy

    def __repr__(self) -> str:
        return f"Route({self.name!r}, {len(self.waypoints)} waypoints, {self.length_m:.1f} m)"

    # -- geometry ------------------------------------------------------------------
    @property
    def length_m(self) -> float:
        return self.polyline.length_m

    @property
    def waypoint_downtracks_m(self) -> np.ndarray:
        return self.polyline.cumulative_m

    def locate(self, lat_deg: float, lon_deg: float, *, hint_segment: int | None = None) -> RoutePosition:
        """Route-space position of a geodetic point (altitude does not matter).

        ``hint_segment`` (the previous fix's segment) restricts the search to nearby
        segments, which keeps a self-crossing route on the right branch.
        """
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
            raise RouteError(f"route {self.name!r}: cannot locate non-finite ({lat_deg}, {lon_deg})")
        east, north, _ = self.frame.to_enu(lat_deg, lon_deg, self.waypoints[0].altitude_m)
        return self.locate_enu(float(east), float(north), hint_segment=hint_segment)

    def locate_enu(self, east_m: float, north_m: float, *, hint_segment: int | None = None) -> RoutePosition:
        """Route-space position of a point given in the route frame (:attr:`frame`)."""
        try:
            proj = self.polyline.project(east_m, north_m, hint_segment=hint_segment)
        except GeometryError as exc:
            raise RouteError(f"route {self.name!r}: {exc}") from exc
        seg = self.segments[proj.segment_index]
        ct = proj.offset_m
        along = proj.distance_along_m - seg.start_downtrack_m
        return RoutePosition(
            downtrack_m=proj.distance_along_m,
            crosstrack_m=ct,
            segment_index=seg.index,
            segment_downtrack_m=along,
            lane_index=seg.lane_index(ct, along),
            in_bounds=seg.in_bounds(ct, along),
            east_m=east_m,
            north_m=north_m,
        )

    def locate_enu_many(self, east_m, north_m, *, hint_segment: int | None = None) -> RoutePositions:
        """:meth:`locate_enu` for many points of the route frame in one vectorised pass.

        Each element is bit-identical to ``locate_enu(east_m[i], north_m[i],
        hint_segment=hint_segment)``; a non-finite point raises :class:`RouteError`.
        """
        east = np.asarray(east_m, dtype=float).reshape(-1)
        north = np.asarray(north_m, dtype=float).reshape(-1)
        try:
            along, offset, segment, _fraction = self.polyline.project_many(east, north, hint_segment=hint_segment)
        except GeometryError as exc:
            raise RouteError(f"route {self.name!r}: {exc}") from exc
        return RoutePositions(self, along, offset, segment, east, north)

    def locate_ecef_many(self, ecef_m) -> RoutePositions:
        """Route-space positions of ECEF points (an (N, 3) array, m), as :meth:`locate` places
        each point's latitude and longitude (altitude does not matter): element by element
        the same bits as ``locate(*ecef_to_geodetic(x, y, z)[:2])``, in one vectorised pass."""
        xyz = np.asarray(ecef_m, dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(xyz)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(xyz), axis=1))[0])
            raise RouteError(f"route {self.name!r}: cannot locate non-finite ECEF {xyz[bad].tolist()} (point {bad})")
        lat, lon, _alt = ecef_to_geodetic_batch(xyz[:, 0], xyz[:, 1], xyz[:, 2])
        if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon))):
            raise RouteError(f"route {self.name!r}: an ECEF point has no finite latitude and longitude")
        east, north, _ = self.frame.to_enu(lat, lon, self.waypoints[0].altitude_m)
        return self.locate_enu_many(east, north)

    def point_enu_at(self, downtrack_m: float, crosstrack_m: float = 0.0) -> tuple[float, float]:
        """East, north (route frame) at a route-space position."""
        return self.polyline.point_at(downtrack_m, crosstrack_m)

    def point_at(self, downtrack_m: float, crosstrack_m: float = 0.0) -> tuple[float, float]:
        """Latitude, longitude (deg) at a route-space position."""
        e, n = self.point_enu_at(downtrack_m, crosstrack_m)
        lat, lon, _ = self.frame.to_geodetic(e, n, 0.0)
        return float(lat), float(lon)

    def yaw_at(self, downtrack_m: float) -> float:
        """ENU yaw (rad, CCW from east) of the route at ``downtrack_m``."""
        return self.polyline.yaw_at(downtrack_m)

    def heading_at(self, downtrack_m: float) -> float:
        """Compass heading (deg clockwise from north, in the route frame) at ``downtrack_m``."""
        return enu_yaw_rad_to_heading_deg(self.yaw_at(downtrack_m))

    # -- properties along the route --------------------------------------------------
    def segment_at(self, downtrack_m: float) -> RouteSegment:
        """The segment at ``downtrack_m`` (a waypoint belongs to the segment it starts;
        before the start the first, past the end the last)."""
        if not math.isfinite(downtrack_m):
            raise RouteError(f"route {self.name!r}: downtrack {downtrack_m} is not finite")
        return self.segments[self.polyline.segment_at(downtrack_m)]

    def lane_count_at(self, downtrack_m: float) -> int:
        return self.segment_at(downtrack_m).lane_count

    def required_lane_at(self, downtrack_m: float) -> int | None:
        return self.segment_at(downtrack_m).required_lane

    def lane_index_at(self, downtrack_m: float, crosstrack_m: float) -> int:
        seg = self.segment_at(downtrack_m)
        return seg.lane_index(crosstrack_m, downtrack_m - seg.start_downtrack_m)

    def lane_center_crosstrack_at(self, downtrack_m: float, lane: int) -> float:
        """Crosstrack of the centre of ``lane`` at ``downtrack_m`` (RouteError if no such lane there)."""
        seg = self.segment_at(downtrack_m)
        return seg.lane_center_crosstrack_m(lane, downtrack_m - seg.start_downtrack_m)

    def lane_end_m(self, downtrack_m: float, lane: int) -> float | None:
        """Downtrack where ``lane`` (numbered as at ``downtrack_m``) ends, following it through
        the segments ahead; None when it runs to the end of the route (or is not a lane there)."""
        seg = self.segment_at(downtrack_m)
        if not 0 <= lane < seg.lane_count:
            return None
        current: int | None = lane
        for i in range(seg.index, len(self.segments)):
            here = self.segments[i]
            if current in here.ending_lanes:
                return here.end_downtrack_m
            if i + 1 == len(self.segments):
                return None
            current = here.next_lane(current, self.segments[i + 1])
            if current is None:
                return here.end_downtrack_m
        return None

    def speed_limit_at(self, downtrack_m: float, now: float | None = None) -> float:
        """Speed limit (m/s) at ``downtrack_m``: the segment's, lowered by any variable
        speed limit or advisory speed in force at ``now`` (None: every override held)."""
        static = self.segment_at(downtrack_m).speed_limit_mps
        return min(static, self.overrides.speed_cap_mps(downtrack_m, now))

    def closed_lanes_at(self, downtrack_m: float, now: float | None = None) -> frozenset[int]:
        """Lanes closed at ``downtrack_m``: the file's closures plus override closures."""
        return self.segment_at(downtrack_m).closed_lanes | self.overrides.closed_lanes(downtrack_m, now)

    def advisories_at(self, downtrack_m: float, now: float | None = None) -> list[RouteOverride]:
        return self.overrides.covering(downtrack_m, now, (OverrideType.ADVISORY,))

    def is_algorithm_disabled_at(self, downtrack_m: float, algorithm: str) -> bool:
        """True when the segment at ``downtrack_m`` disables ``algorithm`` (e.g. PLATOONING)."""
        return algorithm.upper() in self.segment_at(downtrack_m).disabled_algorithms

    def speed_limits(self) -> list[SpeedLimitRange]:
        """The static speed limits as ranges, adjacent equal limits merged."""
        out: list[SpeedLimitRange] = []
        for seg in self.segments:
            if out and out[-1].speed_limit_mps == seg.speed_limit_mps:
                last = out[-1]
                out[-1] = SpeedLimitRange(last.start_downtrack_m, seg.end_downtrack_m, last.speed_limit_mps)
            else:
                out.append(SpeedLimitRange(seg.start_downtrack_m, seg.end_downtrack_m, seg.speed_limit_mps))
        return out

    # -- overrides -----------------------------------------------------------------
    def add_override(self, override: RouteOverride) -> None:
        """Add (or replace, by id) an infrastructure override (a private route only)."""
        if self._frozen:
            raise RouteError(f"route {self.name!r} is shared and read-only: override "
                             f"{override.override_id!r} belongs in the route node's OverrideBook")
        if override.route_name and override.route_name != self.name:
            raise RouteError(
                f"override {override.override_id!r} is for route {override.route_name!r}, not {self.name!r}"
            )
        self.overrides.add(override)

    def remove_override(self, override_id: str) -> bool:
        return self.overrides.remove(override_id)

    def expire_overrides(self, now: float) -> list[RouteOverride]:
        """Drop overrides expired at ``now``; returns those dropped."""
        return self.overrides.expire(now)
