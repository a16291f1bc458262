"""Signalized intersection metrics, measured from the world's topics.

:class:`SignalMetrics` follows every named (non-traffic) vehicle -- CARMA vehicles and
named human-driven ones -- through each signal approach it drives: from ``approach_m``
before a stop line to the stop line, in a lane the signal group controls.  Per approach
(vehicle x intersection x signal group) it reports

* ``stops``: how often the vehicle came to a standstill (speed below ``stop_speed_mps``
  after moving faster than ``moving_speed_mps``), for the signal or for a queue;
* ``time_stopped_s``: the time spent below ``stop_speed_mps`` on the approach;
* ``red_violations``: stop-line crossings on red (the world's ``red_violation`` events);
* ``passed``: whether the vehicle crossed the stop line during the run.

It also counts every red violation in the world (``red_violations_total``, traffic
included) and lists the first ones.  Inputs: ``/sim/signals`` (stop lines, lanes),
``/sim/world_state`` (downtrack, lane, speed of every vehicle) and ``/sim/events``; no
ground truth beyond what those topics carry, so a recording gives the same figures.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from carma import msgs
from carma.core import Node
from carma.msgs import carma_msgs

__all__ = ["ApproachRecord", "SignalMetrics"]

KIND_TRAFFIC = 0  # carma.sim.vehicles.KIND_TRAFFIC (the world-state kind code of anonymous traffic)
MAX_LISTED = 20


@dataclass
class ApproachRecord:
    vehicle: str
    intersection_id: int
    group_id: int
    stops: int = 0
    time_stopped_s: float = 0.0
    red_violations: int = 0
    passed: bool = False
    entered_s: float | None = None
    stopped: bool = False
    last_s: float | None = None

    def summary(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle, "intersection_id": self.intersection_id, "group_id": self.group_id,
                "stops": self.stops, "time_stopped_s": round(self.time_stopped_s, 3),
                "red_violations": self.red_violations, "passed": self.passed}


class _SignalMetricsNode(Node):
    def on_configure(self) -> None:
        owner: SignalMetrics = self.params["owner"]
        self.create_subscription(carma_msgs.SimSignalState, "/sim/signals", owner.on_signals)
        self.create_subscription(carma_msgs.SimWorldState, "/sim/world_state", owner.on_world_state)
        self.create_subscription(carma_msgs.SimEvent, "/sim/events", owner.on_event)


@dataclass
class SignalMetrics:
    """See the module docstring.  ``name`` is the report key (``report["metrics"]["signals"]``)."""

    approach_m: float = 250.0
    stop_speed_mps: float = 0.5
    moving_speed_mps: float = 1.0
    name: str = "signals"
    time_origin_s: float = 0.0
    _lines: dict[tuple[int, int], tuple[float, tuple[int, ...]]] = field(default_factory=dict)
    _records: dict[tuple[str, int, int], ApproachRecord] = field(default_factory=dict)
    _last_stamp_s: float | None = None
    _violations: list[dict[str, Any]] = field(default_factory=list)
    _violations_total: int = 0

    def attach(self, ctx: Any) -> None:
        ctx.add_node(_SignalMetricsNode, "signals", "/report", {"owner": self})

    # ------------------------------------------------------------------ inputs
    def on_signals(self, msg: Any) -> None:
        for g in msg.groups:
            self._lines[(int(msg.intersection_id), int(g.group_id))] = (
                float(g.stop_line_downtrack_m), tuple(int(x) for x in g.lanes))

    def on_world_state(self, msg: Any) -> None:
        t = msgs.to_seconds(msg.header.stamp)
        dt = 0.0 if self._last_stamp_s is None else max(t - self._last_stamp_s, 0.0)
        self._last_stamp_s = t
        if not self._lines:
            return
        kinds = np.asarray(msg.kinds)
        s = np.asarray(msg.downtrack_m)
        for k, v in enumerate(msg.vehicles):
            if k >= len(kinds) or int(kinds[k]) == KIND_TRAFFIC:
                continue
            for (iid, gid), (line_m, lanes) in self._lines.items():
                if not lanes:
                    continue
                key = (v.vehicle_id, iid, gid)
                rec = self._records.get(key)
                to_line = line_m - float(s[k])
                if rec is not None and rec.last_s is not None and not rec.passed and to_line <= 0.0:
                    rec.passed = True
                in_zone = 0.0 < to_line <= self.approach_m and int(v.lane_index) in lanes
                if not in_zone:
                    if rec is not None:
                        rec.last_s = float(s[k])
                    continue
                if rec is None:
                    rec = self._records[key] = ApproachRecord(v.vehicle_id, iid, gid, entered_s=t)
                speed = float(v.speed_mps)
                if rec.stopped:
                    rec.time_stopped_s += dt
                    if speed > self.moving_speed_mps:
                        rec.stopped = False
                elif speed < self.stop_speed_mps:
                    rec.stopped = True
                    rec.stops += 1
                rec.last_s = float(s[k])

    def on_event(self, msg: Any) -> None:
        if msg.kind_name != "red_violation":
            return
        self._violations_total += 1
        vehicle = msg.vehicle_ids[0] if msg.vehicle_ids else ""
        if len(self._violations) < MAX_LISTED:
            self._violations.append({"vehicle": vehicle, "t_s": round(msgs.to_seconds(msg.header.stamp)
                                                                      - self.time_origin_s, 3),
                                     "detail": msg.detail})
        for rec in self._records.values():
            if rec.vehicle == vehicle and not rec.passed:
                rec.red_violations += 1
                rec.passed = True
                break

    # ------------------------------------------------------------------ output
    def finish(self) -> dict[str, Any]:
        return {"approaches": [r.summary() for r in self._records.values()],
                "red_violations_total": self._violations_total, "red_violations": list(self._violations)}

    def merge_into(self, report: dict[str, Any], result: dict[str, Any]) -> None:
        """Top-level ``signals`` and each vehicle's ``signal_approaches``."""
        report["signals"] = result
        for a in result.get("approaches", []):
            v = report["vehicles"].setdefault(a["vehicle"], {})
            v.setdefault("signal_approaches", []).append(
                {k: a[k] for k in ("intersection_id", "group_id", "stops", "time_stopped_s", "red_violations",
                                   "passed")})
