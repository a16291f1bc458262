"""The world node when ticks come late (real time): whole fixed steps, no motion lost, overruns
reported; and a short end-to-end real-time session."""

from __future__ import annotations

import pytest

from carma import msgs
from carma.core import Node
from carma.msgs import carma_msgs
from carma.sim.runner import ScenarioRunner
from carma.sim.scenario import parse_scenario

SCENARIO = {
    "name": "catchup",
    "road": "arterial_signal",
    "duration_s": 10.0,
    "vehicles": [
        {"id": "veh1", "type": "carma", "lane": 0, "downtrack_m": 400, "speed_mps": 15},
        {"id": "veh2", "type": "carma", "lane": 1, "downtrack_m": 300, "speed_mps": 12},
    ],
}


class TruthProbe(Node):
    def on_configure(self):
        self.got = []
        self.create_subscription(carma_msgs.SimVehicleTruth, "/veh1/sim/truth", self.got.append)


def hand_driven(**params):
    """A world node on a simulated clock whose ticks the test makes by hand (the timer is
    cancelled), so the clock can jump as a late wall-clock tick would see it."""
    runner = ScenarioRunner(parse_scenario(SCENARIO, "<catchup>"), seed=4)
    ctx = runner.build()
    node = runner.world_node
    for key, value in params.items():
        setattr(node.params, key, value)
    for timer in node._timers:
        timer.cancel()
    probe = ctx.add_node(TruthProbe, "probe", namespace="/test")
    return ctx, node, probe


def tick_at(ctx, node, t_s: float) -> None:
    ctx.executor.clock.set(t_s)
    node._tick()
    ctx.executor.spin_once()  # deliver what the tick published


def positions(node):
    return {t.vehicle_id: (t.s_m, t.speed_mps) for t in node.world.truth()}


def test_late_tick_integrates_every_step_the_clock_advanced():
    ctx, node, probe = hand_driven()
    ref_ctx, ref, _ = hand_driven()
    tick_at(ctx, node, 0.1)
    tick_at(ctx, node, 0.45)  # 0.35 s later: three whole steps due, 0.05 s not yet
    assert node.world.steps == 4 and node.world.time_s == pytest.approx(0.4)
    for k in range(1, 5):
        tick_at(ref_ctx, ref, 0.1 * k)
    assert positions(node) == positions(ref)  # the same fixed steps: no motion lost
    t = node.timing
    assert (t["overruns"], t["catchup_steps"]) == (1, 2)
    assert t["worst_lag_s"] == pytest.approx(0.25)
    assert t["behind_s"] == pytest.approx(0.05) and t["dropped_s"] == 0.0
    # truth describes the world time reached, not the clock
    assert msgs.to_seconds(probe.got[-1].header.stamp) == pytest.approx(0.4)
    tick_at(ctx, node, 0.5)
    assert node.world.time_s == pytest.approx(0.5) and node.timing["overruns"] == 1
    assert msgs.to_seconds(probe.got[-1].header.stamp) == pytest.approx(0.5)
    report = node.timing_report()
    assert report["integrated_s"] == pytest.approx(0.5) and report["integrated_fraction"] == 1.0
    ctx.shutdown()
    ref_ctx.shutdown()


def test_catch_up_is_bounded_per_tick_and_finished_on_the_next_ticks():
    ctx, node, _ = hand_driven(max_catchup_steps=5)
    tick_at(ctx, node, 0.1)
    tick_at(ctx, node, 1.2)  # 11 steps due: 5 now
    assert node.world.steps == 6
    assert node.timing["behind_s"] == pytest.approx(0.6)
    tick_at(ctx, node, 1.25)  # still 6 due: 5 more
    assert node.world.steps == 11
    tick_at(ctx, node, 1.3)
    assert node.world.time_s == pytest.approx(1.3)
    assert node.timing["dropped_s"] == 0.0 and node.timing_report()["integrated_fraction"] == 1.0
    ctx.shutdown()


def test_time_beyond_max_lag_is_dropped_and_counted():
    ctx, node, _ = hand_driven(max_catchup_steps=5, max_lag_s=1.0)
    tick_at(ctx, node, 0.1)
    tick_at(ctx, node, 10.1)  # 100 steps due: 5 now, 1 s may stay behind, the rest is given up
    t = node.timing
    assert node.world.steps == 6
    assert t["dropped_s"] == pytest.approx(10.1 - 0.6 - 1.0)
    assert t["behind_s"] == pytest.approx(1.0)
    report = node.timing_report()
    assert report["clock_s"] == pytest.approx(10.1)
    assert report["integrated_fraction"] == pytest.approx(0.6 / 10.1, abs=1e-6)
    ctx.shutdown()


def test_final_catch_up_integrates_everything_due_without_dropping():
    ctx, node, _ = hand_driven(max_catchup_steps=5, max_lag_s=1.0)
    tick_at(ctx, node, 0.1)
    ctx.executor.clock.set(10.1)
    assert node.catch_up() == 100
    assert node.world.time_s == pytest.approx(10.1)
    assert node.timing["dropped_s"] == 0.0 and node.timing_report()["integrated_fraction"] == 1.0
    ctx.shutdown()


def test_on_the_simulated_clock_every_tick_is_one_step_and_nothing_is_late():
    runner = ScenarioRunner(parse_scenario(SCENARIO, "<catchup>"), seed=4)
    runner.run(3.0)
    node = runner.world_node
    assert node.world.steps == 30
    assert node.timing == {"ticks": 30, "overruns": 0, "catchup_steps": 0, "worst_lag_s": 0.0,
                           "behind_s": node.timing["behind_s"], "dropped_s": 0.0}
    assert node.timing["behind_s"] < 1e-6
    runner.ctx.shutdown()


def test_realtime_runner_reports_integrated_time_and_stalls():
    runner = ScenarioRunner(parse_scenario(SCENARIO, "<catchup>"), seed=4, realtime=True)
    report = runner.run(1.0)
    rt = report["realtime"]
    assert rt["integrated_s"] == pytest.approx(report["sim_time_s"])
    assert rt["integrated_fraction"] >= 0.999
    assert rt["dropped_s"] == 0.0
    assert {"overruns", "catchup_steps", "worst_lag_s", "stalls", "worst_stall_s"} <= set(rt)
    assert report["sim_time_s"] >= 0.9
    runner.ctx.shutdown()


def test_realtime_session_keeps_driving_past_a_plugin_that_sleeps_2_s():
    """End to end on the wall clock: the sleeping plug-in is left behind with its reason;
    drivers stay OPERATIONAL, guidance stays engaged, the world integrates every step."""
    import sys
    from pathlib import Path

    from carma.session import build_session

    guidance_tests = str(Path(__file__).resolve().parents[1] / "guidance")
    if guidance_tests not in sys.path:
        sys.path.insert(0, guidance_tests)
    # a 0.5 s budget: on a loaded machine the built-ins stay within it, the 2 s sleeper never
    runner = build_session("cruise", seed=1, realtime=True,
                           overrides=["veh1.guidance.extra_plugins.Sleepy=slow_plugins:SleepyPlugin",
                                      "veh1.guidance.plugin_budget_s=0.5"])
    try:
        report = runner.run(5.0)
        stack = runner.stacks["veh1"]
        guidance = stack.nodes["guidance"]
        manager = guidance.plugin_manager
        sleepy = manager.handle("Sleepy")
        assert guidance.state_machine.state.name == "ENGAGED"
        assert sleepy.plugin.calls >= 1 and sleepy.plugin.max_active_calls == 1
        assert any(r.startswith("Sleepy: planning call exceeded 0.50 s budget") for r in manager.unavailable_plugins())
        assert guidance.plan_count >= 1
        assert all(m.planner != "Sleepy" for m in guidance.executor.current.maneuvers())
        drivers = stack.nodes["interface_manager"].monitor.drivers()
        assert drivers and all(d.status_name == "OPERATIONAL" for d in drivers), [d.describe() for d in drivers]
        assert report["vehicles"]["veh1"]["distance_m"] > 50.0
        rt = report["realtime"]
        assert rt["integrated_fraction"] >= 0.999 and rt["dropped_s"] == 0.0
        assert rt["worst_stall_s"] < 1.0  # no 2 s stall: the executor never waited for the sleeper
    finally:
        runner.ctx.shutdown()
