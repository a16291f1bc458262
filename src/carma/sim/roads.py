"""Roads of the simulated world, defined in geodetic coordinates.

A :class:`Road` is a reference line (a polyline of WGS-84 points, projected once into a
local ENU frame with :class:`carma.environment.geometry.LocalFrame`) and lanes laid out to
its left.  The world works in road coordinates: ``s`` (m along the reference line) and
``d`` (m to the left of it); :meth:`Road.to_enu` and :meth:`Road.to_geodetic` turn them
into map and WGS-84 positions, so the platform's geodesy, route and sensor code sees
real latitudes and longitudes.

Lane 0 is the rightmost lane.  The reference line is the right edge of the mainline's
lowest lane; lane ``i``'s centre is at ``d = (i + 0.5) * lane_width_m`` except where a
lane is tapered in from the right (an on-ramp), when its centre is further right.

The shipped roads (straight and speed-zone freeways, an on-ramp, a lane drop, a signalized
arterial, a long freeway for platoons, the Integrated Highway Prototype's freeway, a test
track) and their route files are :mod:`carma.sim.road_catalog`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from carma.environment.geometry import GeoPoint, LocalFrame
from carma.sim.errors import RoadError

__all__ = [
    "Lane",
    "SignalGroup",
    "SignalPhase",
    "SignalPlan",
    "Road",
    "route_document",
    "route_file_text",
    "ROUTES_DIR",
    "MPH_TO_MPS",
    "SIGNAL_DARK",
    "SIGNAL_RED",
    "SIGNAL_GREEN",
    "SIGNAL_YELLOW",
]

MPH_TO_MPS = 0.44704

# Movement phase states, numbered as in J2735 MovementPhaseState (a fact, not its text).
SIGNAL_DARK = 1
SIGNAL_RED = 3  # stop-and-remain
SIGNAL_GREEN = 6  # protected-movement-allowed
SIGNAL_YELLOW = 8  # protected-clearance

ROUTES_DIR = Path(__file__).resolve().parent.parent / "data" / "routes"


@dataclass(frozen=True, slots=True)
class Lane:
    """One lane of a road.

    ``start_m``/``end_m`` bound where the lane exists along the reference line.  A lane
    that ends before the road does (an acceleration lane) is a hard end: vehicles must
    leave it.  ``ramp_offset_m`` > 0 makes the lane start that far to the right of its
    nominal centre, tapering smoothly to zero at ``taper_end_m`` (a physically separate
    ramp that joins the road).  Lane changes out of the lane are allowed only from
    ``change_from_m``; ``enter_allowed`` False forbids changing into it.
    """

    index: int
    start_m: float
    end_m: float
    speed_limit_mps: float
    ramp_offset_m: float = 0.0
    taper_end_m: float = 0.0
    change_from_m: float = 0.0
    enter_allowed: bool = True
    ramp_speed_limit_mps: float | None = None  # speed limit before taper_end_m (ramps)
    speed_zones: tuple[tuple[float, float], ...] = ()  # (from_m, limit_mps), ascending

    def speed_limit_at(self, s_m: float) -> float:
        if self.ramp_speed_limit_mps is not None and s_m < self.taper_end_m:
            return self.ramp_speed_limit_mps
        limit = self.speed_limit_mps
        for start_m, zone_limit in self.speed_zones:
            if s_m >= start_m:
                limit = zone_limit
        return limit


@dataclass(frozen=True, slots=True)
class SignalGroup:
    """A signal group (a movement) and the lanes of the road whose stop line it controls."""

    group_id: int
    lanes: tuple[int, ...]
    stop_line_m: float


@dataclass(frozen=True, slots=True)
class SignalPhase:
    """One interval of a fixed-time plan: its duration and each group's state during it."""

    duration_s: float
    states: tuple[tuple[int, int], ...]  # (group_id, state) pairs

    def state_of(self, group_id: int) -> int:
        for gid, state in self.states:
            if gid == group_id:
                return state
        return SIGNAL_RED


@dataclass(frozen=True, slots=True)
class SignalPlan:
    """A fixed-time signal plan the world advances: phases repeat every cycle from ``offset_s``."""

    intersection_id: int
    name: str
    groups: tuple[SignalGroup, ...]
    phases: tuple[SignalPhase, ...]
    offset_s: float = 0.0

    def __post_init__(self) -> None:
        if not self.phases or any(p.duration_s <= 0.0 for p in self.phases):
            raise RoadError(f"signal {self.name}: every phase needs a positive duration")

    @property
    def cycle_s(self) -> float:
        return sum(p.duration_s for p in self.phases)

    def states_at(self, t_s: float) -> list[tuple[int, int, float]]:
        """``(group_id, state, time_to_change_s)`` of every group at time ``t_s``.

        ``time_to_change_s`` is the time until the group's state next changes.
        """
        cycle = self.cycle_s
        tc = (t_s - self.offset_s) % cycle
        starts = np.cumsum([0.0] + [p.duration_s for p in self.phases])
        k = int(np.searchsorted(starts, tc, side="right") - 1)
        k = min(k, len(self.phases) - 1)
        out = []
        for g in self.groups:
            state = self.phases[k].state_of(g.group_id)
            remaining = starts[k + 1] - tc
            j = (k + 1) % len(self.phases)
            for _ in range(len(self.phases) - 1):
                if self.phases[j].state_of(g.group_id) != state:
                    break
                remaining += self.phases[j].duration_s
                j = (j + 1) % len(self.phases)
            out.append((g.group_id, state, float(remaining)))
        return out


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True)
class Road:
    """A road: a geodetic reference line with lanes to its left and optional signals."""

    name: str
    description: str
    road_type: str  # "freeway" or "arterial"
    reference: tuple[GeoPoint, ...]
    lane_width_m: float
    lanes: tuple[Lane, ...]
    signals: tuple[SignalPlan, ...] = ()
    route_lane: int = 0  # the lane of the shipped route file
    route_end_m: float | None = None  # shipped routes end here (default: the road's end)
    frame: LocalFrame = field(init=False)
    _e: np.ndarray = field(init=False, repr=False)
    _n: np.ndarray = field(init=False, repr=False)
    _u: np.ndarray = field(init=False, repr=False)
    _s: np.ndarray = field(init=False, repr=False)
    _yaw: np.ndarray = field(init=False, repr=False)
    _alt: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if len(self.reference) < 2:
            raise RoadError(f"road {self.name}: the reference line needs at least 2 points")
        if self.lane_width_m <= 0.0:
            raise RoadError(f"road {self.name}: lane_width_m must be positive")
        if [lane.index for lane in self.lanes] != list(range(len(self.lanes))):
            raise RoadError(f"road {self.name}: lanes must be numbered 0..n-1 from the right")
        frame = LocalFrame(self.reference[0])
        lat = np.array([p.latitude_deg for p in self.reference])
        lon = np.array([p.longitude_deg for p in self.reference])
        alt = np.array([p.altitude_m for p in self.reference])
        e, n, u = frame.to_enu(lat, lon, alt)
        seg = np.hypot(np.diff(e), np.diff(n))
        if np.any(seg <= 0.0):
            raise RoadError(f"road {self.name}: repeated reference point")
        object.__setattr__(self, "frame", frame)
        object.__setattr__(self, "_e", np.asarray(e, dtype=float))
        object.__setattr__(self, "_n", np.asarray(n, dtype=float))
        object.__setattr__(self, "_u", np.asarray(u, dtype=float))
        object.__setattr__(self, "_s", np.concatenate([[0.0], np.cumsum(seg)]))
        object.__setattr__(self, "_yaw", np.arctan2(np.diff(n), np.diff(e)))
        object.__setattr__(self, "_alt", alt)
        # A lane defined to within 1 m of the road's end runs to its end (the geodetic
        # endpoints give a length a few cm off the nominal one).
        lanes = tuple(
            dataclasses.replace(ln, end_m=self.length_m) if abs(ln.end_m - self.length_m) < 1.0
            else ln for ln in self.lanes)
        object.__setattr__(self, "lanes", lanes)
        for lane in self.lanes:
            if not (0.0 <= lane.start_m < lane.end_m <= self.length_m + 1e-6):
                raise RoadError(f"road {self.name}: lane {lane.index} bounds outside the road")

    # ---------------------------------------------------------------- geometry
    @property
    def length_m(self) -> float:
        return float(self._s[-1])

    @property
    def lane_count(self) -> int:
        return len(self.lanes)

    def lane(self, index: int) -> Lane:
        if not 0 <= index < len(self.lanes):
            raise RoadError(f"road {self.name}: no lane {index} (lanes 0..{len(self.lanes) - 1})")
        return self.lanes[index]

    def lanes_at(self, s_m: float) -> list[int]:
        """Indices of the lanes that exist at ``s_m``."""
        return [ln.index for ln in self.lanes if ln.start_m <= s_m < ln.end_m]

    def lane_center_offset_m(self, lane: np.ndarray, s_m: np.ndarray) -> np.ndarray:
        """Lateral offset (m, left of the reference line) of the centre of ``lane`` at ``s_m``."""
        lane = np.asarray(lane, dtype=int)
        s_m = np.asarray(s_m, dtype=float)
        d = (lane + 0.5) * self.lane_width_m
        for ln in self.lanes:
            if ln.ramp_offset_m > 0.0:
                span = max(ln.taper_end_m - ln.start_m, 1e-9)
                extra = ln.ramp_offset_m * (1.0 - _smoothstep((s_m - ln.start_m) / span))
                d = np.where(lane == ln.index, d - extra, d)
        return d

    def lane_center_slope(self, lane: np.ndarray, s_m: np.ndarray) -> np.ndarray:
        """d(offset)/ds of the lane centre (non-zero on a ramp taper)."""
        h = 0.5
        return (self.lane_center_offset_m(lane, np.asarray(s_m) + h)
                - self.lane_center_offset_m(lane, np.asarray(s_m) - h)) / (2.0 * h)

    def to_enu(self, s_m, d_m) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Road coordinates to map ENU: ``(east_m, north_m, up_m, yaw_rad)`` of the reference
        direction at ``s_m`` (vectorised).  Beyond the ends the end segments are extended."""
        s = np.asarray(s_m, dtype=float)
        d = np.asarray(d_m, dtype=float)
        k = np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, len(self._yaw) - 1)
        yaw = self._yaw[k]
        ds = s - self._s[k]
        c, sn = np.cos(yaw), np.sin(yaw)
        e = self._e[k] + ds * c - d * sn
        n = self._n[k] + ds * sn + d * c
        seglen = self._s[k + 1] - self._s[k]
        frac = np.clip(ds / seglen, 0.0, 1.0)
        u = self._u[k] + frac * (self._u[k + 1] - self._u[k])
        return e, n, u, yaw

    def to_geodetic(self, s_m, d_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Road coordinates to WGS-84 ``(latitude_deg, longitude_deg, altitude_m)``."""
        e, n, u, _ = self.to_enu(s_m, d_m)
        lat, lon, _ = self.frame.to_geodetic(e, n, u)
        alt = np.interp(np.asarray(s_m, dtype=float), self._s, self._alt)
        return lat, lon, alt

    def heading_yaw_rad(self, s_m) -> np.ndarray:
        """ENU yaw of the reference line at ``s_m`` (the yaw :meth:`to_enu` gives, without
        computing the position)."""
        s = np.asarray(s_m, dtype=float)
        k = np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, len(self._yaw) - 1)
        return self._yaw[k]

    def stop_line_point(self, group: SignalGroup) -> GeoPoint:
        """WGS-84 point of a signal group's stop line, mid-way across the road."""
        width = self.lane_width_m * len(self.lanes)
        lat, lon, alt = self.to_geodetic(group.stop_line_m, width / 2.0)
        return GeoPoint(float(lat), float(lon), float(alt))

    def speed_limit_mps(self, lane: int, s_m: float) -> float:
        return self.lane(lane).speed_limit_at(s_m)

    # ---------------------------------------------------------------- lanes seen by the platform
    def joined_from_m(self, lane: int) -> float:
        """Where ``lane`` becomes part of the roadbed (a ramp joins at its taper end)."""
        ln = self.lane(lane)
        return ln.taper_end_m if ln.ramp_offset_m > 0.0 else ln.start_m

    def on_ramp(self, lane: np.ndarray, s_m: np.ndarray) -> np.ndarray:
        """True where ``lane`` at ``s_m`` is still a physically separate ramp."""
        lane = np.asarray(lane, dtype=int)
        s_m = np.asarray(s_m, dtype=float)
        out = np.zeros(np.broadcast(lane, s_m).shape, dtype=bool)
        for ln in self.lanes:
            if ln.ramp_offset_m > 0.0:
                out |= (lane == ln.index) & (s_m < ln.taper_end_m)
        return out

    def lane_rank(self, lane: np.ndarray, s_m: np.ndarray) -> np.ndarray:
        """Lane index as the platform counts it: 0 = rightmost lane present on the roadbed at
        ``s_m`` (a dropped or not yet joined lane to the right does not count); 0 on a ramp."""
        lane = np.asarray(lane, dtype=int)
        s_m = np.asarray(s_m, dtype=float)
        rank = lane.copy()
        for ln in self.lanes:
            absent = ~((self.joined_from_m(ln.index) <= s_m) & (s_m < ln.end_m))
            rank = rank - ((ln.index < lane) & absent)
        return np.where(self.on_ramp(lane, s_m), 0, rank)

    def _behind_barrier(self, lane: int, s_m: float) -> bool:
        """True where ``lane`` is a ramp running beside the road (on the roadbed, no
        ``ramp_offset_m``, its own ``ramp_speed_limit_mps``) that may not be left yet."""
        ln = self.lane(lane)
        return (ln.ramp_offset_m == 0.0 and ln.ramp_speed_limit_mps is not None and not ln.enter_allowed
                and s_m < ln.change_from_m)

    def lanes_present(self, s_m: float) -> int:
        """Number of lanes on the roadbed at ``s_m``."""
        return sum(1 for ln in self.lanes if self.joined_from_m(ln.index) <= s_m < ln.end_m
                   or (s_m >= self.length_m and ln.end_m >= self.length_m))

    # ---------------------------------------------------------------- routes
    def route_waypoints(self, lane: int = 0, spacing_m: float = 100.0,
                        merge_length_m: float = 150.0) -> list[dict]:
        """Waypoints along the centre of ``lane`` in the route-file format of
        :mod:`carma.environment.route.files`.

        One waypoint at the lane start, then every ``spacing_m``, at every point where the
        lane count, a speed limit, the ramp geometry or a stop line changes, and at the
        road end.  Waypoints lie on the centre of the route's lane (``reference_lane``).
        A lane that ends (an on-ramp's acceleration lane) is followed to its merge-zone
        start; the route then crosses to the lane on its left over ``merge_length_m`` and
        follows that lane to the end.  The crossing segment's first waypoint says so with
        ``reference_lane_end`` (the lane it ends on), so crosstrack bounds and lane indices
        stay lane-relative along it.  The waypoint before a lane's end lists it in
        ``ending_lanes``.  Speed limits are whole mph, as CARMA v2 files had.
        """
        ln = self.lane(lane)
        if spacing_m <= 0.0 or merge_length_m <= 0.0:
            raise RoadError(f"road {self.name}: spacing_m and merge_length_m must be positive")
        route_end = min(self.route_end_m or self.length_m, self.length_m)
        legs: list[tuple[int, float, float]] = []  # (lane, from_m, to_m)
        if ln.end_m >= route_end:
            legs.append((lane, ln.start_m, route_end))
        else:
            if lane + 1 >= len(self.lanes) or self.lanes[lane + 1].end_m < self.length_m:
                raise RoadError(f"road {self.name}: lane {lane} ends at {ln.end_m} m and no "
                                f"lane to its left runs to the road end")
            cross = min(ln.change_from_m, ln.end_m)
            legs.append((lane, ln.start_m, cross))
            legs.append((lane + 1, min(cross + merge_length_m, ln.end_m), route_end))
        events = {0.0, route_end}
        for other in self.lanes:
            events.update((other.start_m, other.end_m, other.taper_end_m, other.change_from_m))
            events.update(start for start, _limit in other.speed_zones)
        for sig in self.signals:
            events.update(g.stop_line_m for g in sig.groups)
        points: list[tuple[int, float]] = []
        for leg_lane, a, b in legs:
            marks = set(np.arange(a, b, spacing_m).round(3).tolist()) | {round(b, 3)}
            marks.update(round(x, 3) for x in events if a < x < b)
            leg = self.lane(leg_lane)
            if leg.ramp_offset_m > 0.0 and a < leg.taper_end_m:  # follow the taper closely
                marks.update(np.linspace(a, min(b, leg.taper_end_m), 9).round(3).tolist())
            kept: list[float] = []
            for s in sorted(marks):  # drop marks within 1 m of the previous (keep the end)
                if kept and s - kept[-1] < 1.0:
                    if s == round(b, 3):
                        kept[-1] = s
                    continue
                kept.append(s)
            points.extend((leg_lane, s) for s in kept)
        lanes = np.array([p[0] for p in points])
        s_pts = np.array([p[1] for p in points])
        d_pts = self.lane_center_offset_m(lanes, s_pts)
        lat, lon, alt = self.to_geodetic(s_pts, d_pts)
        target = legs[-1][0]
        out = []
        for k, (leg_lane, s) in enumerate(points):
            w = self.lane_width_m
            ramp = bool(self.on_ramp(leg_lane, s))
            here = min(s, self.length_m - 1e-6)
            count = 1 if ramp else self.lanes_present(min(s, self.length_m))
            ref = int(self.lane_rank(leg_lane, here))
            required = 0 if ramp else int(self.lane_rank(target, here))
            barrier = self._behind_barrier(leg_lane, s)
            if barrier:  # a ramp beside the road: stay in it until it may be left
                required = ref
            limit_mph = int(round(self.lane(leg_lane).speed_limit_at(float(s)) / MPH_TO_MPS))
            extra: dict = {}
            if k + 1 < len(points):
                next_lane, next_s = points[k + 1]
                if next_lane != leg_lane:  # the segment to the next waypoint crosses lanes
                    extra["reference_lane_end"] = int(self.lane_rank(next_lane, here))
                if not ramp:
                    ending = sorted(int(self.lane_rank(ln.index, here)) for ln in self.lanes
                                    if s < ln.end_m <= next_s + 1e-6 and ln.end_m < self.length_m - 1e-6
                                    and self.joined_from_m(ln.index) <= s)
                    if ending:
                        extra["ending_lanes"] = ending
            out.append({
                "latitude": round(float(lat[k]), 8),
                "longitude": round(float(lon[k]), 8),
                "altitude_m": round(float(alt[k]), 3),
                "upper_speed_limit_mph": limit_mph,
                "lower_speed_limit_mph": 0,
                "lane_count": count,
                "lane_width_m": w,
                "reference_lane": ref,
                "required_lane": required,
                **extra,
                "min_crosstrack_m": round(-(ref + 0.5) * w, 3),
                "max_crosstrack_m": round((count - ref - 0.5) * w, 3),
                "road_type": "ramp" if ramp or barrier else self.road_type,
            })
        return out


def route_document(road: Road, lane: int | None = None) -> dict:
    """The route file (as a mapping) for a CARMA vehicle on ``road`` in ``lane``
    (default: the road's ``route_lane``)."""
    lane = road.route_lane if lane is None else lane
    return {
        "name": road.name if lane == road.route_lane else f"{road.name}_lane{lane}",
        "description": f"{road.description} (lane {lane}); generated by carma.sim.roads",
        "waypoints": road.route_waypoints(lane=lane),
    }


def route_file_text(road: Road, lane: int | None = None) -> str:
    """The YAML text of the shipped route file for ``road`` / ``lane``."""
    text = "# Generated from carma.sim.roads by write_route_files(); do not edit by hand.\n"
    return text + yaml.safe_dump(route_document(road, lane), sort_keys=False)
