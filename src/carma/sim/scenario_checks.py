"""Scenario checks against the road and the route files, made when a scenario is loaded.

* :func:`resolve_route` -- find a CARMA vehicle's route file the way its route node will
  (a name in the route directory, a file path, or the road's shipped route) and check
  with :func:`check_route_on_road` that it lies on the scenario's road;
* :func:`check_placement` -- every vehicle's footprint on its lane, no two overlapping.

Errors are :class:`carma.sim.errors.ScenarioError` as ``FILE: key 'a.b[2].c': reason``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from carma.sim.errors import ScenarioError
from carma.sim.roads import ROUTES_DIR, Road, route_document

if TYPE_CHECKING:
    from carma.sim.scenario import VehicleSpec

__all__ = [
    "ROUTE_ON_ROAD_TOLERANCE_M",
    "ResolvedRoute",
    "check_placement",
    "check_route_on_road",
    "resolve_route",
]


def _fail(source: str, key: str, reason: str) -> ScenarioError:
    return ScenarioError(f"{source}: key '{key}': {reason}")


@dataclass(frozen=True)
class ResolvedRoute:
    """Where a CARMA vehicle's route comes from: the route node, guidance and the metrics
    all use ``route_name`` from ``route_directory`` (``None``: the shipped routes)."""

    route: str  # what the scenario said: a name or a file path
    route_name: str
    route_directory: str | None
    path: Path


def _find_route_file(directory: Path, name: str, source: str, where: str) -> Path | None:
    """The file the route node's store loads route ``name`` from: the first valid file,
    in file-name order, that holds a route of that name (a later one is a duplicate)."""
    for path in sorted(p for p in directory.iterdir() if p.is_file() and p.suffix in (".yaml", ".yml")):
        route = _load_route_file(path, source, where, strict=False)
        if route is not None and route.name == name:
            return path
    return None


def resolve_route(road: Road, v: VehicleSpec, route_config: dict[str, Any], source: str,
                  where: str) -> ResolvedRoute:
    """Find a CARMA vehicle's route (``v.route``: a name, a file path, or ``None`` for the
    road's shipped route) the way its route node will, and check it lies on ``road``.

    ``route_config`` is the vehicle's ``route`` config section (``route_directory``,
    ``route_name``)."""
    directory_text = route_config.get("route_directory") or ""
    name_in_config = route_config.get("route_name") or ""
    route = v.route
    if route is None and name_in_config:
        route = name_in_config
    if route is None:  # the lane's own shipped route, else the road's
        route = route_document(road, v.lane)["name"]
        if not _lane_has_route(road, v.lane):
            route = route_document(road)["name"]
    as_path = Path(route)
    if as_path.suffix in (".yaml", ".yml") or (as_path.is_file() and not directory_text):
        if not as_path.is_file():
            raise _fail(source, f"{where}.route", f"no route file {route!r}")
        name = _route_name_of(as_path, source, where)
        if directory_text and Path(directory_text).resolve() != as_path.parent.resolve():
            raise _fail(source, f"{where}.route", f"route file {route!r} is not in "
                                                  f"config.route.route_directory {directory_text!r}")
        first = _find_route_file(as_path.parent, name, source, where)
        if first is not None and first.resolve() != as_path.resolve():
            raise _fail(source, f"{where}.route", f"{first} in the same directory also holds route {name!r}, "
                                                  "and the route node would load that one")
        resolved = ResolvedRoute(route, name, str(as_path.parent), as_path)
    else:
        directory = Path(directory_text) if directory_text else ROUTES_DIR
        if not directory.is_dir():
            raise _fail(source, f"{where}.config.route.route_directory",
                        f"{directory_text!r} is not a directory")
        found = _find_route_file(directory, route, source, where)
        if found is None:
            known = ", ".join(sorted(p.stem for p in directory.glob("*.y*ml"))) or "none"
            raise _fail(source, f"{where}.route", f"no route {route!r} in {directory} (files: {known})")
        resolved = ResolvedRoute(route, route, directory_text or None, found)
    if name_in_config and name_in_config != resolved.route_name:
        raise _fail(source, f"{where}.config.route.route_name",
                    f"{name_in_config!r} differs from the vehicle's route {resolved.route_name!r}")
    check_route_on_road(road, _route_latlon(resolved.path, source, where), source, f"{where}.route",
                        resolved.route_name)
    return resolved


def _route_name_of(path: Path, source: str, where: str) -> str:
    return _load_route_file(path, source, where).name


_ROUTE_CACHE: dict[tuple[str, int, int], Any] = {}


def _load_route_file(path: Path, source: str, where: str, strict: bool = True) -> Any:
    """The parsed route file (cached by path, size and modification time: route files are
    big YAML documents and a scenario names the same few); ``strict=False`` returns
    ``None`` for an invalid file instead of raising."""
    from carma.environment.route.errors import RouteError
    from carma.environment.route.files import load_route_file

    stat = path.stat()
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    if key not in _ROUTE_CACHE:
        try:
            _ROUTE_CACHE[key] = load_route_file(path)
        except RouteError as exc:
            _ROUTE_CACHE[key] = exc
    result = _ROUTE_CACHE[key]
    if isinstance(result, RouteError):
        if not strict:
            return None
        first = str(result).splitlines()[0] if str(result) else type(result).__name__
        raise _fail(source, f"{where}.route", f"route file {path} is invalid: {first}") from result
    return result


def _route_latlon(path: Path, source: str, where: str) -> list[tuple[float, float, float]]:
    route = _load_route_file(path, source, where)
    return [(w.latitude_deg, w.longitude_deg, w.altitude_m) for w in route.waypoints]


ROUTE_ON_ROAD_TOLERANCE_M = 1.0
"""How far a route may stray off the paved lanes (rounding in route files)."""


_MISS_CACHE: dict[tuple[int, tuple[tuple[float, float, float], ...]], tuple[Road, tuple[float, int, float]]] = {}


def _worst_miss(road: Road, latlon: tuple[tuple[float, float, float], ...]) -> tuple[float, int, float]:
    """(miss_m, segment, fraction) of the point of ``latlon`` farthest off ``road``; cached
    per road and route (every vehicle of a scenario on the same route is checked once)."""
    key = (id(road), latlon)  # the cached entry holds the road, so its id is not reused
    hit = _MISS_CACHE.get(key)
    if hit is not None and hit[0] is road:
        return hit[1]
    import numpy as np

    from carma.environment.geometry import Polyline

    frame = road.frame
    ref = [frame.to_enu(p.latitude_deg, p.longitude_deg, p.altitude_m) for p in road.reference]
    reference = Polyline([(float(e), float(n)) for e, n, _u in ref])
    points = [frame.to_enu(lat, lon, alt)[:2] for lat, lon, alt in latlon]
    worst = (0.0, 0, 0.0)  # miss, segment, fraction along it
    for i, (e0, n0) in enumerate(points):
        e1, n1 = points[i + 1] if i + 1 < len(points) else (e0, n0)
        steps = max(1, int(math.hypot(float(e1) - float(e0), float(n1) - float(n0)) // 10.0))
        for f in np.linspace(0.0, 1.0, steps + 1) if i + 1 < len(points) else (0.0,):
            e = float(e0) + f * (float(e1) - float(e0))
            n = float(n0) + f * (float(n1) - float(n0))
            miss = _off_road_m(road, reference.project(e, n))
            if miss > worst[0]:
                worst = (miss, i, float(f))
    _MISS_CACHE[key] = (road, worst)
    return worst


def check_route_on_road(road: Road, latlon: list[tuple[float, float, float]], source: str, key: str,
                        route_name: str, tolerance_m: float = ROUTE_ON_ROAD_TOLERANCE_M) -> None:
    """``latlon``: the route's waypoints (latitude, longitude, altitude).

    Raise a :class:`ScenarioError` when a route's waypoints, or points every 10 m along
    its segments, lie off ``road`` (outside its lanes, or beyond its ends) by more than
    ``tolerance_m``; the message names the waypoint and the distance."""
    miss, i, f = _worst_miss(road, tuple(latlon))
    if miss > tolerance_m:
        if f in (0.0, 1.0):
            where = f"waypoint {i + int(f)}"
        else:
            where = f"{f:.0%} of the way from waypoint {i} to {i + 1}"
        raise ScenarioError(f"{source}: key '{key}': route {route_name!r} leaves road {road.name} "
                            f"by {miss:.1f} m at {where}")


def _off_road_m(road: Road, projection: Any) -> float:
    """Distance from a projected point to the paved lanes of ``road``."""
    import numpy as np

    s, d = projection.distance_along_m, projection.offset_m
    s_on = min(max(s, 0.0), road.length_m)
    lanes = road.lanes_at(min(s_on, road.length_m - 1e-6)) or list(range(road.lane_count))
    centres = road.lane_center_offset_m(np.array(lanes), np.full(len(lanes), s_on))
    half = road.lane_width_m / 2.0
    lateral = max(0.0, float(centres.min()) - half - d, d - float(centres.max()) - half)
    return math.hypot(s - s_on, lateral)


def check_placement(road: Road, vehicles: Any, source: str) -> None:
    """Every vehicle's footprint lies on its lane and no two vehicles in a lane overlap."""
    placed: dict[int, list[tuple[float, float, int, str]]] = {}
    for k, v in enumerate(vehicles):
        where = f"vehicles[{k}]"
        lane = road.lane(v.lane)
        length = v.dynamics.length_m
        if not lane.start_m + length <= v.downtrack_m <= lane.end_m:
            raise _fail(source, f"{where}.downtrack_m",
                        f"{v.downtrack_m} m is not on lane {v.lane} (front bumper must be in "
                        f"{lane.start_m + length:.1f}..{lane.end_m:.1f} m for a {length:.1f} m vehicle)")
        for front, rear, j, other in placed.get(v.lane, []):
            overlap = min(front, v.downtrack_m) - max(rear, v.downtrack_m - length)
            if overlap > 0.0:
                raise _fail(source, f"{where}.downtrack_m",
                            f"{v.id} ({v.downtrack_m - length:.1f}..{v.downtrack_m:.1f} m) overlaps "
                            f"vehicles[{j}] {other} ({rear:.1f}..{front:.1f} m) in lane {v.lane} "
                            f"by {overlap:.1f} m")
        placed.setdefault(v.lane, []).append((v.downtrack_m, v.downtrack_m - length, k, v.id))


def _lane_has_route(road: Road, lane: int) -> bool:
    name = route_document(road, lane)["name"]
    return (ROUTES_DIR / f"{name}.yaml").exists()
