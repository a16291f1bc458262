"""Builders shared by the route tests (not a test module)."""

from __future__ import annotations

import copy
import math

import yaml

from carma.environment.geometry import GeoPoint, LocalFrame

ORIGIN = GeoPoint(38.9500, -77.1500, 80.0)
FRAME = LocalFrame(ORIGIN)


def waypoint(east_m: float, north_m: float, **extra) -> dict:
    lat, lon, _ = FRAME.to_geodetic(east_m, north_m, 0.0)
    wp = {"latitude": round(float(lat), 10), "longitude": round(float(lon), 10)}
    wp.update(extra)
    return wp


def document(points=((0.0, 0.0), (100.0, 0.0), (200.0, 0.0)), name="test_route", **defaults) -> dict:
    base = {
        "altitude_m": 80.0,
        "upper_speed_limit_mph": 50,
        "lane_count": 2,
        "lane_width_m": 3.7,
        "min_crosstrack_m": -4.0,
        "max_crosstrack_m": 4.0,
        "road_type": "freeway",
    }
    base.update(defaults)
    return {"name": name, "description": "test", "defaults": base,
            "waypoints": [waypoint(e, n) for e, n in points]}


def flat_document(points=((0.0, 0.0), (100.0, 0.0), (200.0, 0.0)), name="test_route") -> dict:
    """Like :func:`document` but with every key on every waypoint (no defaults)."""
    doc = document(points, name)
    defaults = doc.pop("defaults")
    doc["waypoints"] = [dict(copy.deepcopy(defaults), **wp) for wp in doc["waypoints"]]
    return doc


def dump(doc) -> str:
    return yaml.safe_dump(doc, sort_keys=False)


def l_route_points(leg_m=100.0):
    return ((0.0, 0.0), (leg_m, 0.0), (leg_m, leg_m))


def arc_points(radius_m: float, turn_deg: float, spacing_m: float, lead_m: float = 100.0):
    """Straight lead-in east, then a left arc; waypoints on the arc every ``spacing_m``."""
    pts = [(0.0, 0.0), (lead_m, 0.0)]
    n = max(1, int(round(math.radians(turn_deg) * radius_m / spacing_m)))
    for k in range(1, n + 1):
        a = math.radians(turn_deg) * k / n
        pts.append((lead_m + radius_m * math.sin(a), radius_m * (1 - math.cos(a))))
    return tuple(pts)
