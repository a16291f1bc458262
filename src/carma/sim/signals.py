"""The world's signal heads: what each signal group shows, and who crossed on red.

One owner of the signal state: a controller (an RSU's signal controller app, through the
world node) decides what the heads show with :meth:`SignalHeads.set`; an intersection no
controller drives runs the fixed-time plan of the road file.  The world only shows and
enforces: :meth:`SignalHeads.states` is what drivers see this step, and
:meth:`SignalHeads.red_crossings` records every vehicle whose front bumper crossed a stop
line while its group showed red.
"""

from __future__ import annotations

import math

import numpy as np

from carma.sim import phases
from carma.sim.errors import SimError
from carma.sim.events import WorldEvent
from carma.sim.fleet import Fleet
from carma.sim.roads import SIGNAL_DARK, SIGNAL_GREEN, SIGNAL_RED, SIGNAL_YELLOW, Road
from carma.sim.truth import SignalGroupState
from carma.sim.vehicles import KIND_CARMA, KIND_TRAFFIC

__all__ = ["SignalHeads"]

_KNOWN_STATES = (SIGNAL_DARK, SIGNAL_RED, SIGNAL_GREEN, SIGNAL_YELLOW)


class SignalHeads:
    """The signal heads of one road's intersections."""

    def __init__(self, road: Road) -> None:
        self.road = road
        # intersection id -> {group id: (state, time to change [s], world time it was set [s])}
        self._heads: dict[int, dict[int, tuple[int, float, float]]] = {}
        #: Every stop line crossed on red: one dict per crossing (vehicle, kind, intersection,
        #: group, lane, time_s, speed_mps).
        self.red_violations: list[dict] = []

    def states(self, now_s: float) -> list[SignalGroupState]:
        """Every signal group's state at ``now_s``.  A controlled head's time to change
        counts down from when it was set."""
        out = []
        for plan in self.road.signals:
            groups = {g.group_id: g for g in plan.groups}
            heads = self._heads.get(plan.intersection_id)
            if heads is None:
                states = plan.states_at(now_s)
            else:
                states = [(gid, *self._head(heads, gid, now_s)) for gid in groups]
            for gid, state, ttc in states:
                g = groups[gid]
                out.append(SignalGroupState(plan.intersection_id, gid, state, ttc, g.lanes,
                                            g.stop_line_m))
        return out

    @staticmethod
    def _head(heads: dict[int, tuple[int, float, float]], group_id: int, now_s: float) -> tuple[int, float]:
        entry = heads.get(group_id)
        if entry is None:  # a group the controller does not drive stays red
            return SIGNAL_RED, math.inf
        state, ttc, at = entry
        return state, max(ttc - (now_s - at), 0.0)

    def controlled(self, intersection_id: int) -> bool:
        """True once a controller drives the heads of ``intersection_id``."""
        return intersection_id in self._heads

    def set(self, intersection_id: int, states: dict[int, tuple[int, float]], now_s: float) -> None:
        """Show ``{group id: (state, time to change [s])}`` at ``intersection_id`` from
        ``now_s`` on.  From the first call the road's fixed-time plan no longer runs at this
        intersection; a group left out keeps what it showed; a state must be one of the
        J2735 phase numbers the world knows.  Checked before anything changes."""
        plan = next((p for p in self.road.signals if p.intersection_id == intersection_id), None)
        if plan is None:
            raise SimError(f"signal heads: road {self.road.name} has no intersection {intersection_id}")
        known = {g.group_id for g in plan.groups}
        for gid, (state, _ttc) in states.items():
            if gid not in known:
                raise SimError(f"signal heads: intersection {intersection_id} has no signal group {gid}")
            if state not in _KNOWN_STATES:
                raise SimError(f"signal heads: intersection {intersection_id} group {gid}: state {state} "
                               "is not dark (1), red (3), green (6) or yellow (8)")
        heads = self._heads.setdefault(intersection_id, {})
        for gid, (state, ttc) in states.items():
            ttc = float(ttc)
            heads[gid] = (int(state), ttc if math.isfinite(ttc) and ttc >= 0.0 else math.inf, now_s)

    def red_crossings(self, fleet: Fleet, signals: list[SignalGroupState], s_before: np.ndarray,
                      t_s: float) -> list[WorldEvent]:
        """Record every vehicle whose front bumper crossed a stop line this step while its
        group showed red (the state at the step's start, what the driver saw); returns one
        ``red_violation`` event per crossing."""
        f = fleet
        events = []
        for k in phases.red_crossings(f, signals, s_before).tolist():
            g = next(g for g in signals if g.lanes and int(f.lane[k]) in g.lanes
                     and s_before[k] < g.stop_line_m <= f.s_m[k] and g.state == SIGNAL_RED)
            kind = {KIND_TRAFFIC: "traffic", KIND_CARMA: "carma"}.get(int(f.kind[k]), "human")
            record = {"vehicle": f.names[k], "kind": kind, "intersection_id": g.intersection_id,
                      "group_id": g.group_id, "lane": int(f.lane[k]), "time_s": round(t_s, 6),
                      "speed_mps": round(float(f.v_mps[k]), 3)}
            self.red_violations.append(record)
            events.append(WorldEvent(t_s, "red_violation", (f.names[k],),
                                     f"crossed the stop line of intersection {g.intersection_id} group "
                                     f"{g.group_id} on red at {record['speed_mps']:.1f} m/s",
                                     {"relative_speed_mps": record["speed_mps"]}))
        return events
