"""The static scene the observer's bird's-eye view draws under the moving vehicles.

``/sim/world_state`` carries every vehicle's position, ``/sim/signals`` every signal
group's state, but neither carries the road itself.  :func:`scene_document` turns a road
(lanes laid out along a geodetic reference line) and the fixed radio nodes (RSUs) into one
JSON document, served at ``/scene.json`` beside the pages: lane outlines and centre lines as
WGS-84 polylines, each signal group's stop line across its lanes, and the RSUs with the
applications they run.

The road is taken by shape, not imported: anything with the attributes of
:class:`carma.sim.roads.Road` (``name``, ``length_m``, ``lane_width_m``, ``lanes`` with
``index``/``start_m``/``end_m``/``ramp_offset_m``, ``lane_center_offset_m(lanes, s)``,
``to_geodetic(s, d)``, ``signals``) will do; ``ui`` sits beside the simulation and never
imports it (the command line, which may import anything, hands the road over).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

__all__ = ["RsuSpec", "scene_document", "scene_json"]

#: Decimal places of the coordinates sent (1e-7 degree is about 1 cm).
_DIGITS = 7
#: At most this many points per lane polyline (a long road is sampled more coarsely).
_MAX_POINTS = 600
#: Never sample more finely than this [m].
_MIN_SPACING_M = 5.0


@dataclass(frozen=True)
class RsuSpec:
    """A fixed radio node where the road says: ``downtrack_m`` along the reference line,
    ``offset_m`` to its left, and the names of the applications it runs."""

    id: str
    downtrack_m: float
    offset_m: float = 0.0
    apps: tuple[str, ...] = ()


def _points(lat: np.ndarray, lon: np.ndarray) -> list[list[float]]:
    return [[round(float(a), _DIGITS), round(float(b), _DIGITS)] for a, b in zip(lat, lon)]


def _samples(start_m: float, end_m: float, spacing_m: float) -> np.ndarray:
    n = max(2, int(np.ceil((end_m - start_m) / spacing_m)) + 1)
    return np.linspace(start_m, end_m, n)


def scene_document(road: Any, rsus: Iterable[RsuSpec] = (), *, title: str = "") -> dict[str, Any]:
    """The scene of ``road`` and ``rsus`` as a JSON-ready dict (see the module docstring).

    ``lanes``: per lane its index (0 = rightmost), its speed limit at its start, whether it
    starts as a ramp, and its ``left``, ``right`` and ``centre`` polylines ``[[lat, lon], ...]``;
    ``signals``: per signal group its intersection, group id, lanes and ``stop_line`` (two
    points across its lanes); ``rsus``: id, position and applications."""
    length = float(road.length_m)
    if not np.isfinite(length) or length <= 0.0:
        raise ValueError(f"scene: road {getattr(road, 'name', '?')!r} has no length ({length!r} m)")
    width = float(road.lane_width_m)
    spacing = max(_MIN_SPACING_M, length / (_MAX_POINTS - 1))
    lanes = []
    for lane in road.lanes:
        s = _samples(float(lane.start_m), float(lane.end_m), spacing)
        index = np.full(s.shape, int(lane.index))
        centre = np.asarray(road.lane_center_offset_m(index, s), dtype=float)
        polylines = {}
        for key, d in (("right", centre - width / 2.0), ("left", centre + width / 2.0), ("centre", centre)):
            lat, lon, _ = road.to_geodetic(s, d)
            polylines[key] = _points(np.atleast_1d(lat), np.atleast_1d(lon))
        limit = getattr(lane, "speed_limit_mps", float("nan"))
        lanes.append({"index": int(lane.index), "start_m": round(float(lane.start_m), 2),
                      "end_m": round(float(lane.end_m), 2), "ramp": float(getattr(lane, "ramp_offset_m", 0.0)) > 0.0,
                      "speed_limit_mps": round(float(limit), 3) if np.isfinite(limit) else None, **polylines})
    signals = []
    for plan in getattr(road, "signals", ()) or ():
        for group in plan.groups:
            group_lanes = sorted(int(k) for k in group.lanes) or [ln.index for ln in road.lanes]
            s = np.full(2, float(group.stop_line_m))
            ends = np.array([group_lanes[0], group_lanes[-1]])
            centre = np.asarray(road.lane_center_offset_m(ends, s), dtype=float)
            lat, lon, _ = road.to_geodetic(s, centre + np.array([-width / 2.0, width / 2.0]))
            signals.append({"intersection_id": int(plan.intersection_id), "name": str(plan.name),
                            "group_id": int(group.group_id), "lanes": group_lanes,
                            "stop_line_m": round(float(group.stop_line_m), 2),
                            "stop_line": _points(np.atleast_1d(lat), np.atleast_1d(lon))})
    out_rsus = []
    for rsu in rsus:
        lat, lon, _ = road.to_geodetic(np.array([float(rsu.downtrack_m)]), np.array([float(rsu.offset_m)]))
        (point,) = _points(np.atleast_1d(lat), np.atleast_1d(lon))
        out_rsus.append({"id": rsu.id, "latitude_deg": point[0], "longitude_deg": point[1],
                         "downtrack_m": float(rsu.downtrack_m), "apps": list(rsu.apps)})
    origin_lat, origin_lon, _ = road.to_geodetic(np.array([0.0]), np.array([0.0]))
    return {"road": str(road.name), "title": title or str(road.name),
            "description": str(getattr(road, "description", "") or ""),
            "length_m": round(length, 2), "lane_width_m": width,
            "origin": _points(np.atleast_1d(origin_lat), np.atleast_1d(origin_lon))[0],
            "lanes": lanes, "signals": signals, "rsus": out_rsus}


def scene_json(road: Any, rsus: Iterable[RsuSpec] = (), *, title: str = "") -> bytes:
    """:func:`scene_document` encoded (compact UTF-8 JSON), as ``/scene.json`` serves it."""
    return json.dumps(scene_document(road, rsus, title=title), separators=(",", ":")).encode("utf-8")
