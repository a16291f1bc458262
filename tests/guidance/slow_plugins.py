"""Plug-ins that take real (wall) time, for the deadline tests and the real-time measurement.

Register one with a vehicle's guidance as an unpackaged plug-in (``tests/guidance`` on
``PYTHONPATH``)::

    carma sim run lane-change --realtime --duration 30 \\
        --set veh1.guidance.extra_plugins.Sleepy=slow_plugins:SleepyPlugin

Plug-in params (``guidance.plugin_params.Sleepy``): ``sleep_s`` (default 2.0) and
``hooks`` (the calls that sleep, default ``["plan_trajectory"]``; add ``"loop"``).
"""

from __future__ import annotations

import threading
import time

from carma.guidance.plugins import PlanResponse, StrategicPlugin, Trajectory


class SleepyPlugin(StrategicPlugin):
    """Sleeps ``sleep_s`` of wall time in each call named in ``hooks``, then plans 5 m of
    steady speed at the start of the trajectory (a result that must never be used when
    the call was late)."""

    name = "Sleepy"
    loop_period_s = 0.1

    def initialize(self) -> None:
        params = self.services.params
        self.sleep_s = float(params.get("sleep_s", 2.0))
        self.hooks = tuple(params.get("hooks", ("plan_trajectory",)))
        self.calls = 0
        self.finished = 0
        self.active_calls = 0
        self.max_active_calls = 0
        self._lock = threading.Lock()
        self.set_available(True)

    def _sleep(self, hook: str) -> None:
        if hook in self.hooks:
            time.sleep(self.sleep_s)

    def loop(self) -> None:
        self._sleep("loop")

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        with self._lock:
            self.calls += 1
            self.active_calls += 1
            self.max_active_calls = max(self.max_active_calls, self.active_calls)
        try:
            self._sleep("plan_trajectory")
            planner = self.services.maneuver_planner
            start = trajectory.start_dist_m
            trajectory.add_maneuver(planner.steady_speed(start, start + 5.0, expected_entry_speed_mps,
                                                         planner=self.name))
            return None
        finally:
            with self._lock:
                self.active_calls -= 1
                self.finished += 1
