"""Conflict detector: neighbours' planned paths searched against the host plan.

The detector keeps the planned paths of neighbour vehicles (from MobilityPath messages
and from the trajectories carried by MobilityRequests) in route space -- downtrack,
crosstrack and time -- and searches them against the host's planned path whenever
either changes.  Each neighbour point is inflated by the margins into a box
(downtrack +/- 5 m, crosstrack +/- 1.2 m, time +/- 0.1 s by default) and the boxes are
hashed into a grid of cells (10 m x 6 m x 0.2 s); a host point is in conflict when it
falls inside any box, so each host point costs one cell lookup.  Consecutive host
points in conflict form one :class:`ConflictSpace`, the region a handler (the Yield
plug-in by default) must stay out of.

Paths arrive in ECEF (a start location and 0.1 s offsets); :func:`route_path_from_ecef`
converts them with an injected ``to_route_space(ecef_xyz) -> (downtrack, crosstrack)``
callable that the route package provides.

Everything here is pure: time is passed in as ``now`` (seconds on the clock the paths
are stamped with).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from carma.guidance.errors import GuidanceError

__all__ = [
    "ConflictDetectorError",
    "ToRouteSpace",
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
        """A path with no points."""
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


def route_path_from_ecef(
    start_ecef_m: Sequence[float],
    offsets_m: np.ndarray | Sequence[Sequence[float]],
    start_time_s: float,
    to_route_space: ToRouteSpace,
    period_s: float = PATH_POINT_PERIOD_S,
) -> RoutePath:
    """Convert a mobility path (ECEF start plus per-point offsets) to route space.

    ``start_ecef_m`` is the location at ``start_time_s``; each row of ``offsets_m`` is the
    displacement (m) from the previous point, ``period_s`` later.  A row containing NaN
    (offset unavailable) ends the path there.
    """
    start = np.asarray(start_ecef_m, dtype=float).reshape(-1)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise ConflictDetectorError(f"mobility path: start location must be 3 finite ECEF values, got {start_ecef_m!r}")
    offsets = np.asarray(offsets_m, dtype=float).reshape(-1, 3)
    bad = np.flatnonzero(~np.all(np.isfinite(offsets), axis=1))
    if len(bad):
        offsets = offsets[: bad[0]]
    ecef = np.vstack([start, start + np.cumsum(offsets, axis=0)]) if len(offsets) else start[None, :]
    times = start_time_s + period_s * np.arange(len(ecef))
    down = np.empty(len(ecef))
    cross = np.empty(len(ecef))
    for i, xyz in enumerate(ecef):
        d, c = to_route_space((float(xyz[0]), float(xyz[1]), float(xyz[2])))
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


@dataclass
class _StoredPath:
    vehicle_id: str
    path: RoutePath
    expires_s: float


@dataclass
class _Grid:
    """Neighbour points inflated by the margins and hashed into cells."""

    cell: tuple[float, float, float]
    cells: dict[tuple[int, int, int], list[tuple[str, int]]] = field(default_factory=dict)

    def insert(self, key: str, path: RoutePath, margin: tuple[float, float, float]) -> None:
        cd, cc, ct = self.cell
        md, mc, mt = (m + _EPS for m in margin)
        for i in range(len(path)):
            d, c, t = path.downtrack_m[i], path.crosstrack_m[i], path.time_s[i]
            for a in range(math.floor((d - md) / cd), math.floor((d + md) / cd) + 1):
                for b in range(math.floor((c - mc) / cc), math.floor((c + mc) / cc) + 1):
                    for k in range(math.floor((t - mt) / ct), math.floor((t + mt) / ct) + 1):
                        self.cells.setdefault((a, b, k), []).append((key, i))

    def candidates(self, d: float, c: float, t: float) -> list[tuple[str, int]]:
        cd, cc, ct = self.cell
        return self.cells.get((math.floor(d / cd), math.floor(c / cc), math.floor(t / ct)), [])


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
        self._grid: _Grid | None = None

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
        if self._grid is None:
            self._grid = self._build_grid(self._paths)
        return self._search(self._host, self._grid, self._paths, now)

    def check(self, path: RoutePath, now: float, vehicle_id: str = "",
              host_path: RoutePath | None = None) -> list[ConflictSpace]:
        """Conflicts between ``path`` and the host plan (or ``host_path``), storing nothing."""
        stored = {"check": _StoredPath(vehicle_id, path, math.inf)}
        host = self._host if host_path is None else host_path
        return self._search(host, self._build_grid(stored), stored, now)

    # -- internals ------------------------------------------------------------------
    def _add(self, key: str, vehicle_id: str, path: RoutePath, now: float,
             expires_s: float | None) -> list[ConflictSpace]:
        if not isinstance(path, RoutePath):
            raise ConflictDetectorError(f"conflict detector: path for {vehicle_id!r} must be a RoutePath")
        expiry = path.end_time_s + self.config.margin_time_s
        if expires_s is not None:
            expiry = min(expiry, expires_s)
        self._paths[key] = _StoredPath(vehicle_id, path, expiry)
        self._grid = None
        conflicts = self._search(self._host, self._build_grid({key: self._paths[key]}),
                                 {key: self._paths[key]}, now)
        self._notify(conflicts)
        return conflicts

    def _remove(self, key: str) -> bool:
        found = self._paths.pop(key, None) is not None
        if found:
            self._grid = None
        return found

    def _purge(self, now: float) -> None:
        expired = [k for k, p in self._paths.items() if p.expires_s < now]
        for k in expired:
            del self._paths[k]
        if expired:
            self._grid = None

    def _build_grid(self, paths: dict[str, _StoredPath]) -> _Grid:
        cfg = self.config
        grid = _Grid((cfg.cell_downtrack_m, cfg.cell_crosstrack_m, cfg.cell_time_s))
        margin = (cfg.margin_downtrack_m, cfg.margin_crosstrack_m, cfg.margin_time_s)
        for key, stored in paths.items():
            grid.insert(key, stored.path, margin)
        return grid

    def _search(self, host: RoutePath, grid: _Grid, paths: dict[str, _StoredPath],
                now: float) -> list[ConflictSpace]:
        cfg = self.config
        spaces: list[ConflictSpace] = []
        # host index, vehicle -> (its speed, its downtrack minus the host's) there
        run: list[tuple[int, dict[str, tuple[float, float, float]]]] = []

        def close_run() -> None:
            if not run:
                return
            first, last = run[0][0], run[-1][0]
            met: dict[str, tuple[float, float, float]] = {}
            for _, hit in run:
                for vid, seen in hit.items():
                    met.setdefault(vid, seen)  # where the vehicle first meets the host
            behind = tuple(sorted(v for v, (_, rel, _) in met.items() if rel < -BEHIND_TOLERANCE_M))
            relevant = {v: m for v, m in met.items() if v not in behind} or met
            spaces.append(ConflictSpace(
                start_downtrack_m=float(host.downtrack_m[first]),
                end_downtrack_m=float(host.downtrack_m[last]),
                start_time_s=float(host.time_s[first]),
                end_time_s=float(host.time_s[last]),
                crosstrack_m=float(host.crosstrack_m[first]),
                vehicle_ids=tuple(sorted(met)),
                other_speed_mps=min(speed for speed, _, _ in relevant.values()),
                behind_vehicle_ids=behind,
                other_downtrack_m=min(d for _, _, d in relevant.values()),
            ))
            run.clear()

        md = cfg.margin_downtrack_m + _EPS
        mc = cfg.margin_crosstrack_m + _EPS
        mt = cfg.margin_time_s + _EPS
        for i in range(len(host)):
            t = float(host.time_s[i])
            if t < now:
                continue
            d, c = float(host.downtrack_m[i]), float(host.crosstrack_m[i])
            hit: dict[str, tuple[float, float, float]] = {}
            closest: dict[str, float] = {}  # vehicle -> |time difference| of the point kept
            for key, j in grid.candidates(d, c, t):
                other = paths[key].path
                dt = abs(other.time_s[j] - t)
                if (abs(other.downtrack_m[j] - d) <= md
                        and abs(other.crosstrack_m[j] - c) <= mc
                        and dt <= mt):
                    vid = paths[key].vehicle_id
                    if dt < closest.get(vid, math.inf):  # the neighbour's point nearest in time
                        closest[vid] = dt
                        od = float(other.downtrack_m[j])
                        hit[vid] = (other.speed_at(j), od - d, od)
            if hit:
                run.append((i, hit))
            else:
                close_run()
        close_run()
        return spaces

    def _notify(self, conflicts: list[ConflictSpace]) -> None:
        if conflicts and self._handler is not None:
            self._handler(conflicts)
