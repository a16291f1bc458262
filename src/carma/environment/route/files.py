"""Route files: YAML, one route per file, a directory of them is the route data store.

Format (every distance in metres, named ``*_m``; every speed with its unit stated)::

    name: freeway_straight          # unique in the directory (required)
    description: free text          # optional
    defaults:                       # optional: keys every waypoint inherits
      lane_count: 3
      lane_width_m: 3.7
      upper_speed_limit_mph: 65
    waypoints:                      # at least 2 (required)
      - latitude: 38.9550           # degrees, WGS-84 (required)
        longitude: -77.1500         # degrees, WGS-84 (required)
        altitude_m: 0.0             # metres above the WGS-84 ellipsoid (required; 'altitude' too)
        upper_speed_limit_mph: 65   # the speed limit (required); unit as key suffix _mps, _mph, _kph
        lower_speed_limit: 20 mph   # or as text after the number (optional, default 0)
        lane_count: 3               # lanes in the direction of travel (required)
        lane_width_m: 3.7           # (required)
        min_crosstrack_m: -5.55     # route bounds: left the route when outside (required)
        max_crosstrack_m: 5.55
        road_type: freeway          # freeway, highway, arterial, local, ramp, intersection, parking (required)
        required_lane: 1            # lane the vehicle must be in, 0 = rightmost (optional)
        reference_lane: 1           # waypoints lie on this lane's centre, not the roadbed's (optional)
        reference_lane_end: 2       # the segment to the next waypoint ends on this lane's centre:
                                    # the route line crosses lanes (optional; needs reference_lane)
        ending_lanes: [0]           # lanes that end at the next waypoint (optional)
        closed_lanes: [2]           # lanes closed here (optional)
        disabled_guidance_algorithms: [PLATOONING, SPEEDHARM]   # (optional)
        features: [overpass at mile 3, lane drop ahead]        # free text (optional)
        nearest_mile_marker: 12.5   # (optional)
        name: merge start           # a label (optional)

A waypoint's properties hold from it to the next waypoint (see
:mod:`carma.environment.route.route` for lanes and route space).

Every problem is reported as ``FILE: waypoint N: KEY: reason`` (a :class:`RouteFileError`);
all problems of a file are collected, and a bad file does not stop the others loading.
"""

from __future__ import annotations

import math
import re
import threading
from pathlib import Path
from typing import Any, Mapping

import yaml

from carma.core.params import SAFE_LOADER
from carma.environment.geometry import GeoPoint, LocalFrame
from carma.environment.route.errors import RouteError, RouteFileError
from carma.environment.route.route import ROAD_TYPES, Route, Waypoint

__all__ = [
    "load_route_file",
    "load_route_text",
    "load_route_directory",
    "load_shared_route_file",
    "scan_route_directory",
    "route_files",
    "clear_route_file_cache",
    "SPEED_UNITS_MPS",
    "MIN_WAYPOINT_SPACING_M",
    "MAX_SPEED_LIMIT_MPS",
]

SPEED_UNITS_MPS: dict[str, float] = {
    "mps": 1.0,
    "m/s": 1.0,
    "mph": 0.44704,
    "kph": 1.0 / 3.6,
    "km/h": 1.0 / 3.6,
}
"""Accepted speed units and their value in m/s (key suffixes use mps, mph, kph)."""

MIN_WAYPOINT_SPACING_M = 0.5
"""Consecutive waypoints closer than this are rejected (the segment direction is noise)."""

MAX_SPEED_LIMIT_MPS = 70.0
"""Speed limits above this (252 km/h) are rejected as a probable unit mistake."""

_ROUTE_KEYS = {"name", "description", "defaults", "waypoints"}
_SPEED_BASES = ("upper_speed_limit", "lower_speed_limit")
_SUFFIXES = {"mps": "mps", "mph": "mph", "kph": "kph"}
_PLAIN_KEYS = {
    "latitude", "longitude", "altitude_m", "altitude",
    "lane_count", "lane_width_m", "min_crosstrack_m", "max_crosstrack_m", "road_type",
    "required_lane", "reference_lane", "reference_lane_end", "ending_lanes", "closed_lanes", "disabled_guidance_algorithms",
    "features", "nearest_mile_marker", "name",
}
_WAYPOINT_KEYS = _PLAIN_KEYS | set(_SPEED_BASES) | {
    f"{base}_{suffix}" for base in _SPEED_BASES for suffix in _SUFFIXES
}
_REQUIRED = ("latitude", "longitude", "altitude_m", "upper_speed_limit", "lane_count",
             "lane_width_m", "min_crosstrack_m", "max_crosstrack_m", "road_type")
_ALGORITHM = re.compile(r"^[A-Z][A-Z0-9_]*$")
_ROUTE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
_SPEED_TEXT = re.compile(r"^\s*(?P<number>\S+?)\s*(?P<unit>[A-Za-z/]+)?\s*$")


class _Problems:
    """Collects the problems of one file."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.items: list[RouteFileError] = []

    def add(self, reason: str, waypoint: int | None = None, key: str | None = None) -> None:
        self.items.append(RouteFileError(self.file, reason, waypoint, key))

    def raise_if_any(self) -> None:
        if self.items:
            first = self.items[0]
            first.problems = list(self.items)
            raise first


class _Invalid(Exception):
    """One value is bad; carries the reason (internal)."""


def _number(value: Any) -> float:
    if isinstance(value, bool):
        raise _Invalid(f"{value!r} is a boolean, not a number")
    if isinstance(value, (int, float)):
        x = float(value)
        if not math.isfinite(x):
            raise _Invalid(f"{value!r} is not a finite number")
        return x
    raise _Invalid(f"{value!r} is not a number")


def _whole(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _Invalid(f"{value!r} is not a whole number")
    return int(value)


def _speed_text(value: Any, key: str) -> float:
    """An unsuffixed speed key: the value must be text 'NUMBER UNIT'."""
    if isinstance(value, bool):
        raise _Invalid(f"{value!r} is a boolean, not a speed")
    units = ", ".join(SPEED_UNITS_MPS)
    if isinstance(value, (int, float)):
        raise _Invalid(
            f"no unit stated for {value!r}: write '{key}: {value} mph' or '{key}_mps: {value}' "
            f"(units: {units})"
        )
    if not isinstance(value, str):
        raise _Invalid(f"{value!r} is not a speed (write e.g. '{key}: 65 mph')")
    match = _SPEED_TEXT.match(value)
    if match is None:
        raise _Invalid(f"{value!r} is not a speed (write e.g. '65 mph')")
    number, unit = match.group("number"), match.group("unit")
    try:
        x = float(number)
    except ValueError:
        raise _Invalid(f"{value!r}: {number!r} is not a number") from None
    if not math.isfinite(x):
        raise _Invalid(f"{value!r} is not a finite number")
    if unit is None:
        raise _Invalid(f"no unit stated for {value!r} (units: {units})")
    factor = SPEED_UNITS_MPS.get(unit.lower())
    if factor is None:
        raise _Invalid(f"unit {unit!r} is not one of {units}")
    return x * factor


def _speed(wp: Mapping[str, Any], base: str, problems: _Problems, index: int) -> float | None:
    """The speed under ``base`` in any of its spellings (m/s), None when absent."""
    given = [k for k in ([base] + [f"{base}_{s}" for s in _SUFFIXES]) if k in wp]
    if not given:
        return None
    if len(given) > 1:
        problems.add(f"given more than once ({', '.join(given)})", index, base)
        return None
    key = given[0]
    try:
        if key == base:
            return _speed_text(wp[key], key)
        suffix = key[len(base) + 1:]
        return _number(wp[key]) * SPEED_UNITS_MPS[_SUFFIXES[suffix]]
    except _Invalid as exc:
        problems.add(str(exc), index, key)
        return None


def _unknown_key_reason(key: str) -> str:
    for base in _SPEED_BASES:
        if key.startswith(base + "_"):
            unit = key[len(base) + 1:]
            return f"unknown key: unit {unit!r} is not one of {', '.join(_SUFFIXES)}"
    return "unknown key"


def _parse_waypoint(raw: Any, defaults: Mapping[str, Any], index: int,
                    problems: _Problems) -> Waypoint | None:
    if not isinstance(raw, Mapping):
        problems.add(f"must be a mapping of keys, got {type(raw).__name__}", index)
        return None
    bad_keys = [k for k in raw if not isinstance(k, str)]
    for k in bad_keys:
        problems.add("unknown key (keys are text)", index, str(k))
    raw = {k: v for k, v in raw.items() if isinstance(k, str)}
    wp = dict(defaults)
    # A waypoint's own speed key replaces a default given in another spelling.
    for base in _SPEED_BASES:
        if any(k == base or k.startswith(base + "_") for k in raw):
            for k in [k for k in wp if k == base or k.startswith(base + "_")]:
                del wp[k]
    if "altitude" in raw or "altitude_m" in raw:
        wp.pop("altitude", None)
        wp.pop("altitude_m", None)
    wp.update(raw)
    before = len(problems.items) - len(bad_keys)
    for key in wp:
        if not isinstance(key, str) or key not in _WAYPOINT_KEYS:
            problems.add(_unknown_key_reason(str(key)), index, str(key))
    if "altitude" in wp and "altitude_m" in wp:
        problems.add("given more than once (altitude, altitude_m)", index, "altitude_m")
    if "altitude" in wp:
        wp["altitude_m"] = wp.pop("altitude")
    for key in _REQUIRED:
        if key == "upper_speed_limit":
            present = any(k == key or k.startswith(key + "_") for k in wp)
        else:
            present = key in wp
        if not present:
            problems.add("missing", index, key)

    values: dict[str, Any] = {}

    def get(key: str, convert, check=None, reason: str = "") -> None:
        if key not in wp:
            return
        try:
            value = convert(wp[key])
        except _Invalid as exc:
            problems.add(str(exc), index, key)
            return
        if check is not None and not check(value):
            problems.add(f"{wp[key]!r} {reason}", index, key)
            return
        values[key] = value

    get("latitude", _number, lambda v: -90.0 <= v <= 90.0, "is outside -90..90 degrees")
    get("longitude", _number, lambda v: -180.0 <= v <= 180.0, "is outside -180..180 degrees")
    get("altitude_m", _number, lambda v: -1000.0 <= v <= 10000.0, "is outside -1000..10000 m")
    get("lane_count", _whole, lambda v: 1 <= v <= 16, "is outside 1..16")
    get("lane_width_m", _number, lambda v: 1.0 <= v <= 10.0, "is outside 1..10 m")
    get("min_crosstrack_m", _number)
    get("max_crosstrack_m", _number)
    get("nearest_mile_marker", _number)
    upper = _speed(wp, "upper_speed_limit", problems, index)
    lower = _speed(wp, "lower_speed_limit", problems, index)
    if upper is not None and not 0.0 < upper <= MAX_SPEED_LIMIT_MPS:
        problems.add(f"{upper:.2f} m/s is outside 0..{MAX_SPEED_LIMIT_MPS:.0f} m/s (wrong unit?)",
                     index, "upper_speed_limit")
    if lower is not None and lower < 0.0:
        problems.add(f"{lower:.2f} m/s is negative", index, "lower_speed_limit")
    if lower is not None and upper is not None and lower > upper:
        problems.add(f"{lower:.2f} m/s is above the upper limit {upper:.2f} m/s", index, "lower_speed_limit")

    if "road_type" in wp:
        rt = wp["road_type"]
        if not isinstance(rt, str) or rt.lower() not in ROAD_TYPES:
            problems.add(f"{rt!r} is not one of {', '.join(ROAD_TYPES)}", index, "road_type")
        else:
            values["road_type"] = rt.lower()
    lane_count = values.get("lane_count")

    def lane(key: str, v: Any) -> int | None:
        if v is None:
            return None
        try:
            k = _whole(v)
        except _Invalid as exc:
            problems.add(str(exc), index, key)
            return None
        if k < 0 or (lane_count is not None and k >= lane_count):
            top = "" if lane_count is None else f"..{lane_count - 1}"
            problems.add(f"lane {k} is not a lane of this road (lanes 0{top}, 0 = rightmost)", index, key)
            return None
        return k

    required_lane = lane("required_lane", wp.get("required_lane"))
    reference_lane = lane("reference_lane", wp.get("reference_lane"))
    reference_lane_end = lane("reference_lane_end", wp.get("reference_lane_end"))
    if reference_lane_end is not None and "reference_lane" not in wp:
        problems.add("needs reference_lane (the lane the segment starts on)", index, "reference_lane_end")

    def lane_list(key: str) -> set[int]:
        out: set[int] = set()
        if key in wp:
            raw_list = wp[key]
            if not isinstance(raw_list, list):
                problems.add(f"{raw_list!r} is not a list of lane indices", index, key)
            else:
                for v in raw_list:
                    k = lane(key, v)
                    if k is not None:
                        out.add(k)
        return out

    closed = lane_list("closed_lanes")
    ending = lane_list("ending_lanes")
    algorithms: set[str] = set()
    if "disabled_guidance_algorithms" in wp:
        raw_alg = wp["disabled_guidance_algorithms"]
        if not isinstance(raw_alg, list):
            problems.add(f"{raw_alg!r} is not a list of names", index, "disabled_guidance_algorithms")
        else:
            for v in raw_alg:
                if not isinstance(v, str) or not _ALGORITHM.match(v.upper()):
                    problems.add(f"{v!r} is not an algorithm name (e.g. PLATOONING)",
                                 index, "disabled_guidance_algorithms")
                else:
                    algorithms.add(v.upper())
    features: tuple[str, ...] = ()
    if "features" in wp:
        raw_f = wp["features"]
        if isinstance(raw_f, str):
            features = (raw_f,)
        elif isinstance(raw_f, list) and all(isinstance(f, str) for f in raw_f):
            features = tuple(raw_f)
        else:
            problems.add(f"{raw_f!r} is not text or a list of text", index, "features")
    label = wp.get("name", "")
    if not isinstance(label, str):
        problems.add(f"{label!r} is not text", index, "name")
        label = ""
    lo, hi = values.get("min_crosstrack_m"), values.get("max_crosstrack_m")
    if lo is not None and hi is not None and not lo < hi:
        problems.add(f"{lo} is not below max_crosstrack_m {hi}", index, "min_crosstrack_m")

    if len(problems.items) > before:
        return None
    return Waypoint(
        index=index,
        latitude_deg=values["latitude"],
        longitude_deg=values["longitude"],
        altitude_m=values["altitude_m"],
        speed_limit_mps=upper,
        lane_count=values["lane_count"],
        lane_width_m=values["lane_width_m"],
        min_crosstrack_m=values["min_crosstrack_m"],
        max_crosstrack_m=values["max_crosstrack_m"],
        road_type=values["road_type"],
        minimum_speed_mps=0.0 if lower is None else lower,
        required_lane=required_lane,
        reference_lane=reference_lane,
        reference_lane_end=reference_lane_end,
        ending_lanes=frozenset(ending),
        disabled_algorithms=frozenset(algorithms),
        closed_lanes=frozenset(closed),
        features=features,
        nearest_mile_marker=values.get("nearest_mile_marker"),
        label=label,
    )


def _check_spacing(waypoints: list[Waypoint], problems: _Problems) -> None:
    frame = LocalFrame(GeoPoint(waypoints[0].latitude_deg, waypoints[0].longitude_deg,
                                waypoints[0].altitude_m))
    prev = None
    for wp in waypoints:
        e, n, _ = frame.to_enu(wp.latitude_deg, wp.longitude_deg, wp.altitude_m)
        if prev is not None:
            gap = math.hypot(e - prev[1], n - prev[2])
            if gap < MIN_WAYPOINT_SPACING_M:
                problems.add(
                    f"is {gap:.2f} m from waypoint {prev[0].index} (minimum {MIN_WAYPOINT_SPACING_M} m)",
                    wp.index,
                )
        prev = (wp, e, n)


def _parse_document(doc: Any, file: str) -> Route:
    problems = _Problems(file)
    if not isinstance(doc, Mapping):
        problems.add(f"must be a mapping with name and waypoints, got {type(doc).__name__}")
        problems.raise_if_any()
    for key in doc:
        if key not in _ROUTE_KEYS:
            problems.add(f"unknown key {key!r} (allowed: {', '.join(sorted(_ROUTE_KEYS))})")
    name = doc.get("name")
    if name is None:
        problems.add("missing route name (key 'name')")
    elif not isinstance(name, str) or not _ROUTE_NAME.match(name):
        problems.add(f"route name {name!r} must be text of letters, digits, '_', '.', '-'")
    description = doc.get("description", "")
    if not isinstance(description, str):
        problems.add(f"description {description!r} is not text")
        description = ""
    defaults = doc.get("defaults", {}) or {}
    if not isinstance(defaults, Mapping):
        problems.add(f"defaults must be a mapping of waypoint keys, got {type(defaults).__name__}")
        defaults = {}
    else:
        for key in defaults:
            if not isinstance(key, str) or key not in _WAYPOINT_KEYS:
                problems.add(f"defaults: {key}: {_unknown_key_reason(str(key))}")
        defaults = {k: v for k, v in defaults.items() if k in _WAYPOINT_KEYS}
    raw_waypoints = doc.get("waypoints")
    if raw_waypoints is None:
        problems.add("missing waypoints (key 'waypoints')")
        problems.raise_if_any()
    if not isinstance(raw_waypoints, list):
        problems.add(f"waypoints must be a list, got {type(raw_waypoints).__name__}")
        problems.raise_if_any()
    if len(raw_waypoints) < 2:
        problems.add(f"a route needs at least 2 waypoints, got {len(raw_waypoints)}")
    waypoints = [_parse_waypoint(raw, defaults, i, problems) for i, raw in enumerate(raw_waypoints)]
    good = [w for w in waypoints if w is not None]
    if len(good) == len(waypoints) and len(good) >= 2:
        _check_spacing(good, problems)
    problems.raise_if_any()
    try:
        return Route(name, good, description=description, source=file)
    except RouteError as exc:  # geometry the checks above did not foresee
        raise RouteFileError(file, str(exc)) from exc


def load_route_text(text: str, source: str = "<text>") -> Route:
    """Parse and validate a route from YAML text; ``source`` names it in errors."""
    try:
        doc = yaml.load(text, Loader=SAFE_LOADER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise RouteFileError(source, f"{where}YAML syntax error: {problem}") from exc
    return _parse_document(doc, source)


_FILE_CACHE: dict[str, tuple[str, Route | RouteFileError]] = {}
_FILE_CACHE_LOCK = threading.Lock()


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RouteFileError(path, f"cannot read: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise RouteFileError(path, f"not UTF-8 text ({exc.reason})") from exc


def _fresh(error: RouteFileError) -> RouteFileError:
    """A new exception object equal to a cached one (raising one object twice would chain
    the tracebacks of every earlier raise)."""
    problems = [RouteFileError(p.file, p.reason, p.waypoint_index, p.key) for p in error.problems]
    first = problems[0] if problems else RouteFileError(error.file, error.reason, error.waypoint_index, error.key)
    first.problems = problems or [first]
    return first


def load_shared_route_file(path: str | Path) -> Route:
    """The one frozen :class:`Route` of this process for the file at ``path`` (see
    :meth:`Route.freeze`); raises :class:`RouteFileError` like :func:`load_route_file`.

    Route files are parsed once per process: the file is read on every call (cheap) and
    parsed again only when its text differs from the text parsed before, so an edited file
    is never served stale.  A rejected file's problems are cached the same way."""
    path = Path(path)
    text = _read_text(path)
    key = str(path.resolve())
    with _FILE_CACHE_LOCK:
        cached = _FILE_CACHE.get(key)
    if cached is None or cached[0] != text:
        try:
            result: Route | RouteFileError = load_route_text(text, str(path)).freeze()
        except RouteFileError as exc:
            result = exc
        cached = (text, result)
        with _FILE_CACHE_LOCK:
            _FILE_CACHE[key] = cached
    result = cached[1]
    if isinstance(result, RouteFileError):
        raise _fresh(result)
    return result


def clear_route_file_cache() -> None:
    """Forget every parsed route file (tests; a long-lived process after bulk edits)."""
    with _FILE_CACHE_LOCK:
        _FILE_CACHE.clear()


def load_route_file(path: str | Path) -> Route:
    """Load and validate one route file; raises :class:`RouteFileError` (all problems in
    its ``problems``).

    Returns a private (mutable) route; its geometry is shared with the process's one
    parse of the file (:func:`load_shared_route_file`)."""
    return load_shared_route_file(path).private_copy()


def route_files(directory: str | Path) -> list[Path]:
    """The route files of ``directory`` in load order (``*.yaml`` / ``*.yml``, by file name);
    a missing directory raises :class:`RouteError`."""
    directory = Path(directory)
    if not directory.is_dir():
        raise RouteError(f"route directory {directory} does not exist or is not a directory")
    return sorted(p for p in directory.iterdir() if p.is_file() and p.suffix in (".yaml", ".yml"))


def scan_route_directory(directory: str | Path) -> tuple[dict[str, Route], list[RouteFileError]]:
    """The frozen, process-shared routes of ``directory`` by name, and the problems of the
    rejected files (the rules of :func:`load_route_directory`)."""
    routes: dict[str, Route] = {}
    errors: list[RouteFileError] = []
    for path in route_files(directory):
        try:
            route = load_shared_route_file(path)
        except RouteFileError as exc:
            errors.extend(exc.problems)
            continue
        if route.name in routes:
            errors.append(RouteFileError(
                path, f"duplicate route name {route.name!r} (already used by {routes[route.name].source})"
            ))
            continue
        routes[route.name] = route
    return routes, errors


def load_route_directory(directory: str | Path) -> tuple[dict[str, Route], list[RouteFileError]]:
    """Load every ``*.yaml`` / ``*.yml`` file of ``directory`` (sorted by file name).

    Returns the routes by name and the problems of the rejected files; a rejected file
    does not stop the others.  A second file using a route name already loaded is
    rejected.  A missing directory raises :class:`RouteError`.

    The routes are private (mutable) copies over the process's one parse of each file;
    nodes use the shared :class:`~carma.environment.route.store.RouteStore` instead.
    """
    routes, errors = scan_route_directory(directory)
    return {name: route.private_copy() for name, route in routes.items()}, errors
