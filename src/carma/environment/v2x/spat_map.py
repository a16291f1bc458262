"""SPAT and MAP: raw J2735 values (the JSON form) <-> the platform's SI messages.

Decoding (:func:`spat_from_raw`, :func:`map_from_raw`) is what the Message node's inbound
table uses; encoding (:func:`spat_to_raw`, :func:`map_to_raw`) is what an RSU's signal
controller broadcasts.  The same conventions as :mod:`.convert`: an "unavailable" code
becomes an explicit ``*_known = False``; a value that cannot be represented raises
:class:`ConversionError`.  Raw units: TimeMark 0.1 s within the hour, MAP node offsets
1 cm, elevation 0.1 m.
"""

from __future__ import annotations

from typing import Any

from carma.environment.v2x.convert import (
    ELEVATION_UNAVAILABLE,
    MINUTE_OF_YEAR_INVALID,
    TIME_MARK_UNAVAILABLE,
    clamp_code,
    require_finite,
)
from carma.environment.v2x.errors import ConversionError
from carma.msgs import carma_msgs, stamp

__all__ = ["MOVEMENT_PHASE_STATES", "map_from_raw", "map_to_raw", "spat_from_raw", "spat_to_raw", "time_mark"]

# ------------------------------------------------------------------ decoding


def _time_mark(raw: dict[str, Any], key: str) -> tuple[float, bool]:
    value = raw.get(key)
    if value is None or value == TIME_MARK_UNAVAILABLE:
        return 0.0, False
    return value * 0.1, True


def spat_from_raw(value: dict[str, Any], stamp_s: float) -> Any:
    """A SPAT value -> ``carma_msgs.Spat`` (first movement event of each signal group)."""
    try:
        msg = carma_msgs.Spat()
        msg.header.stamp = stamp(stamp_s)
        for raw in value["intersections"]:
            inter = carma_msgs.SpatIntersection()
            inter.intersection_id = raw["id"]["id"]
            inter.region = raw["id"].get("region", 0)
            inter.revision = raw["revision"]
            moy = raw.get("moy")
            inter.minute_of_year_known = moy is not None and moy != MINUTE_OF_YEAR_INVALID
            inter.minute_of_year = moy if inter.minute_of_year_known else 0
            ts = raw.get("timeStamp")
            inter.timestamp_known = ts is not None and ts < 60000
            inter.timestamp_ms = ts if inter.timestamp_known else 0
            for state in raw["states"]:
                signal = carma_msgs.SpatSignal()
                signal.signal_group = state["signalGroup"]
                event = state["state-time-speed"][0]
                signal.event_state = event["eventState"]
                timing = event.get("timing", {})
                signal.min_end_s, signal.min_end_known = _time_mark(timing, "minEndTime")
                signal.max_end_s, signal.max_end_known = _time_mark(timing, "maxEndTime")
                signal.likely_end_s, signal.likely_end_known = _time_mark(timing, "likelyTime")
                inter.signals.append(signal)
            msg.intersections.append(inter)
    except (KeyError, TypeError, IndexError) as exc:
        raise ConversionError(f"SPAT value lacks a field: {exc}") from exc
    return msg


_NODE_SCALE_M = 0.01


def map_from_raw(value: dict[str, Any], stamp_s: float) -> Any:
    """A MapData value -> ``carma_msgs.Map`` (XY node lanes; computed lanes are skipped)."""
    import numpy as np

    try:
        msg = carma_msgs.Map()
        msg.header.stamp = stamp(stamp_s)
        for raw in value.get("intersections", []):
            inter = carma_msgs.MapIntersection()
            inter.intersection_id = raw["id"]["id"]
            inter.region = raw["id"].get("region", 0)
            inter.revision = raw["revision"]
            ref = raw["refPoint"]
            inter.ref_latitude_deg = ref["lat"] * 1e-7
            inter.ref_longitude_deg = ref["long"] * 1e-7
            elevation = ref.get("elevation", ELEVATION_UNAVAILABLE)
            inter.ref_elevation_known = elevation != ELEVATION_UNAVAILABLE
            inter.ref_elevation_m = elevation * 0.1 if inter.ref_elevation_known else 0.0
            inter.lane_width_m = raw.get("laneWidth", 0) * 0.01
            for lane_raw in raw["laneSet"]:
                nodes = lane_raw["nodeList"].get("nodes")
                if nodes is None:
                    continue
                lane = carma_msgs.MapLane()
                lane.lane_id = lane_raw["laneID"]
                lane.ingress_approach = lane_raw.get("ingressApproach", 0)
                lane.egress_approach = lane_raw.get("egressApproach", 0)
                lane.is_vehicle_lane = "vehicle" in lane_raw["laneAttributes"]["laneType"]
                xs, ys = [], []
                x = y = 0.0
                for node in nodes:
                    (kind, delta), = node["delta"].items()
                    if kind.startswith("node-XY"):
                        x += delta["x"] * _NODE_SCALE_M
                        y += delta["y"] * _NODE_SCALE_M
                        xs.append(x)
                        ys.append(y)
                lane.x_m = np.array(xs, dtype=np.float64)
                lane.y_m = np.array(ys, dtype=np.float64)
                connections = lane_raw.get("connectsTo", [])
                lane.connecting_lanes = np.array([c["connectingLane"]["lane"] for c in connections], dtype=np.uint8)
                lane.signal_groups = np.array([c.get("signalGroup", 0) for c in connections], dtype=np.uint8)
                inter.lanes.append(lane)
            msg.intersections.append(inter)
    except (KeyError, TypeError) as exc:
        raise ConversionError(f"MAP value lacks a field: {exc}") from exc
    return msg


# ------------------------------------------------------------------ encoding

#: J2735 MovementPhaseState names by number (the enumeration's values, 0..9).
MOVEMENT_PHASE_STATES = [
    "unavailable", "dark", "stop-Then-Proceed", "stop-And-Remain", "pre-Movement",
    "permissive-Movement-Allowed", "protected-Movement-Allowed", "permissive-clearance",
    "protected-clearance", "caution-Conflicting-Traffic",
]

#: TimeMark: tenths of a second after the start of the UTC hour; 36000 is a leap second.
_TIME_MARK_MAX = 36000


def time_mark(seconds_of_hour: float) -> int:
    """A TimeMark (0.1 s units in the hour) for ``seconds_of_hour`` (rounded, 0..36000)."""
    value = require_finite(seconds_of_hour, "TimeMark seconds")
    return clamp_code(round(value * 10.0) % 36000 if value >= 0.0 else 0, 0, _TIME_MARK_MAX)


def _time_mark_out(seconds: float, known: bool) -> int:
    return time_mark(seconds) if known else TIME_MARK_UNAVAILABLE


def spat_to_raw(msg: Any) -> dict[str, Any]:
    """``carma_msgs.Spat`` -> a SPAT value (one movement event per signal group).

    The inverse of :func:`spat_from_raw`: ``event_state`` must be a MovementPhaseState
    name; unknown times become TimeMark 36001 (the minimum end time is mandatory)."""
    if not msg.intersections:
        raise ConversionError("SPAT needs at least one intersection")
    intersections = []
    for inter in msg.intersections:
        if not inter.signals:
            raise ConversionError(f"SPAT intersection {inter.intersection_id}: no signal groups")
        states = []
        for signal in inter.signals:
            if signal.event_state not in MOVEMENT_PHASE_STATES:
                raise ConversionError(f"SPAT intersection {inter.intersection_id} group {signal.signal_group}: "
                                      f"event_state {signal.event_state!r} is not a MovementPhaseState name")
            timing: dict[str, Any] = {"minEndTime": _time_mark_out(signal.min_end_s, signal.min_end_known)}
            if signal.max_end_known:
                timing["maxEndTime"] = time_mark(signal.max_end_s)
            if signal.likely_end_known:
                timing["likelyTime"] = time_mark(signal.likely_end_s)
            states.append({"signalGroup": int(signal.signal_group),
                           "state-time-speed": [{"eventState": signal.event_state, "timing": timing}]})
        raw: dict[str, Any] = {"id": {"id": int(inter.intersection_id)}, "revision": int(inter.revision) % 128,
                               "status": {"value": "0000", "length": 16}}
        if inter.region:
            raw["id"]["region"] = int(inter.region)
        if inter.minute_of_year_known:
            raw["moy"] = clamp_code(int(inter.minute_of_year), 0, MINUTE_OF_YEAR_INVALID - 1)
        if inter.timestamp_known:
            raw["timeStamp"] = clamp_code(int(inter.timestamp_ms), 0, 59999)
        raw["states"] = states
        intersections.append(raw)
    return {"intersections": intersections}


def _node_xy(dx_m: float, dy_m: float) -> dict[str, Any]:
    """The smallest NodeOffsetPointXY choice holding ``(dx, dy)`` (cm units)."""
    x, y = round(require_finite(dx_m, "MAP node x") / _NODE_SCALE_M), round(require_finite(dy_m, "MAP node y") / _NODE_SCALE_M)
    for name, bits in (("node-XY1", 10), ("node-XY2", 11), ("node-XY3", 12), ("node-XY4", 13),
                       ("node-XY5", 14), ("node-XY6", 16)):
        lim = 1 << (bits - 1)
        if -lim <= x < lim and -lim <= y < lim:
            return {name: {"x": x, "y": y}}
    raise ConversionError(f"MAP node offset ({dx_m:.2f}, {dy_m:.2f}) m is beyond 327.67 m")


def map_to_raw(msg: Any, msg_issue_revision: int = 0) -> dict[str, Any]:
    """``carma_msgs.Map`` -> a MapData value (XY node lanes).

    The inverse of :func:`map_from_raw`: each lane's ``x_m``/``y_m`` are its node points
    in metres east/north of the intersection's reference point (at least two); the
    offsets go out relative to the previous node, each in the smallest node-XY form."""
    intersections = []
    for inter in msg.intersections:
        lanes = []
        for lane in inter.lanes:
            xs, ys = list(lane.x_m), list(lane.y_m)
            if len(xs) < 2 or len(xs) != len(ys) or len(xs) > 63:
                raise ConversionError(f"MAP intersection {inter.intersection_id} lane {lane.lane_id}: "
                                      f"needs 2..63 node points, got {len(xs)} x / {len(ys)} y")
            nodes, px, py = [], 0.0, 0.0
            for x, y in zip(xs, ys):
                nodes.append({"delta": _node_xy(x - px, y - py)})
                px, py = x, y
            ingress = bool(lane.ingress_approach)
            raw_lane: dict[str, Any] = {"laneID": int(lane.lane_id)}
            if lane.ingress_approach:
                raw_lane["ingressApproach"] = int(lane.ingress_approach)
            if lane.egress_approach:
                raw_lane["egressApproach"] = int(lane.egress_approach)
            raw_lane["laneAttributes"] = {
                "directionalUse": {"value": "80" if ingress else "40", "length": 2},
                "sharedWith": {"value": "0000", "length": 10},
                "laneType": {"vehicle": {"value": "00", "length": 8}} if lane.is_vehicle_lane
                else {"striping": {"value": "0000", "length": 16}},
            }
            raw_lane["nodeList"] = {"nodes": nodes}
            connections = []
            groups = list(lane.signal_groups)
            for k, target in enumerate(lane.connecting_lanes):
                conn: dict[str, Any] = {"connectingLane": {"lane": int(target)}}
                if k < len(groups) and groups[k]:
                    conn["signalGroup"] = int(groups[k])
                connections.append(conn)
            if connections:
                raw_lane["connectsTo"] = connections
            lanes.append(raw_lane)
        if not lanes:
            raise ConversionError(f"MAP intersection {inter.intersection_id}: no lanes")
        raw: dict[str, Any] = {"id": {"id": int(inter.intersection_id)}, "revision": int(inter.revision) % 128}
        if inter.region:
            raw["id"]["region"] = int(inter.region)
        ref: dict[str, Any] = {"lat": clamp_code(round(require_finite(inter.ref_latitude_deg, "MAP latitude") * 1e7),
                                             -900000000, 900000000),
                               "long": clamp_code(round(require_finite(inter.ref_longitude_deg, "MAP longitude") * 1e7),
                                              -1799999999, 1800000000)}
        if inter.ref_elevation_known:
            ref["elevation"] = clamp_code(round(inter.ref_elevation_m * 10.0), -4095, 61439)
        raw["refPoint"] = ref
        if inter.lane_width_m > 0.0:
            raw["laneWidth"] = clamp_code(round(inter.lane_width_m / _NODE_SCALE_M), 0, 32767)
        raw["laneSet"] = lanes
        intersections.append(raw)
    if not intersections:
        raise ConversionError("MAP needs at least one intersection")
    return {"msgIssueRevision": int(msg_issue_revision) % 128, "intersections": intersections}
