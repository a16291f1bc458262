"""Per-vehicle time series at the world step, from a recording (``carma bag export``).

In the spirit of SUMO's floating car data (FCD) output: one row per vehicle per world
state (``/sim/world_state``, every world step at the default rate), with

====================  =====================================================================
``time_s``            simulated time since the run's start (the report's time origin)
``downtrack_m``       front bumper along the road's reference line (world truth)
``lane``              lane index, 0 = rightmost (-1 off the road)
``speed_mps``         true speed
``accel_mps2``        true acceleration
``cmd_speed_mps``     the speed guidance last commanded the controller (CARMA vehicles)
``leader``            the vehicle directly ahead in the same lane ('' when none)
``gap_m``             bumper-to-bumper gap to it (rear bumper = its downtrack - length)
``time_gap_s``        gap / own speed (empty below 0.1 m/s)
``guidance_state``    guidance's state name (``ENGAGED`` ...), CARMA vehicles
``plugin``            the plug-in that planned the longitudinal maneuver under way (from the
                      latest ``guidance/plan`` and the host's route downtrack)
``platoon_state``     the platooning plug-in's state (``FOLLOWER`` ...) when it reports
``desired_gap_m``     the platoon gap policy's gap to the vehicle ahead (followers)
``spacing_error_m``   ``gap_m - desired_gap_m`` (followers)
====================  =====================================================================

Truth comes from the world's own topic, the platform's view from the vehicle's topics:
what each vehicle commanded and believed next to what happened.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from carma.bag.errors import BagError
from carma.bag.reader import BagReader

__all__ = ["COLUMNS", "KIND_NAMES", "VehicleSeries", "build_series", "export_csv"]

COLUMNS = ("time_s", "vehicle", "kind", "downtrack_m", "lane", "speed_mps", "accel_mps2", "cmd_speed_mps",
           "leader", "gap_m", "time_gap_s", "guidance_state", "plugin", "platoon_state", "desired_gap_m",
           "spacing_error_m")
KIND_NAMES = {0: "traffic", 1: "human", 2: "carma"}
WORLD_STATE = "/sim/world_state"
_PLATOON_STATES = {0: "STANDBY", 1: "LEADER", 2: "LEADER_WAITING", 3: "CANDIDATE_FOLLOWER", 4: "FOLLOWER"}
_SUFFIXES = ("/guidance/state", "/guidance/plan", "/environment/route_state", "/guidance/platooning/info")


@dataclass
class VehicleSeries:
    """One vehicle's rows, column by column (floats are NaN where unknown)."""

    vehicle: str
    kind: str
    columns: dict[str, list[Any]] = field(default_factory=lambda: {c: [] for c in COLUMNS})

    def __len__(self) -> int:
        return len(self.columns["time_s"])


@dataclass
class _Platform:
    """What a CARMA vehicle's stack said last."""

    cmd_speed: float = math.nan
    guidance: str = ""
    plan: Any = None
    route_downtrack: float = math.nan
    platoon_state: str = ""
    desired_gap: float = math.nan


def _vehicle_of(topic: str) -> str:
    return topic.split("/", 2)[1]


def _is_controller_cmd(topic: str) -> bool:
    parts = topic.split("/")
    return len(parts) == 5 and parts[2] == "drivers" and parts[4] == "cmd"


def _wanted(topic: str) -> bool:
    return topic == WORLD_STATE or topic.endswith(_SUFFIXES) or _is_controller_cmd(topic)


def _plugin(p: _Platform) -> str:
    """The planner of the longitudinal maneuver containing the route downtrack (the last
    one begun when none contains it)."""
    plan = p.plan
    if plan is None:
        return ""
    chosen = ""
    for m in plan.maneuvers:
        if int(m.dimension) == 1:  # lateral maneuvers do not command speed
            continue
        if math.isnan(p.route_downtrack) or m.start_dist_m <= p.route_downtrack:
            chosen = m.planner
            if not math.isnan(p.route_downtrack) and p.route_downtrack < m.end_dist_m:
                return m.planner
    return chosen or (plan.planners[0] if plan.planners else "")


def build_series(bag: str | Path | BagReader) -> dict[str, VehicleSeries]:
    """Every vehicle's time series from a recording that holds ``/sim/world_state``."""
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    origin = reader.clock_start_s()
    platform: dict[str, _Platform] = {}
    series: dict[str, VehicleSeries] = {}
    seen_world = False
    for topic, t, msg in reader.decoded(where=_wanted):
        if topic == WORLD_STATE:
            seen_world = True
            _add_rows(series, platform, msg, t - origin)
            continue
        p = platform.setdefault(_vehicle_of(topic), _Platform())
        if topic.endswith("/guidance/state"):
            p.guidance = msg.state_name
        elif topic.endswith("/guidance/plan"):
            p.plan = msg
        elif topic.endswith("/environment/route_state"):
            p.route_downtrack = float(msg.downtrack_m) if msg.position_valid else math.nan
        elif topic.endswith("/guidance/platooning/info"):
            p.platoon_state = _PLATOON_STATES.get(int(msg.state), str(msg.state))
            p.desired_gap = float(msg.desired_gap_m) if int(msg.state) == 4 else math.nan
        elif _is_controller_cmd(topic) and hasattr(msg, "speed_mps"):
            p.cmd_speed = float(msg.speed_mps)
    if not seen_world:
        raise BagError(f"{reader.path}: no {WORLD_STATE} messages (record the world's topics for time series)")
    return series


def _add_rows(series: dict[str, VehicleSeries], platform: dict[str, _Platform], state: Any, t_s: float) -> None:
    vehicles = state.vehicles
    downtrack = [float(x) for x in state.downtrack_m]
    kinds = [int(k) for k in state.kinds]
    lanes = [int(v.lane_index) for v in vehicles]
    # the vehicle ahead in the same lane: sort each lane by downtrack once
    by_lane: dict[int, list[int]] = {}
    for i, lane in enumerate(lanes):
        by_lane.setdefault(lane, []).append(i)
    ahead: dict[int, int] = {}
    for members in by_lane.values():
        members.sort(key=lambda i: downtrack[i])
        for a, b in zip(members, members[1:]):
            ahead[a] = b
    t = round(t_s, 9)
    for i, v in enumerate(vehicles):
        vid = v.vehicle_id
        kind = KIND_NAMES.get(kinds[i] if i < len(kinds) else -1, "unknown")
        s = series.get(vid)
        if s is None:
            s = series[vid] = VehicleSeries(vid, kind)
        c = s.columns
        speed = float(v.speed_mps)
        j = ahead.get(i)
        if j is not None and lanes[i] >= 0:
            gap = downtrack[j] - float(vehicles[j].length_m) - downtrack[i]
            leader = vehicles[j].vehicle_id
        else:
            gap, leader = math.nan, ""
        p = platform.get(vid) if kind == "carma" else None
        desired = p.desired_gap if p is not None else math.nan
        c["time_s"].append(t)
        c["vehicle"].append(vid)
        c["kind"].append(kind)
        c["downtrack_m"].append(downtrack[i] if i < len(downtrack) else math.nan)
        c["lane"].append(lanes[i])
        c["speed_mps"].append(speed)
        c["accel_mps2"].append(float(v.accel_mps2))
        c["cmd_speed_mps"].append(p.cmd_speed if p is not None else math.nan)
        c["leader"].append(leader)
        c["gap_m"].append(gap)
        c["time_gap_s"].append(gap / speed if speed >= 0.1 and not math.isnan(gap) else math.nan)
        c["guidance_state"].append(p.guidance if p is not None else "")
        c["plugin"].append(_plugin(p) if p is not None else "")
        c["platoon_state"].append(p.platoon_state if p is not None else "")
        c["desired_gap_m"].append(desired)
        c["spacing_error_m"].append(gap - desired if not (math.isnan(gap) or math.isnan(desired)) else math.nan)


def _cell(value: Any) -> Any:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(round(value, 6))
    return value


def export_csv(bag: str | Path | BagReader, out_dir: str | Path) -> dict[str, tuple[Path, int]]:
    """Write ``<out_dir>/<vehicle>.csv`` for every vehicle; returns vehicle -> (path, rows).
    Empty cells are unknown values (pandas reads them as NaN)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise BagError(f"export: {out} is a file, not a directory")
    series = build_series(bag)
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for vid, s in sorted(series.items()):
        path = out / f"{vid}.csv"
        with path.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(COLUMNS)
            cols = [s.columns[c] for c in COLUMNS]
            for row in zip(*cols):
                writer.writerow([_cell(v) for v in row])
        written[vid] = (path, len(s))
    return written
