"""Speed harmonization measures: travel time and speed variance upstream of a bottleneck.

Measured from ``/sim/world_state`` (every vehicle's ground truth, CARMA and human alike), so
the same collector measures a run with the speed harmonization server and its baseline.

* **Speed variance upstream** of the bottleneck at ``bottleneck_m``, over the window
  ``[bottleneck_m - upstream_m, bottleneck_m)``, sampled every ``sample_period_s``:

  - ``local_speed_variance_m2ps2`` (the harmonization measure): the window is cut into cells
    of ``cell_m`` (both lanes together); at every sample the speeds of the vehicles in one cell
    are compared with their cell mean; the pooled variance is the sum of squared deviations
    over every cell of every sample divided by (samples - cells), over cells holding at least two
    vehicles.  It is the spread of speeds among vehicles *at the same place and time* -- what
    harmonization reduces -- and leaves out the intended slow-down along the road.
  - ``lane_speed_variance_m2ps2``: the same with cells per lane (vehicles in one lane and one
    cell: a vehicle and those following it), the spread harmonization removes from a lane's
    stream of traffic.
  - ``pooled_speed_variance_m2ps2``: the variance of every speed sample in the window, whatever
    its place and time (includes the deceleration profile itself).
  - ``mean_speed_mps`` in the window.

* **Travel time** from ``travel_from_m`` to ``travel_to_m`` (across the bottleneck), per vehicle
  that crosses both in the run (crossing times interpolated between world states): the mean
  over all, over CARMA vehicles and over human-driven ones, and the count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from carma.core import Node
from carma.msgs import carma_msgs, to_seconds, topics

__all__ = ["SpeedHarmonizationMetrics", "SpeedHarmonizationWindow"]

_KIND_CARMA = 2


@dataclass(frozen=True)
class SpeedHarmonizationWindow:
    """Where and how the measures are taken (see the module docstring)."""

    bottleneck_m: float = 2400.0
    upstream_m: float = 800.0
    cell_m: float = 100.0
    sample_period_s: float = 1.0
    travel_from_m: float = 1200.0
    travel_to_m: float = 2900.0
    #: Samples before this time (since the first world state) are not used [s] (start-up).
    warmup_s: float = 10.0


class SpeedHarmonizationMetrics:
    """A runner metric collector (``attach(ctx)``, ``finish()``); see the module docstring."""

    name = "speed_harmonization"

    def __init__(self, window: SpeedHarmonizationWindow | None = None) -> None:
        self.window = window or SpeedHarmonizationWindow()
        self._t0: float | None = None
        self._next_sample_s = -math.inf
        self._cell_ss = 0.0      # sum of squared deviations from cell means
        self._cell_dof = 0       # samples - cells, over cells with >= 2 vehicles
        self._lane_ss = 0.0      # the same, with cells per lane
        self._lane_dof = 0
        self._window_speeds: list[float] = []
        self._last: dict[str, tuple[float, float, int]] = {}  # vehicle -> (t, downtrack, kind)
        self._enter: dict[str, float] = {}
        self._travel: dict[str, tuple[float, int]] = {}  # vehicle -> (travel time, kind)

    def attach(self, ctx: Any) -> None:
        ctx.add_node(_Listener, "speed_harmonization", "/report", {"owner": self})

    # ------------------------------------------------------------------ input
    def on_world_state(self, msg: Any) -> None:
        t = to_seconds(msg.header.stamp)
        if self._t0 is None:
            self._t0 = t
        w = self.window
        s = np.asarray(msg.downtrack_m, dtype=float)
        kinds = list(msg.kinds)
        ids = [v.vehicle_id for v in msg.vehicles]
        speeds = np.array([v.speed_mps for v in msg.vehicles], dtype=float)
        lanes = np.array([v.lane_index for v in msg.vehicles], dtype=int)
        self._crossings(t, ids, s, kinds)
        if t - self._t0 < w.warmup_s or t + 1e-9 < self._next_sample_s:
            return
        self._next_sample_s = t + w.sample_period_s
        lo = w.bottleneck_m - w.upstream_m
        inside = (s >= lo) & (s < w.bottleneck_m)
        if not np.any(inside):
            return
        v_in, s_in = speeds[inside], s[inside]
        self._window_speeds.extend(v_in.tolist())
        cells = np.floor((s_in - lo) / w.cell_m).astype(int)
        for cell in np.unique(cells):
            v = v_in[cells == cell]
            if v.size >= 2:
                self._cell_ss += float(np.sum((v - v.mean()) ** 2))
                self._cell_dof += int(v.size - 1)
        lane_cells = cells * 64 + lanes[inside]
        for cell in np.unique(lane_cells):
            v = v_in[lane_cells == cell]
            if v.size >= 2:
                self._lane_ss += float(np.sum((v - v.mean()) ** 2))
                self._lane_dof += int(v.size - 1)

    def _crossings(self, t: float, ids: list[str], s: np.ndarray, kinds: list[int]) -> None:
        w = self.window
        for vid, pos, kind in zip(ids, s.tolist(), kinds):
            prev = self._last.get(vid)
            self._last[vid] = (t, pos, kind)
            if prev is None:
                continue
            t0, s0, _ = prev
            if pos <= s0:
                continue
            for mark, store in ((w.travel_from_m, "enter"), (w.travel_to_m, "leave")):
                if s0 < mark <= pos:
                    tc = t0 + (t - t0) * (mark - s0) / (pos - s0)
                    if store == "enter":
                        self._enter[vid] = tc
                    elif vid in self._enter and vid not in self._travel:
                        self._travel[vid] = (tc - self._enter[vid], int(kind))

    # ------------------------------------------------------------------ output
    def finish(self) -> dict[str, Any]:
        w = self.window
        speeds = np.asarray(self._window_speeds, dtype=float)
        travel = [tt for tt, _ in self._travel.values()]
        carma = [tt for tt, k in self._travel.values() if k == _KIND_CARMA]
        human = [tt for tt, k in self._travel.values() if k != _KIND_CARMA]

        def mean(xs: list[float]) -> float | None:
            return round(float(np.mean(xs)), 3) if xs else None

        return {
            "window_m": [w.bottleneck_m - w.upstream_m, w.bottleneck_m],
            "local_speed_variance_m2ps2": round(self._cell_ss / self._cell_dof, 4) if self._cell_dof else None,
            "lane_speed_variance_m2ps2": round(self._lane_ss / self._lane_dof, 4) if self._lane_dof else None,
            "pooled_speed_variance_m2ps2": round(float(np.var(speeds, ddof=1)), 4) if speeds.size > 1 else None,
            "mean_speed_mps": round(float(speeds.mean()), 3) if speeds.size else None,
            "speed_samples": int(speeds.size),
            "travel_m": [w.travel_from_m, w.travel_to_m],
            "travel_time_s": mean(travel),
            "travel_time_carma_s": mean(carma),
            "travel_time_human_s": mean(human),
            "travel_vehicles": len(travel),
        }


class _Listener(Node):
    """The collector's node: one subscription to ``/sim/world_state``."""

    def on_configure(self) -> None:
        owner: SpeedHarmonizationMetrics = self.params["owner"]
        self.create_subscription(carma_msgs.SimWorldState, topics.SIM_WORLD_STATE.name, owner.on_world_state)
