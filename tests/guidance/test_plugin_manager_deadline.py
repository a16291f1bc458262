"""Plug-in calls under a wall-time budget: the worker, the manager's late bookkeeping and the
arbitrator going on without a late plug-in."""

from __future__ import annotations

import threading
import time

import pytest

import guidance_fakes as fakes
from carma.guidance.arbitrator import Arbitrator, ArbitratorParams
from carma.guidance.errors import GuidanceConfigError
from carma.guidance.plugins import PlanResponse, PluginServices, TacticalPlugin
from carma.guidance.plugins.lifecycle import PluginState
from carma.guidance.plugins.deadline import BUSY, LATE, OK, RAISED, PluginWorker
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.trajectory import Trajectory

SLEEP_S = 0.3
BUDGET_S = 0.05


def wait_until(predicate, timeout_s: float = 3.0) -> bool:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


# ------------------------------------------------------------------ the worker


def test_call_in_budget_gives_what_a_direct_call_gives() -> None:
    worker = PluginWorker("w")
    value = object()
    result = worker.call("c", lambda a, b: (a, b, value), (1, 2), 1.0)
    assert result.outcome == OK and result.value == (1, 2, value) and result.value[2] is value
    error = ValueError("boom")

    def raises():
        raise error

    result = worker.call("c", raises, (), 1.0)
    assert result.outcome == RAISED and result.error is error
    assert not worker.busy
    worker.stop()


def test_call_runs_on_the_worker_thread_not_the_caller() -> None:
    worker = PluginWorker("w")
    result = worker.call("c", threading.current_thread, (), 1.0)
    assert result.value is not threading.current_thread() and result.value.daemon
    worker.stop()


def test_late_call_returns_at_its_budget_and_keeps_the_worker_busy() -> None:
    worker = PluginWorker("w")
    t0 = time.monotonic()
    result = worker.call("c", time.sleep, (SLEEP_S,), BUDGET_S)
    waited = time.monotonic() - t0
    assert result.outcome == LATE
    assert BUDGET_S <= waited < SLEEP_S
    assert worker.busy and result.record.elapsed_s is None
    assert wait_until(lambda: not worker.busy)
    assert result.record.elapsed_s == pytest.approx(SLEEP_S, abs=0.2)
    worker.stop()


def test_busy_worker_refuses_a_second_call_without_running_it() -> None:
    worker = PluginWorker("w")
    ran = []
    assert worker.call("c", time.sleep, (SLEEP_S,), BUDGET_S).outcome == LATE
    result = worker.call("c", ran.append, (1,), 1.0)
    assert result.outcome == BUSY and ran == []
    assert wait_until(lambda: not worker.busy)
    assert worker.call("c", ran.append, (2,), 1.0).outcome == OK and ran == [2]
    worker.stop()


def test_time_waiting_on_another_worker_is_not_charged_to_the_caller() -> None:
    inner, outer = PluginWorker("inner"), PluginWorker("outer")
    inner_results = []

    def outer_call():
        inner_results.append(inner.call("inner", time.sleep, (SLEEP_S,), BUDGET_S))
        return "outer done"

    result = outer.call("outer", outer_call, (), BUDGET_S)
    assert result.outcome == OK and result.value == "outer done"
    assert inner_results[0].outcome == LATE
    assert wait_until(lambda: not inner.busy)
    inner.stop()
    outer.stop()


def test_a_plugin_calling_itself_runs_inline() -> None:
    worker = PluginWorker("w")
    result = worker.call("outer", lambda: worker.call("inner", lambda: 7, (), BUDGET_S), (), 1.0)
    assert result.outcome == OK and result.value.outcome == OK and result.value.value == 7
    worker.stop()


def test_stopped_worker_restarts_on_the_next_call() -> None:
    worker = PluginWorker("w")
    assert worker.call("c", lambda: 1, (), 1.0).value == 1
    worker.stop()
    assert worker.call("c", lambda: 2, (), 1.0).value == 2
    worker.stop()


# ------------------------------------------------------------------ plug-ins


class Sleeper(fakes.LifecycleProbe):
    """Sleeps ``sleep_s`` (wall) in the calls listed in ``hooks`` and counts overlapping calls
    (the probe's hooks all go through ``_hook``)."""

    name = "Sleeper"
    hooks: tuple[str, ...] = ("plan_trajectory",)
    sleep_s = SLEEP_S

    def __init__(self, services) -> None:
        super().__init__(services)
        self.log: list[str] = []
        self.active = 0
        self.max_active = 0
        self._lock = threading.Lock()

    def _hook(self, hook: str) -> None:
        with self._lock:
            self.active += 1
            self.max_active = max(self.max_active, self.active)
        try:
            self.log.append(hook)
            if hook in type(self).hooks:
                time.sleep(type(self).sleep_s)
        finally:
            with self._lock:
                self.active -= 1

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        self._hook("plan_trajectory")
        planner = self.services.maneuver_planner
        start = trajectory.start_dist_m
        trajectory.add_maneuver(planner.steady_speed(start, start + 5.0, expected_entry_speed_mps, planner=self.name))
        return None


@pytest.fixture(autouse=True)
def _reset_sleeper():
    Sleeper.hooks = ("plan_trajectory",)
    yield
    Sleeper.hooks = ("plan_trajectory",)


def make(*classes, cooldown_s: float = 1.0, **kwargs):
    alerts: list[str] = []
    manager = PluginManager(lambda name: PluginServices(name=name), alert=lambda level, text: alerts.append(text),
                            retry_cooldown_s=cooldown_s, **kwargs)
    for cls in classes:
        manager.add(cls)
    manager.initialize_all()
    arbitrator = Arbitrator(manager, ArbitratorParams(priority=("Sleeper", "FillSpeed"), plugin_budget_s=BUDGET_S))
    return arbitrator, manager, alerts


def test_arbitrator_goes_on_without_a_late_plugin_and_marks_it_unavailable() -> None:
    arbitrator, manager, alerts = make(Sleeper, fakes.FillSpeedPlugin)
    t0 = time.monotonic()
    result = arbitrator.plan(0.0, 10.0, now=0.0)
    assert time.monotonic() - t0 < SLEEP_S  # did not wait for the sleeper
    assert result.ok
    assert [(c.plugin, c.outcome) for c in result.calls] == [("Sleeper", "timeout"), ("FillSpeed", "ok")]
    assert all(m.planner != "Sleeper" for m in result.trajectory.maneuvers())  # late result discarded
    handle = manager.handle("Sleeper")
    assert not handle.usable and handle.fault == ""
    assert handle.unavailable_reason == f"planning call exceeded {BUDGET_S:.2f} s budget (still running)"
    assert manager.unavailable_plugins() == [f"Sleeper: {handle.unavailable_reason}"]
    assert any("'Sleeper' marked unavailable: planning call exceeded" in a for a in alerts)
    assert arbitrator.planning_order() == ["FillSpeed"]


def test_late_plugin_is_not_called_again_while_its_call_runs() -> None:
    arbitrator, manager, _ = make(Sleeper, fakes.FillSpeedPlugin)
    plugin = manager.handle("Sleeper").plugin
    arbitrator.plan(0.0, 10.0, now=0.0)
    for k in range(3):
        manager.tick(0.1 * (k + 1))
        again = arbitrator.plan(0.0, 10.0, now=0.1 * (k + 1))
        assert "Sleeper" not in {c.plugin for c in again.calls}
    assert plugin.log.count("plan_trajectory") == 1
    assert plugin.max_active == 1


def test_late_plugin_reason_gives_the_time_it_took_then_it_comes_back_after_the_cooldown() -> None:
    arbitrator, manager, alerts = make(Sleeper, fakes.FillSpeedPlugin, cooldown_s=1.0)
    handle = manager.handle("Sleeper")
    arbitrator.plan(0.0, 10.0, now=0.0)
    assert wait_until(lambda: not handle.worker.busy)
    manager.tick(0.5)  # returned: the cooldown starts now
    assert not handle.usable
    took = handle.late.record.elapsed_s
    assert handle.unavailable_reason == f"planning call exceeded {BUDGET_S:.2f} s budget (took {took:.2f} s)"
    assert took == pytest.approx(SLEEP_S, abs=0.2)
    assert any("may plan again in 1.0 s" in a for a in alerts)
    manager.tick(1.4)
    assert not handle.usable
    manager.tick(1.5)
    assert handle.usable and manager.unavailable_plugins() == []
    # the next call is the test: late again -> out again, for twice the cooldown
    arbitrator.plan(0.0, 10.0, now=1.5)
    assert not handle.usable and handle.overruns == 2
    assert wait_until(lambda: not handle.worker.busy)
    manager.tick(2.0)
    assert handle.late.retry_at_s == pytest.approx(4.0)
    # in time now: it stays back and the overrun count resets
    Sleeper.hooks = ()
    manager.tick(4.0)
    result = arbitrator.plan(0.0, 10.0, now=4.0)
    assert [c.outcome for c in result.calls if c.plugin == "Sleeper"] == ["ok"]
    assert handle.usable and handle.overruns == 0
    assert any(m.planner == "Sleeper" for m in result.trajectory.maneuvers())


def test_in_budget_plan_equals_a_plan_made_by_direct_calls() -> None:
    Sleeper.hooks = ()
    arbitrator, manager, _ = make(Sleeper, fakes.FillSpeedPlugin)
    result = arbitrator.plan(0.0, 10.0, now=0.0)
    direct = Trajectory(result.trajectory.start_dist_m, result.trajectory.end_dist_m)
    for name in ("Sleeper", "FillSpeed"):
        work = direct.copy()
        manager.handle(name).plugin.plan_trajectory(work, 10.0)
        direct = work
    assert [c.outcome for c in result.calls] == ["ok", "ok"]
    assert result.trajectory.maneuvers() == direct.maneuvers()


def test_late_loop_hook_is_skipped_until_the_plugin_is_back() -> None:
    Sleeper.hooks = ("loop",)
    _, manager, _ = make(Sleeper, cooldown_s=0.5)
    handle = manager.handle("Sleeper")
    t0 = time.monotonic()
    manager.tick(0.0)
    assert time.monotonic() - t0 < SLEEP_S
    assert handle.state is PluginState.LOOPING and not handle.usable
    assert handle.unavailable_reason.startswith(f"loop call exceeded {manager.loop_budget_s:.2f} s budget")
    manager.tick(0.1)
    assert handle.plugin.log.count("loop") == 1
    assert wait_until(lambda: not handle.worker.busy)
    manager.tick(0.2)  # returned: cooldown 0.5 s
    manager.tick(0.6)
    assert handle.plugin.log.count("loop") == 1
    manager.tick(0.7)  # back, and its loop runs again: late again, out for twice as long
    assert handle.plugin.log.count("loop") == 2
    assert not handle.usable and handle.overruns == 2
    assert wait_until(lambda: not handle.worker.busy)
    manager.tick(0.8)
    assert handle.late.retry_at_s == pytest.approx(1.8)


def test_late_initialize_holds_the_plugin_in_initializing_until_it_returns() -> None:
    Sleeper.hooks = ("initialize",)
    _, manager, _ = make(Sleeper, cooldown_s=0.5, lifecycle_budget_s=BUDGET_S)
    handle = manager.handle("Sleeper")
    assert handle.state is PluginState.INITIALIZING and not handle.usable
    assert "initialize call exceeded" in handle.unavailable_reason
    assert wait_until(lambda: not handle.worker.busy)
    manager.tick(0.0)
    assert handle.state is PluginState.INITIALIZED  # the hook's outcome, applied late
    manager.tick(0.5)  # back after the cooldown: resumed as initialize_all would have, then looping
    assert handle.state is PluginState.LOOPING and handle.usable
    assert handle.plugin.log == ["initialize", "resume", "loop"]


def test_activation_is_refused_while_a_late_call_runs() -> None:
    arbitrator, manager, _ = make(Sleeper, fakes.FillSpeedPlugin)
    arbitrator.plan(0.0, 10.0, now=0.0)
    assert "still running a late call" in manager.set_activation("Sleeper", False)
    assert wait_until(lambda: not manager.handle("Sleeper").worker.busy)
    assert manager.set_activation("Sleeper", False) == ""


def test_terminate_skips_a_plugin_still_running_a_late_call() -> None:
    arbitrator, manager, alerts = make(Sleeper, fakes.FillSpeedPlugin)
    handle = manager.handle("Sleeper")
    arbitrator.plan(0.0, 10.0, now=0.0)
    t0 = time.monotonic()
    manager.terminate_all()
    assert time.monotonic() - t0 < SLEEP_S
    assert handle.state is PluginState.DESTROYED
    assert manager.handle("FillSpeed").state is PluginState.DESTROYED
    assert "terminate" not in handle.plugin.log
    assert any("'Sleeper': terminate skipped" in a for a in alerts)
    assert wait_until(lambda: not handle.worker.busy)
    manager.poll_late(1.0)  # the late call's return changes nothing now
    assert handle.state is PluginState.DESTROYED


class SlowLaneChange(TacticalPlugin):
    name = "SlowLaneChange"
    sleep_s = SLEEP_S

    def initialize(self) -> None:
        self.set_available(True)

    def plan_subtrajectory(self, trajectory, start_dist_m, end_dist_m, target_lane=None) -> bool:
        time.sleep(type(self).sleep_s)
        return True


class AsksLaneChange(fakes.FillSpeedPlugin):
    """Asks the tactical plug-in once per call, then fills the trajectory like FillSpeed."""

    answers: list = []

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        tactical = self.services.tactical_plugin("SlowLaneChange")
        type(self).answers.append(None if tactical is None else tactical.plan_subtrajectory(trajectory, 0.0, 10.0))
        return super().plan_trajectory(trajectory, expected_entry_speed_mps)


def test_late_tactical_call_counts_as_not_planned_and_does_not_blame_the_caller() -> None:
    AsksLaneChange.answers = []
    alerts: list[str] = []
    manager = PluginManager(lambda name: PluginServices(name=name, tactical_lookup=lambda n: manager.tactical(n)),
                            alert=lambda level, text: alerts.append(text))
    manager.add(SlowLaneChange)
    manager.add(AsksLaneChange)
    manager.initialize_all()
    arbitrator = Arbitrator(manager, ArbitratorParams(plugin_budget_s=BUDGET_S))
    result = arbitrator.plan(0.0, 10.0, now=0.0)
    assert result.ok and AsksLaneChange.answers == [False]
    assert [(c.plugin, c.outcome) for c in result.calls] == [("FillSpeed", "ok")]
    assert manager.handle("FillSpeed").usable
    assert manager.unavailable_plugins() == [
        f"SlowLaneChange: planning call exceeded {BUDGET_S:.2f} s budget (still running)"]
    assert manager.tactical("SlowLaneChange") is None
    assert wait_until(lambda: not manager.handle("SlowLaneChange").worker.busy)


def test_budgets_are_validated() -> None:
    with pytest.raises(GuidanceConfigError, match="loop_budget_s must be a finite number > 0"):
        PluginManager(lambda name: PluginServices(name=name), loop_budget_s=0.0)


def test_budget_scale_multiplies_every_budget() -> None:
    Sleeper.hooks = ("plan_trajectory", "loop")
    Sleeper.sleep_s = 0.1
    try:
        arbitrator, manager, _ = make(Sleeper, fakes.FillSpeedPlugin, budget_scale=10.0, loop_budget_s=BUDGET_S)
        result = arbitrator.plan(0.0, 10.0, now=0.0)  # 0.1 s against 10 x 0.05 s: in time
        assert [c.outcome for c in result.calls if c.plugin == "Sleeper"] == ["ok"]
        manager.tick(0.0)
        assert manager.handle("Sleeper").usable
        assert manager.planning_budget_for(manager.handle("Sleeper")) == pytest.approx(10 * BUDGET_S)
    finally:
        Sleeper.sleep_s = SLEEP_S


# ------------------------------------------------------------------ inline workers (simulated clocks)


def test_inline_call_runs_on_the_caller_thread_and_gives_what_a_direct_call_gives() -> None:
    worker = PluginWorker("w", threaded=False)
    result = worker.call("c", threading.current_thread, (), 1.0)
    assert result.outcome == OK and result.value is threading.current_thread()
    assert worker.call("c", lambda a, b: a + b, (1, 2), 1.0).value == 3
    error = ValueError("boom")

    def raises():
        raise error

    result = worker.call("c", raises, (), 1.0)
    assert result.outcome == RAISED and result.error is error
    assert not worker.busy and worker._thread is None  # no thread was ever started


def test_inline_call_over_budget_is_late_and_already_returned() -> None:
    worker = PluginWorker("w", threaded=False)
    ran = []
    result = worker.call("c", lambda: (time.sleep(2 * BUDGET_S), ran.append(1)), (), BUDGET_S)
    assert result.outcome == LATE and ran == [1]
    assert result.record.done.is_set() and result.record.elapsed_s >= 2 * BUDGET_S
    assert not worker.busy  # the next call may run at once
    assert worker.call("c", lambda: 5, (), 1.0).value == 5


def test_inline_keyboard_interrupt_is_not_swallowed() -> None:
    worker = PluginWorker("w", threaded=False)

    def interrupted():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        worker.call("c", interrupted, (), 1.0)
    assert not worker.busy


def test_inline_time_in_another_plugin_is_charged_to_it_not_the_caller() -> None:
    inner, outer = PluginWorker("inner", threaded=False), PluginWorker("outer", threaded=False)
    inner_results = []

    def outer_call():
        inner_results.append(inner.call("inner", time.sleep, (2 * BUDGET_S,), BUDGET_S))
        return "outer done"

    result = outer.call("outer", outer_call, (), BUDGET_S)
    assert result.outcome == OK and result.value == "outer done"
    assert result.record.nested_s >= 2 * BUDGET_S
    assert inner_results[0].outcome == LATE


def test_inline_plugin_calling_itself_runs_directly_but_a_cycle_through_another_is_busy() -> None:
    a, b = PluginWorker("a", threaded=False), PluginWorker("b", threaded=False)
    result = a.call("outer", lambda: a.call("inner", lambda: 7, (), BUDGET_S), (), 1.0)
    assert result.outcome == OK and result.value.outcome == OK and result.value.value == 7
    ran = []
    result = a.call("outer", lambda: b.call("mid", lambda: a.call("back", ran.append, (1,), 1.0), (), 1.0), (), 1.0)
    assert result.value.value.outcome == BUSY and ran == []  # as a's busy worker thread would answer


def test_inline_manager_marks_a_late_plugin_and_brings_it_back_after_the_cooldown() -> None:
    Sleeper.sleep_s = 2 * BUDGET_S
    try:
        arbitrator, manager, alerts = make(Sleeper, fakes.FillSpeedPlugin, cooldown_s=1.0, threaded_calls=False)
        handle = manager.handle("Sleeper")
        result = arbitrator.plan(0.0, 10.0, now=0.0)
        assert result.ok
        assert [(c.plugin, c.outcome) for c in result.calls] == [("Sleeper", "timeout"), ("FillSpeed", "ok")]
        assert all(m.planner != "Sleeper" for m in result.trajectory.maneuvers())  # late result discarded
        assert not handle.usable and not handle.worker.busy
        took = handle.late.record.elapsed_s
        assert handle.unavailable_reason == f"planning call exceeded {BUDGET_S:.2f} s budget (took {took:.2f} s)"
        assert any("'Sleeper' marked unavailable" in a for a in alerts)
        manager.tick(0.5)  # returned already: the cooldown starts at the first tick
        assert handle.late.retry_at_s == pytest.approx(1.5)
        Sleeper.hooks = ()
        manager.tick(1.5)
        assert handle.usable
        again = arbitrator.plan(0.0, 10.0, now=1.5)
        assert [c.outcome for c in again.calls if c.plugin == "Sleeper"] == ["ok"]
    finally:
        Sleeper.sleep_s = SLEEP_S


def test_inline_in_budget_plan_equals_the_threaded_plan() -> None:
    Sleeper.hooks = ()
    plans = []
    for threaded in (True, False):
        arbitrator, manager, _ = make(Sleeper, fakes.FillSpeedPlugin, threaded_calls=threaded)
        result = arbitrator.plan(0.0, 10.0, now=0.0)
        assert [c.outcome for c in result.calls] == ["ok", "ok"]
        plans.append(result.trajectory.maneuvers())
        manager.terminate_all()
    assert plans[0] == plans[1]


class Spinner(fakes.FillSpeedPlugin):
    """A plug-in whose planning never returns (a busy loop that even catches Exception)."""

    name = "Spinner"

    def plan_trajectory(self, trajectory, expected_entry_speed_mps):
        while True:
            try:
                sum(range(100))
            except Exception:  # a careless plug-in: must not swallow the interruption
                pass


def test_inline_call_that_never_returns_is_interrupted_and_the_plugin_faulted(monkeypatch) -> None:
    import carma.guidance.plugins.deadline as deadline

    monkeypatch.setattr(deadline, "HANG_MIN_S", 0.3)
    worker = PluginWorker("w", threaded=False)
    t0 = time.monotonic()
    result = worker.call("plan_trajectory", Spinner.plan_trajectory, (None, None, 0.0), BUDGET_S)
    assert 0.3 <= time.monotonic() - t0 < 3.0
    assert result.outcome == RAISED and isinstance(result.error, deadline.PluginHung)
    assert "plan_trajectory did not return within 1.0 s" in str(result.error)
    time.sleep(0.3)  # nothing is raised later, after the call was over
    assert worker.call("c", lambda: 5, (), 1.0).value == 5
    # through the manager and the arbitrator: the plan goes on without it, with an alert
    alerts: list[str] = []
    manager = PluginManager(lambda name: PluginServices(name=name), alert=lambda level, text: alerts.append(text),
                            threaded_calls=False)
    manager.add(Spinner)
    manager.add(fakes.FillSpeedPlugin)
    manager.initialize_all()
    arbitrator = Arbitrator(manager, ArbitratorParams(priority=("Spinner", "FillSpeed"), plugin_budget_s=BUDGET_S))
    plan = arbitrator.plan(0.0, 10.0, now=0.0)
    assert plan.ok and [(c.plugin, c.outcome) for c in plan.calls] == [("Spinner", "raised"), ("FillSpeed", "ok")]
    assert not manager.handle("Spinner").usable and any("Spinner" in a and "interrupted" in a for a in alerts)
    manager.terminate_all()
