"""Ramp merge metrics, measured from the world's topics.

:class:`MergeMetrics` follows every CARMA vehicle that starts in a ramp lane (a lane of the
road that ends before the road does: an on-ramp and its acceleration lane; the scenario says
which lane each vehicle starts in) and reports, per merge,

* ``vehicle``;
* ``success``: the vehicle reached a mainline lane before its lane ended and was in no
  collision;
* ``time_s``: when it was first in the mainline lane (simulated seconds from the start of
  the run), None when it never was; ``lane_change_started_s`` when the lane change began;
* ``min_time_to_collision_s``: the smallest time to collision between the merging vehicle
  and its neighbours -- the nearest vehicle ahead and behind in its own lane and, from the
  start of the lane change, in the lane it changes into -- from the start of the lane
  change until ``after_merge_s`` after the merge (only closing pairs count; None when no
  pair closed in);
* ``held_s``: time it spent stopped (below ``stop_speed_mps``) in the ramp lane, e.g. at
  a ramp meter;
* ``joined_platoon``: whether its platooning plug-in became a follower after the merge
  (from the platooning report, :mod:`carma.report.platoon`; False without platooning).

Inputs: ``/sim/world_state`` (lane, downtrack, speed, length of every vehicle) and
``/sim/events`` (lane changes, collisions), as for :mod:`carma.report.signal`, so a
recording gives the same figures.  The ramp meters' own counters and session events
(:class:`carma.infrastructure.ramp_meter.RampMeterNode`) are added under ``ramp_meters``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from carma import msgs
from carma.core import Node
from carma.msgs import carma_msgs

__all__ = ["MergeMetrics", "MergeRecord", "ramp_lanes"]

KIND_CARMA = 2  # carma.sim.vehicles: the world-state kind code of CARMA vehicles


def ramp_lanes(road: Any) -> dict[int, float]:
    """Lane index -> where it ends, for every lane of ``road`` that ends before the road does."""
    return {ln.index: float(ln.end_m) for ln in road.lanes if ln.end_m < road.length_m - 1.0}


@dataclass
class MergeRecord:
    vehicle: str
    ramp_lane: int
    lane_end_m: float
    success: bool = False
    merged_s: float | None = None
    lane_change_started_s: float | None = None
    min_ttc_s: float = math.inf
    held_s: float = 0.0
    collided: bool = False
    joined_platoon: bool = False
    failed: str = ""

    def summary(self, origin_s: float) -> dict[str, Any]:
        def rel(t: float | None) -> float | None:
            return None if t is None else round(t - origin_s, 3)

        return {"vehicle": self.vehicle, "success": self.success and not self.collided,
                "time_s": rel(self.merged_s), "lane_change_started_s": rel(self.lane_change_started_s),
                "min_time_to_collision_s": None if not math.isfinite(self.min_ttc_s) else round(self.min_ttc_s, 3),
                "held_s": round(self.held_s, 3), "joined_platoon": self.joined_platoon,
                **({"failed": self.failed} if self.failed else {})}


class _MergeMetricsNode(Node):
    def on_configure(self) -> None:
        owner: MergeMetrics = self.params["owner"]
        self.create_subscription(carma_msgs.SimWorldState, "/sim/world_state", owner.on_world_state)
        self.create_subscription(carma_msgs.SimEvent, "/sim/events", owner.on_event)


@dataclass
class MergeMetrics:
    """See the module docstring.  ``lanes``: :func:`ramp_lanes` of the road; ``vehicles``: the
    CARMA vehicles that start in one of them (their scenario lane), with that lane."""

    lanes: dict[int, float]
    vehicles: dict[str, int] = field(default_factory=dict)
    after_merge_s: float = 5.0
    stop_speed_mps: float = 0.5
    name: str = "merges"
    time_origin_s: float = 0.0
    _records: dict[str, MergeRecord] = field(default_factory=dict)
    _seen: set[str] = field(default_factory=set)
    _last_stamp_s: float | None = None
    _changing_to: dict[str, int] = field(default_factory=dict)
    _ctx: Any = None

    def attach(self, ctx: Any) -> None:
        self._ctx = ctx
        ctx.add_node(_MergeMetricsNode, "merges", "/report", {"owner": self})

    # ------------------------------------------------------------------ inputs
    def on_world_state(self, msg: Any) -> None:
        t = msgs.to_seconds(msg.header.stamp)
        dt = 0.0 if self._last_stamp_s is None else max(t - self._last_stamp_s, 0.0)
        self._last_stamp_s = t
        kinds = np.asarray(msg.kinds)
        s = np.asarray(msg.downtrack_m, dtype=float)
        vehicles = msg.vehicles
        lanes = np.array([int(v.lane_index) for v in vehicles], dtype=int)
        speeds = np.array([float(v.speed_mps) for v in vehicles], dtype=float)
        lengths = np.array([float(v.length_m) for v in vehicles], dtype=float)
        for k, v in enumerate(vehicles):
            if k >= len(kinds) or int(kinds[k]) != KIND_CARMA:
                continue
            vid = v.vehicle_id
            rec = self._records.get(vid)
            if rec is None:
                if vid in self._seen:
                    continue
                self._seen.add(vid)
                if vid not in self.vehicles or self.vehicles[vid] not in self.lanes:
                    continue
                # the lane as the vehicle reports it (numbered from the rightmost lane present)
                rec = self._records[vid] = MergeRecord(vid, int(v.lane_index), self.lanes[self.vehicles[vid]])
            lane = int(lanes[k])
            if rec.merged_s is None:
                if lane == rec.ramp_lane:
                    if speeds[k] < self.stop_speed_mps:
                        rec.held_s += dt
                elif lane >= 0:
                    rec.merged_s = t
                    rec.success = float(s[k]) <= rec.lane_end_m + 1.0
                    self._changing_to.pop(vid, None)
            watching = rec.lane_change_started_s is not None or rec.merged_s is not None
            if watching and (rec.merged_s is None or t <= rec.merged_s + self.after_merge_s):
                watch = {lane}
                if vid in self._changing_to:
                    watch.add(self._changing_to[vid])
                for watched in watch:
                    rec.min_ttc_s = min(rec.min_ttc_s, float(_lane_ttc(k, watched, s, lanes, speeds, lengths)))

    def on_event(self, msg: Any) -> None:
        ids = list(msg.vehicle_ids)
        if msg.kind_name == "collision":
            for vid in ids:
                if vid in self._records:
                    self._records[vid].collided = True
        elif msg.kind_name == "lane_change_started" and ids and ids[0] in self._records:
            rec = self._records[ids[0]]
            if rec.lane_change_started_s is None and rec.merged_s is None:
                rec.lane_change_started_s = msgs.to_seconds(msg.header.stamp)
            self._changing_to[ids[0]] = rec.ramp_lane + 1

    # ------------------------------------------------------------------ output
    def finish(self) -> dict[str, Any]:
        out: dict[str, Any] = {"merges": [r.summary(self.time_origin_s) for r in self._records.values()]}
        meters = {}
        for fqn, node in list(getattr(self._ctx, "nodes", {}).items()):
            if fqn.endswith("/ramp_meter") and callable(getattr(node, "report", None)):
                meter = node.report()
                for event in meter.get("events", []):
                    event["t_s"] = round(event["t_s"] - self.time_origin_s, 3)
                meters[fqn.strip("/").split("/")[0]] = meter
        if meters:
            out["ramp_meters"] = meters
        return out

    def merge_into(self, report: dict[str, Any], result: dict[str, Any]) -> None:
        """Top-level ``merges`` (and ``ramp_meters``) and each vehicle's ``merge``; ``joined_platoon``
        from the vehicle's platooning report (run after the platoon metrics merged theirs)."""
        merges = result.get("merges", [])
        for m in merges:
            v = report["vehicles"].setdefault(m["vehicle"], {})
            states = (v.get("platooning") or {}).get("time_in_state_s") or {}
            follower_s = sum(t for state, t in states.items() if str(state).lower() == "follower")
            m["joined_platoon"] = bool(follower_s > 0.0 and m.get("time_s") is not None)
            v["merge"] = {k: val for k, val in m.items() if k != "vehicle"}
        report["merges"] = merges
        if result.get("ramp_meters"):
            report["ramp_meters"] = result["ramp_meters"]


def _lane_ttc(k: int, lane: int, s: np.ndarray, lanes: np.ndarray, speeds: np.ndarray, lengths: np.ndarray) -> float:
    """Smallest time to collision of vehicle ``k`` with the nearest vehicle ahead and behind in ``lane``."""
    others = np.flatnonzero((lanes == lane) & (np.arange(len(s)) != k))
    if not len(others):
        return math.inf
    best = math.inf
    ds = s[others] - s[k]
    ahead = others[ds > 0.0]
    if len(ahead):
        j = ahead[int(np.argmin(s[ahead]))]
        gap = s[j] - lengths[j] - s[k]
        closing = speeds[k] - speeds[j]
        if closing > 1e-6:
            best = min(best, max(gap, 0.0) / closing)
    behind = others[ds <= 0.0]
    if len(behind):
        j = behind[int(np.argmax(s[behind]))]
        gap = s[k] - lengths[k] - s[j]
        closing = speeds[j] - speeds[k]
        if closing > 1e-6:
            best = min(best, max(gap, 0.0) / closing)
    return best
