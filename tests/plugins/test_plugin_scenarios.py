"""The built-in plug-ins in full-platform scenarios: physical outcomes (one seed each; the
20-seed figures are in docs/BENCHMARKS.md)."""

from __future__ import annotations

import yaml

from carma.session import build_session
from carma.sim.scenario import SCENARIOS_DIR

# Under CPU contention from other processes the wall-clock planning budget could mark a
# plug-in unavailable; these tests are about the plug-ins' decisions, not the budget.
_BUDGET = "guidance.plugin_budget_s=5"


def _run(scenario, seed: int, duration_s: float, probe_vehicle: str):
    runner = build_session(scenario, seed=seed, overrides=_overrides(scenario))
    ctx = runner.build()
    world = runner.world_node.world
    trace = []
    t = 0.0
    while t < duration_s - 1e-9:
        ctx.spin_for(0.5)
        t += 0.5
        if probe_vehicle in world.vehicle_ids:
            trace.append(world.truth([probe_vehicle])[0])
    report = runner.report(0.0)
    for metric in runner.vehicle_metrics:
        report["vehicles"].setdefault(metric.vehicle_id, {}).update(metric.finish())
    runner.ctx.shutdown()
    return report, trace, list(world.event_log)


def _overrides(scenario) -> list[str]:
    from carma.sim.runner import load_scenario

    return [f"{v.id}.{_BUDGET}" for v in load_scenario(scenario).carma_vehicles]


def test_yield_with_a_lagging_actuator_does_not_collide(tmp_path) -> None:
    doc = yaml.safe_load((SCENARIOS_DIR / "yield.yaml").read_text())
    for vehicle in doc["vehicles"]:
        vehicle.setdefault("dynamics", {})["actuator_lag_s"] = 1.0
    path = tmp_path / "yield_lag.yaml"
    path.write_text(yaml.safe_dump(doc))
    report, _trace, events = _run(str(path), seed=101, duration_s=35.0, probe_vehicle="veh1")
    assert report["collisions"] == 0
    assert any(e.kind == "lane_change_completed" and e.vehicle_ids == ("veh2",) for e in events)  # the cut-in happened


def test_onramp_merge_leaves_the_acceleration_lane_before_it_ends_and_stays_on_route() -> None:
    report, trace, _events = _run("onramp_merge", seed=102, duration_s=45.0, probe_vehicle="veh1")
    assert report["collisions"] == 0
    assert "LEFT_ROUTE" not in report["vehicles"]["veh1"]["route_events"]
    assert max(t.s_m for t in trace if t.road_lane == 0) < 700.0
    assert trace[-1].road_lane == 1
