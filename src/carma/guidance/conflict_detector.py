"""Conflict detector: neighbours' planned paths searched against the host plan.

The detector keeps the planned paths of neighbour vehicles (from MobilityPath messages
and from the trajectories carried by MobilityRequests) in route space -- downtrack,
crosstrack and time -- and searches them against the host's planned path whenever
either changes.  Each neighbour point is inflated by the margins into a box
(downtrack +/- 5 m, crosstrack +/- 1.2 m, time +/- 0.1 s by default) and covers the
cells of a grid (10 m x 6 m x 0.2 s) that the box overlaps; a host point is in conflict
with a neighbour point when it lies in one of those cells and inside the box.  The search
is vectorised per stored path: the host points within the path's time span (plus the
margin) are compared with all of its points at once, so a search costs a few numpy
operations per neighbour rather than Python work per point.  Consecutive host points in
conflict form one :class:`ConflictSpace`, the region a handler (the Yield plug-in by
default) must stay out of.

Paths arrive in ECEF (a start location and 0.1 s offsets); :func:`route_path_from_ecef`
converts them with an injected converter that the route package provides: one call for
the whole path (``to_route_space_many(ecef (N, 3)) -> (downtrack, crosstrack)`` arrays),
or one call per point (``to_route_space(ecef_xyz) -> (downtrack, crosstrack)``).

Everything here is pure: time is passed in as ``now`` (seconds on the clock the paths
are stamped with).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from carma.guidance.errors import GuidanceError

__all__ = [
    "ConflictDetectorError",
    "ToRouteSpace",
    "ToRouteSpaceMany",
    "ConflictDetectorConfig",
    "RoutePath",
    "ConflictSpace",
    "ConflictHandler",
    "ConflictDetector",
    "route_path_from_ecef",
    "PATH_POINT_PERIOD_S",
    "BEHIND_TOLERANCE_M",
]

#: Mobility paths carry one point every 0.1 s.
PATH_POINT_PERIOD_S = 0.1
#: Tolerance on margin comparisons, so that a point exactly at the margin counts.
_EPS = 1e-9


class ConflictDetectorError(GuidanceError):
    """A path or configuration given to the conflict detector is malformed."""


class ToRouteSpace(Protocol):
    """Converts an ECEF position (m) to route space (downtrack_m, crosstrack_m)."""

    def __call__(self, ecef_xyz: tuple[float, float, float]) -> tuple[float, float]: ...


class ToRouteSpaceMany(Protocol):
    """Converts ECEF positions (an (N, 3) array, m) to route space: the arrays
    ``(downtrack_m, crosstrack_m)``, each of N values."""

    def __call__(self, ecef_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True, slots=True)
class ConflictDetectorConfig:
    """Grid cell sizes and conflict margins (CARMA v2 GuidanceParams defaults)."""

    cell_downtrack_m: float = 10.0
    cell_crosstrack_m: float = 6.0
    cell_time_s: float = 0.2
    margin_downtrack_m: float = 5.0
    margin_crosstrack_m: float = 1.2
    margin_time_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("cell_downtrack_m", "cell_crosstrack_m", "cell_time_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConflictDetectorError(f"conflict detector config: {name} must be > 0, got {value!r}")
        for name in ("margin_downtrack_m", "margin_crosstrack_m", "margin_time_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConflictDetectorError(f"conflict detector config: {name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class RoutePath:
    """A path in route space: parallel arrays of time (s), downtrack (m), crosstrack (m).

    Times are non-decreasing.  Build one with :meth:`from_points` or directly from arrays.
    """

    time_s: np.ndarray
    downtrack_m: np.ndarray
    crosstrack_m: np.ndarray

    def __post_init__(self) -> None:
        arrays = []
        for name in ("time_s", "downtrack_m", "crosstrack_m"):
            arr = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if not np.all(np.isfinite(arr)):
                raise ConflictDetectorError(f"route path: {name} contains a non-finite value")
            object.__setattr__(self, name, arr)
            arrays.append(arr)
        if not (len(arrays[0]) == len(arrays[1]) == len(arrays[2])):
            raise ConflictDetectorError(
                f"route path: time_s, downtrack_m, crosstrack_m lengths differ "
                f"({len(arrays[0])}, {len(arrays[1])}, {len(arrays[2])})"
            )
        if len(arrays[0]) > 1 and np.any(np.diff(arrays[0]) < 0.0):
            raise ConflictDetectorError("route path: time_s must be non-decreasing")

    @classmethod
    def from_points(cls, points: Iterable[tuple[float, float, float]]) -> RoutePath:
        """Build from ``(time_s, downtrack_m, crosstrack_m)`` tuples."""
        pts = np.asarray(list(points), dtype=float).reshape(-1, 3)
        return cls(pts[:, 0], pts[:, 1], pts[:, 2])

    @classmethod
    def empty(cls) -> RoutePath:
        """A path with no points (one shared, read-only instance: the router asks for one
        on every tick without a plan, and validating new empty arrays each time showed in
        profiles)."""
        if cls is RoutePath:
            return _EMPTY_PATH
        return cls(np.empty(0), np.empty(0), np.empty(0))

    def __len__(self) -> int:
        return len(self.time_s)

    @property
    def end_time_s(self) -> float:
        """Time of the last point (-inf for an empty path)."""
        return float(self.time_s[-1]) if len(self) else -math.inf

    def speed_at(self, index: int) -> float:
        """Downtrack speed (m/s) at point ``index`` by finite difference; 0 for a single point."""
        n = len(self)
        if n < 2:
            return 0.0
        i0, i1 = (index, index + 1) if index + 1 < n else (index - 1, index)
        dt = self.time_s[i1] - self.time_s[i0]
        if dt <= 0.0:
            return 0.0
        return float((self.downtrack_m[i1] - self.downtrack_m[i0]) / dt)


def _read_only_empty() -> np.ndarray:
    arr = np.empty(0)
    arr.setflags(write=False)
    return arr


_EMPTY_PATH = RoutePath(_read_only_empty(), _read_only_empty(), _read_only_empty())


def route_path_from_ecef(
    start_ecef_m: Sequence[float],
    offsets_m: np.ndarray | Sequence[Sequence[float]],
    start_time_s: float,
    to_route_space: ToRouteSpace | None = None,
    period_s: float = PATH_POINT_PERIOD_S,
    *,
    to_route_space_many: ToRouteSpaceMany | None = None,
) -> RoutePath:
    """Convert a mobility path (ECEF start plus per-point offsets) to route space.

    ``start_ecef_m`` is the location at ``start_time_s``; each row of ``offsets_m`` is the
    displacement (m) from the previous point, ``period_s`` later.  A row containing NaN
    (offset unavailable) ends the path there.  The points are converted by
    ``to_route_space_many`` in one call when it is given, else by ``to_route_space`` one
    at a time; one of the two is required.
    """
    if to_route_space is None and to_route_space_many is None:
        raise ConflictDetectorError("mobility path: give to_route_space or to_route_space_many")
    start = np.asarray(start_ecef_m, dtype=float).reshape(-1)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise ConflictDetectorError(f"mobility path: start location must be 3 finite ECEF values, got {start_ecef_m!r}")
    offsets = np.asarray(offsets_m, dtype=float).reshape(-1, 3)
    bad = np.flatnonzero(~np.all(np.isfinite(offsets), axis=1))
    if len(bad):
        offsets = offsets[: bad[0]]
    ecef = np.vstack([start, start + np.cumsum(offsets, axis=0)]) if len(offsets) else start[None, :]
    times = start_time_s + period_s * np.arange(len(ecef))
    if to_route_space_many is not None:
        down, cross = to_route_space_many(ecef)
        down = np.asarray(down, dtype=float).reshape(-1)
        cross = np.asarray(cross, dtype=float).reshape(-1)
        if down.shape != times.shape or cross.shape != times.shape:
            raise ConflictDetectorError(f"mobility path: to_route_space_many returned {down.size} and {cross.size} "
                                        f"values for {len(times)} points")
        return RoutePath(times, down, cross)
    down = np.empty(len(ecef))
    cross = np.empty(len(ecef))
    for i, xyz in enumerate(ecef.tolist()):
        d, c = to_route_space((xyz[0], xyz[1], xyz[2]))
        down[i], cross[i] = d, c
    return RoutePath(times, down, cross)


@dataclass(frozen=True, slots=True)
class ConflictSpace:
    """A stretch of the host plan that comes too close to one or more neighbours.

    Downtrack and time bounds are the host's first and last conflicting points.
    ``crosstrack_m`` is the host's crosstrack at the start.

    A neighbour *behind* the host where their paths first meet (its downtrack there
    below the host's) is a follower closing in: it is listed in ``behind_vehicle_ids``
    too, and slowing down would only make that worse -- resolving it is the follower's
    job.  ``other_speed_mps`` is the slowest downtrack speed, where they meet the host,
    of the neighbours that are not behind (of all of them when every one is behind);
    ``other_downtrack_m`` is the downtrack of the rearmost of those neighbours there.
    """

    start_downtrack_m: float
    end_downtrack_m: float
    start_time_s: float
    end_time_s: float
    crosstrack_m: float
    vehicle_ids: tuple[str, ...]
    other_speed_mps: float
    behind_vehicle_ids: tuple[str, ...] = ()
    other_downtrack_m: float = math.nan

    @property
    def from_behind(self) -> bool:
        """True when every neighbour of the conflict is behind the host (followers only)."""
        return bool(self.vehicle_ids) and set(self.vehicle_ids) <= set(self.behind_vehicle_ids)

    @property
    def ahead_vehicle_ids(self) -> tuple[str, ...]:
        """The neighbours of the conflict that are not behind the host."""
        behind = set(self.behind_vehicle_ids)
        return tuple(v for v in self.vehicle_ids if v not in behind)


#: A neighbour whose downtrack is more than this behind the host's where they meet is a
#: follower (reference points of two vehicles side by side differ by a little).
BEHIND_TOLERANCE_M = 0.5

ConflictHandler = Callable[[Sequence[ConflictSpace]], None]


#: Slack [s] on the time window that selects the host points compared with a stored path;
#: the exact tests follow, so it only has to cover rounding (values are ~1e3 s, ~1e-13 off).
_WINDOW_SLACK_S = 1e-6


@dataclass(frozen=True, slots=True)
class _Cells:
    """A path's points as grid cells: each point's own cell (host side) or the range of
    cells its margin box overlaps (neighbour side), as int64 arrays per axis."""

    lo: tuple[np.ndarray, np.ndarray, np.ndarray]   # downtrack, crosstrack, time
    hi: tuple[np.ndarray, np.ndarray, np.ndarray]

    @classmethod
    def of_boxes(cls, path: RoutePath, cell: tuple[float, float, float],
                 margin: tuple[float, float, float]) -> _Cells:
        """Cells ``floor((x - m) / c) .. floor((x + m) / c)`` of every point, per axis."""
        lo, hi = [], []
        for values, c, m in zip((path.downtrack_m, path.crosstrack_m, path.time_s), cell, margin):
            lo.append(np.floor((values - m) / c).astype(np.int64))
            hi.append(np.floor((values + m) / c).astype(np.int64))
        return cls((lo[0], lo[1], lo[2]), (hi[0], hi[1], hi[2]))

    @classmethod
    def of_points(cls, path: RoutePath, cell: tuple[float, float, float]) -> _Cells:
        """The cell ``floor(x / c)`` of every point, per axis (lo and hi the same)."""
        own = tuple(np.floor(values / c).astype(np.int64)
                    for values, c in zip((path.downtrack_m, path.crosstrack_m, path.time_s), cell))
        return cls(own, own)  # type: ignore[arg-type]


@dataclass
class _StoredPath:
    vehicle_id: str
    path: RoutePath
    expires_s: float
    cells: _Cells


class ConflictDetector:
    """Stores neighbour paths with expiry and searches them against the host plan.

    Paths are keyed: MobilityPath updates by sender static id (a new path replaces the
    old one), requested paths by plan id (kept until removed or expired).  A stored path
    expires after its last point (plus the time margin) or at an explicit ``expires_s``.
    """

    def __init__(self, config: ConflictDetectorConfig | None = None,
                 handler: ConflictHandler | None = None) -> None:
        self.config = config or ConflictDetectorConfig()
        self._handler = handler
        self._paths: dict[str, _StoredPath] = {}
        self._host = RoutePath.empty()
        self._host_cells_cache: tuple[RoutePath, _Cells] | None = None

    # -- registration ---------------------------------------------------------------
    def register_handler(self, handler: ConflictHandler | None) -> None:
        """Set the one handler notified of conflicts (``None`` removes it)."""
        self._handler = handler

    @property
    def host_path(self) -> RoutePath:
        """The host plan the neighbour paths are searched against."""
        return self._host

    # -- updates --------------------------------------------------------------------
    def add_mobility_path(self, vehicle_id: str, path: RoutePath, now: float,
                          expires_s: float | None = None) -> list[ConflictSpace]:
        """Store (replace) ``vehicle_id``'s broadcast path, search it, notify on conflict."""
        return self._add(f"path:{vehicle_id}", vehicle_id, path, now, expires_s)

    def add_requested_path(self, plan_id: str, vehicle_id: str, path: RoutePath, now: float,
                           expires_s: float | None = None) -> list[ConflictSpace]:
        """Store the path of a request ``plan_id`` from ``vehicle_id``; search and notify."""
        return self._add(f"plan:{plan_id}", vehicle_id, path, now, expires_s)

    def remove_mobility_path(self, vehicle_id: str) -> bool:
        """Forget ``vehicle_id``'s broadcast path.  True if one was stored."""
        return self._remove(f"path:{vehicle_id}")

    def remove_requested_path(self, plan_id: str) -> bool:
        """Forget the path of request ``plan_id``.  True if one was stored."""
        return self._remove(f"plan:{plan_id}")

    def set_host_path(self, path: RoutePath, now: float) -> list[ConflictSpace]:
        """Replace the host plan, search all stored paths against it, notify on conflict."""
        self._host = path
        conflicts = self.conflicts(now)
        self._notify(conflicts)
        return conflicts

    def stored_vehicle_ids(self, now: float) -> list[str]:
        """Vehicle ids with an unexpired stored path (sorted)."""
        self._purge(now)
        return sorted({p.vehicle_id for p in self._paths.values()})

    # -- queries --------------------------------------------------------------------
    def conflicts(self, now: float) -> list[ConflictSpace]:
        """Conflicts between the host plan and every unexpired stored path."""
        self._purge(now)
        return self._search(self._host, self._paths, now)

    def check(self, path: RoutePath, now: float, vehicle_id: str = "",
              host_path: RoutePath | None = None) -> list[ConflictSpace]:
        """Conflicts between ``path`` and the host plan (or ``host_path``), storing nothing."""
        stored = {"check": self._stored(vehicle_id, path, math.inf)}
        host = self._host if host_path is None else host_path
        return self._search(host, stored, now)

    # -- internals ------------------------------------------------------------------
    @property
    def _cell(self) -> tuple[float, float, float]:
        cfg = self.config
        return cfg.cell_downtrack_m, cfg.cell_crosstrack_m, cfg.cell_time_s

    @property
    def _margin(self) -> tuple[float, float, float]:
        """The margins plus the tolerance, as every comparison uses them."""
        cfg = self.config
        return cfg.margin_downtrack_m + _EPS, cfg.margin_crosstrack_m + _EPS, cfg.margin_time_s + _EPS

    def _stored(self, vehicle_id: str, path: RoutePath, expires_s: float) -> _StoredPath:
        return _StoredPath(vehicle_id, path, expires_s, _Cells.of_boxes(path, self._cell, self._margin))

    def _add(self, key: str, vehicle_id: str, path: RoutePath, now: float,
             expires_s: float | None) -> list[ConflictSpace]:
        if not isinstance(path, RoutePath):
            raise ConflictDetectorError(f"conflict detector: path for {vehicle_id!r} must be a RoutePath")
        expiry = path.end_time_s + self.config.margin_time_s
        if expires_s is not None:
            expiry = min(expiry, expires_s)
        self._paths[key] = stored = self._stored(vehicle_id, path, expiry)
        conflicts = self._search(self._host, {key: stored}, now)
        self._notify(conflicts)
        return conflicts

    def _remove(self, key: str) -> bool:
        return self._paths.pop(key, None) is not None

    def _purge(self, now: float) -> None:
        expired = [k for k, p in self._paths.items() if p.expires_s < now]
        for k in expired:
            del self._paths[k]

    def _host_cells(self, host: RoutePath) -> _Cells:
        cached = self._host_cells_cache
        if cached is None or cached[0] is not host:
            cached = (host, _Cells.of_points(host, self._cell))
            self._host_cells_cache = cached
        return cached[1]

    def _search(self, host: RoutePath, paths: dict[str, _StoredPath], now: float) -> list[ConflictSpace]:
        """Conflict spaces of ``host`` (its points from ``now`` on) with ``paths``.

        A host point meets a neighbour point when it lies in one of the cells the
        neighbour's margin box covers and inside the box itself.  For each host point and
        each vehicle the neighbour point nearest in time counts (the first in the order
        of ``paths`` and then of the points, among equals).  Host points meeting anyone
        in a row form one space.
        """
        n = len(host)
        first = int(np.searchsorted(host.time_s, now, side="left"))  # earlier points: in the past
        if first >= n or not paths:
            return []
        md, mc, mt = self._margin
        host_cells = self._host_cells(host)
        # host index -> vehicle -> (time difference, (its speed, its downtrack minus the host's, its downtrack))
        hits: dict[int, dict[str, tuple[float, tuple[float, float, float]]]] = {}
        for stored in paths.values():
            other = stored.path
            if len(other) == 0:
                continue
            lo = max(first, int(np.searchsorted(host.time_s, other.time_s[0] - mt - _WINDOW_SLACK_S, side="left")))
            hi = int(np.searchsorted(host.time_s, other.time_s[-1] + mt + _WINDOW_SLACK_S, side="right"))
            if lo >= hi:
                continue
            hd = host.downtrack_m[lo:hi, None]
            rel = other.downtrack_m - hd
            near = np.abs(rel) <= md
            if not near.any():
                continue
            near &= np.abs(other.crosstrack_m - host.crosstrack_m[lo:hi, None]) <= mc
            dt = np.abs(other.time_s - host.time_s[lo:hi, None])
            near &= dt <= mt
            rows, cols = np.nonzero(near)
            if not rows.size:
                continue
            inside = np.ones(rows.size, dtype=bool)
            for axis in range(3):
                own = host_cells.lo[axis][lo + rows]
                inside &= (stored.cells.lo[axis][cols] <= own) & (own <= stored.cells.hi[axis][cols])
            rows, cols = rows[inside], cols[inside]
            if not rows.size:
                continue
            gaps = dt[rows, cols]
            # per host row, the smallest time difference, the earliest point among equals
            order = np.lexsort((cols, gaps, rows))
            rows, cols, gaps = rows[order], cols[order], gaps[order]
            firsts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
            vid = stored.vehicle_id
            for r, j, gap in zip(rows[firsts].tolist(), cols[firsts].tolist(), gaps[firsts].tolist()):
                i = lo + r
                at = hits.setdefault(i, {})
                seen = at.get(vid)
                if seen is None or gap < seen[0]:
                    od = float(other.downtrack_m[j])
                    at[vid] = (gap, (other.speed_at(j), od - float(host.downtrack_m[i]), od))
        if not hits:
            return []
        spaces: list[ConflictSpace] = []
        run: list[int] = []
        for i in sorted(hits):
            if run and i != run[-1] + 1:
                spaces.append(self._space(host, run, hits))
                run = []
            run.append(i)
        spaces.append(self._space(host, run, hits))
        return spaces

    @staticmethod
    def _space(host: RoutePath, run: list[int],
               hits: dict[int, dict[str, tuple[float, tuple[float, float, float]]]]) -> ConflictSpace:
        """The conflict space of the consecutive host points ``run``."""
        first, last = run[0], run[-1]
        met: dict[str, tuple[float, float, float]] = {}
        for i in run:
            for vid, (_, seen) in hits[i].items():
                met.setdefault(vid, seen)  # where the vehicle first meets the host
        behind = tuple(sorted(v for v, (_, rel, _) in met.items() if rel < -BEHIND_TOLERANCE_M))
        relevant = {v: m for v, m in met.items() if v not in behind} or met
        return ConflictSpace(
            start_downtrack_m=float(host.downtrack_m[first]),
            end_downtrack_m=float(host.downtrack_m[last]),
            start_time_s=float(host.time_s[first]),
            end_time_s=float(host.time_s[last]),
            crosstrack_m=float(host.crosstrack_m[first]),
            vehicle_ids=tuple(sorted(met)),
            other_speed_mps=min(speed for speed, _, _ in relevant.values()),
            behind_vehicle_ids=behind,
            other_downtrack_m=min(d for _, _, d in relevant.values()),
        )

    def _notify(self, conflicts: list[ConflictSpace]) -> None:
        if conflicts and self._handler is not None:
            self._handler(conflicts)
