"""The road the speed harmonization server manages: positions along it and its speed limits.

Vehicles report WGS-84 latitude and longitude; the server needs their position along the
road (downtrack) and the speed limit there.  A :class:`Corridor` is built from a route file
(the same YAML the vehicles follow, ``data/routes``): its waypoints' latitude, longitude and
upper speed limit.  Positions are projected on a local tangent plane at the first waypoint
(equirectangular with the WGS-84 meridian and prime-vertical radii of curvature at that
point: over a few kilometres the error is centimetres, far below GNSS noise), then onto the polyline: downtrack = length of the earlier segments +
the projection onto the nearest segment, as the route worker does.

Only the route keys the server needs are read; the vehicle's route node validates the file
fully.  A file the server cannot use raises :class:`SpeedHarmonizationError` naming the
file, the waypoint and the key.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from carma.infrastructure.speed_harmonization.errors import SpeedHarmonizationError

__all__ = ["Corridor", "ROUTES_DIR", "load_corridor", "corridor_from_points"]

#: The shipped route files (``carma/data/routes``).
ROUTES_DIR = Path(__file__).resolve().parents[2] / "data" / "routes"

_WGS84_A_M = 6_378_137.0
_WGS84_E2 = 6.694_379_990_14e-3
_TO_MPS = {"mps": 1.0, "m/s": 1.0, "mph": 0.44704, "kph": 1.0 / 3.6, "km/h": 1.0 / 3.6}
_LIMIT_TEXT = re.compile(r"^\s*([0-9]+(?:\.[0-9]*)?)\s*(mps|m/s|mph|kph|km/h)\s*$")


@dataclass(frozen=True)
class Corridor:
    """A polyline in a local east/north frame with a speed limit per segment.

    ``limits_mps[i]`` applies from waypoint ``i`` to waypoint ``i + 1`` (the route file's
    convention: a waypoint's limit holds until the next waypoint).
    """

    name: str
    lat0_deg: float
    lon0_deg: float
    east_m: np.ndarray
    north_m: np.ndarray
    cum_m: np.ndarray
    limits_mps: np.ndarray

    @property
    def length_m(self) -> float:
        """Length of the corridor [m]."""
        return float(self.cum_m[-1])

    def _local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        phi = math.radians(self.lat0_deg)
        w2 = 1.0 - _WGS84_E2 * math.sin(phi) ** 2
        meridian_m = _WGS84_A_M * (1.0 - _WGS84_E2) / w2**1.5
        prime_vertical_m = _WGS84_A_M / math.sqrt(w2)
        east = math.radians(lon_deg - self.lon0_deg) * prime_vertical_m * math.cos(phi)
        north = math.radians(lat_deg - self.lat0_deg) * meridian_m
        return east, north

    def locate(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(downtrack_m, distance_from_line_m) of a WGS-84 position."""
        x, y = self._local(lat_deg, lon_deg)
        e0, n0 = self.east_m[:-1], self.north_m[:-1]
        de, dn = np.diff(self.east_m), np.diff(self.north_m)
        seg = np.diff(self.cum_m)
        t = np.clip(((x - e0) * de + (y - n0) * dn) / (seg * seg), 0.0, 1.0)
        dist = np.hypot(e0 + t * de - x, n0 + t * dn - y)
        i = int(np.argmin(dist))
        along = float(self.cum_m[i] + t[i] * seg[i])
        if i == 0 and t[0] == 0.0:  # before the start: extend the first segment backwards
            along = float(((x - e0[0]) * de[0] + (y - n0[0]) * dn[0]) / seg[0])
        return along, float(dist[i])

    def speed_limit_at(self, downtrack_m: float) -> float:
        """The speed limit at ``downtrack_m`` [m/s] (the first/last segment's outside the line)."""
        i = int(np.searchsorted(self.cum_m, downtrack_m, side="right")) - 1
        return float(self.limits_mps[min(max(i, 0), len(self.limits_mps) - 1)])


def corridor_from_points(name: str, points: list[tuple[float, float, float]]) -> Corridor:
    """A corridor through ``points`` = [(lat_deg, lon_deg, speed_limit_mps), ...]."""
    if len(points) < 2:
        raise SpeedHarmonizationError(f"corridor {name}: needs at least 2 waypoints, got {len(points)}")
    lat0, lon0 = points[0][0], points[0][1]
    probe = Corridor(name, lat0, lon0, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(1))
    east, north = np.array([probe._local(p[0], p[1]) for p in points]).T
    seg = np.hypot(np.diff(east), np.diff(north))
    if np.any(seg < 0.5):
        i = int(np.argmax(seg < 0.5))
        raise SpeedHarmonizationError(f"corridor {name}: waypoints {i} and {i + 1} are less than 0.5 m apart")
    limits = np.array([p[2] for p in points[:-1]], dtype=float)
    if not np.all(np.isfinite(limits)) or np.any(limits <= 0.0):
        raise SpeedHarmonizationError(f"corridor {name}: every speed limit must be finite and > 0")
    return Corridor(name, lat0, lon0, east, north, np.concatenate([[0.0], np.cumsum(seg)]), limits)


def _limit_mps(waypoint: dict[str, Any], where: str) -> float:
    for unit, factor in _TO_MPS.items():
        key = f"upper_speed_limit_{unit}"
        if key in waypoint:
            value = waypoint[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SpeedHarmonizationError(f"{where}: key {key!r}: expected a number, got {value!r}")
            return float(value) * factor
    text = waypoint.get("upper_speed_limit")
    if isinstance(text, str):
        match = _LIMIT_TEXT.match(text)
        if match:
            return float(match.group(1)) * _TO_MPS[match.group(2)]
    raise SpeedHarmonizationError(f"{where}: no upper speed limit with a unit "
                                  "(upper_speed_limit_mph / _mps / _kph or 'N mph')")


def load_corridor(route: str | Path) -> Corridor:
    """The corridor of a route file: a name in the shipped routes or a path."""
    path = Path(route)
    if path.suffix not in (".yaml", ".yml"):
        path = ROUTES_DIR / f"{route}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in ROUTES_DIR.glob("*.yaml")))
        raise SpeedHarmonizationError(f"speed harmonization: no route file {route!r} (shipped: {known})")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise SpeedHarmonizationError(f"{path}: not YAML: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("waypoints"), list):
        raise SpeedHarmonizationError(f"{path}: expected a mapping with a 'waypoints' list")
    defaults = doc.get("defaults") or {}
    points = []
    for i, raw in enumerate(doc["waypoints"]):
        where = f"{path}: waypoint {i}"
        if not isinstance(raw, dict):
            raise SpeedHarmonizationError(f"{where}: expected a mapping")
        wp = {**defaults, **raw}
        try:
            lat, lon = float(wp["latitude"]), float(wp["longitude"])
        except (KeyError, TypeError, ValueError):
            raise SpeedHarmonizationError(f"{where}: needs numeric 'latitude' and 'longitude'") from None
        points.append((lat, lon, _limit_mps(wp, where) if i < len(doc["waypoints"]) - 1 else 1.0))
    return corridor_from_points(str(doc.get("name") or path.stem), points)
