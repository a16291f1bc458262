"""The operator's speed-limit schedule: validated at load, published on ``ui/speed_limit`` at
its times (from the operator's time origin); a ``speed_disturbance`` on a CARMA vehicle
becomes that schedule, and the vehicle's true speed follows the profile through its platform."""

from __future__ import annotations

import textwrap

import pytest

from carma.core import Context, Node
from carma.core.errors import ConfigError
from carma.msgs import carma_msgs
from carma.sim.errors import ScenarioError
from carma.sim.events import SpeedDisturbance
from carma.sim.operator import SimOperatorNode, SpeedLimitEntry
from carma.sim.scenario import build_world, load_scenario, operator_speed_limits


class Listener(Node):
    """Records every OperatorSpeedLimit on /veh1/ui/speed_limit with its receive time."""

    def on_configure(self) -> None:
        self.seen: list[tuple[float, object]] = []
        self.create_subscription(carma_msgs.OperatorSpeedLimit, "/veh1/ui/speed_limit",
                                 lambda m: self.seen.append((self.now(), m)))


def _operator(params, start_s: float = 0.0):
    ctx = Context.simulated(start_s=start_s)
    listener = ctx.add_node(Listener, "listener", "/test")
    operator = ctx.add_node(SimOperatorNode, "operator", "/veh1/ui", params, params_source="scenario.yaml: operator")
    return ctx, listener, operator


def test_the_operator_publishes_each_limit_at_its_time_in_order():
    schedule = [{"at_s": 4.0, "speed_mps": None},
                {"at_s": 1.5, "speed_mps": 20.0, "decel_mps2": 2.0},
                {"at_s": 2.25, "speed_mps": 25.0, "accel_mps2": 1.0}]
    ctx, listener, operator = _operator({"engage_at_s": None, "speed_limits": schedule})
    ctx.spin_until(10.0)
    got = [(t, m.active, m.speed_mps, m.accel_mps2, m.decel_mps2) for t, m in listener.seen]
    assert got == [(1.5, True, 20.0, 0.0, 2.0), (2.25, True, 25.0, 1.0, 0.0), (4.0, False, 0.0, 0.0, 0.0)]
    assert all(m.source == "/veh1/ui/operator" for _, m in listener.seen)
    assert [t for t, _ in operator.speed_limits_sent] == [1.5, 2.25, 4.0]
    ctx.shutdown()


def test_the_schedule_counts_from_the_time_origin_the_session_sets():
    ctx, listener, operator = _operator({"engage_at_s": None, "speed_limits": [{"at_s": 2.0, "speed_mps": 10.0}]},
                                        start_s=1000.0)
    ctx.spin_until(1001.0)
    operator.time_origin_s = 1001.0  # the run starts a second after configure (as a session does)
    ctx.spin_until(1002.5)
    assert listener.seen == []
    ctx.spin_until(1003.5)
    assert [t for t, _ in listener.seen] == [1003.0]
    ctx.shutdown()


def test_an_entry_already_due_when_the_origin_is_set_goes_out_at_once():
    ctx, listener, operator = _operator({"engage_at_s": None, "speed_limits": [{"at_s": 0.0, "speed_mps": 25.0}]})
    ctx.spin_until(1.0)
    assert [(t, m.speed_mps) for t, m in listener.seen] == [(0.0, 25.0)]
    ctx.shutdown()


@pytest.mark.parametrize("entries,key,reason", [
    ([{"at_s": -1.0, "speed_mps": 20.0}], "speed_limits[0].at_s", "below the minimum"),
    ([{"at_s": 1.0, "speed_mps": -3.0}], "speed_limits[0].speed_mps", "below the minimum"),
    ([{"at_s": 1.0, "speed_mps": 20.0}, {"at_s": 2.0, "speed_mps": 20.0, "decel_mps2": -1.0}],
     "speed_limits[1].decel_mps2", "below the minimum"),
    ([{"at_s": 1.0, "speed_mps": float("nan")}], "speed_limits[0]", "speed_mps must be finite"),
    ([{"at_s": 1.0, "speed_mps": 20.0, "accel_mps2": float("inf")}], "speed_limits[0]", "accel_mps2 must be finite"),
    ([{"at_s": 1.0, "speed_mps": None, "accel_mps2": 1.0}], "speed_limits[0]", "a clear .* takes no accel"),
    ([{"at_s": 1.0, "speed": 20.0}], "speed_limits[0].speed", "unknown key"),
    ([{"speed_mps": 20.0}], "speed_limits[0].at_s", "required key is missing"),
    ([{"at_s": 3.0, "speed_mps": 20.0}, {"at_s": 3.0, "speed_mps": None}], "scenario.yaml", "two speed_limits entries at 3.0 s"),
    ({"at_s": 1.0}, "speed_limits", "expected a list"),
])
def test_a_bad_schedule_is_refused_at_load_in_one_line(entries, key, reason):
    ctx = Context.simulated()
    with pytest.raises(ConfigError, match=reason) as info:
        ctx.add_node(SimOperatorNode, "operator", "/veh1/ui", {"speed_limits": entries},
                     params_source="scenario.yaml: operator")
    assert key in str(info.value) and "\n" not in str(info.value)
    ctx.shutdown()


# ---------------------------------------------------------------------------- the scenario side
BASE = """
name: t
road: freeway_long
duration_s: 60
vehicles:
  - id: veh1
    type: carma
    lane: 0
    downtrack_m: 50
    speed_mps: 25
    config:
      operator: {engage_at_s: 1.0, speed_limits: [{at_s: 0.0, speed_mps: 25.0}]}
  - {id: lead, type: human, lane: 1, downtrack_m: 200, speed_mps: 25}
events:
  - {type: speed_disturbance, vehicle: veh1, at_s: 20, target_speed_mps: 20, change_rate_mps2: 2.0,
     hold_s: 20, return_rate_mps2: 1.0, return_speed_mps: 25}
"""


def _write(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_the_disturbance_becomes_the_operator_schedule_timed_from_the_initial_speed():
    d = SpeedDisturbance("veh1", 60.0, 20.0, 2.0, 20.0, 1.0, 25.0)
    assert operator_speed_limits(d, 25.0) == [
        {"at_s": 60.0, "speed_mps": 20.0, "accel_mps2": 2.0, "decel_mps2": 2.0},
        {"at_s": 82.5, "speed_mps": 25.0, "accel_mps2": 1.0, "decel_mps2": 1.0},  # 60 + 5/2 + 20
        {"at_s": 87.5, "speed_mps": None}]  # back after 5/1 s: cleared
    # without return_speed_mps the vehicle comes back to its initial speed; a limit in force before returns
    d = SpeedDisturbance("veh1", 10.0, 10.0, 2.5, 5.0, 0.5)
    assert operator_speed_limits(d, 20.0, SpeedLimitEntry(0.0, 22.0, 0.3, 0.0)) == [
        {"at_s": 10.0, "speed_mps": 10.0, "accel_mps2": 2.5, "decel_mps2": 2.5},
        {"at_s": 19.0, "speed_mps": 20.0, "accel_mps2": 0.5, "decel_mps2": 0.5},
        {"at_s": 39.0, "speed_mps": 22.0, "accel_mps2": 0.3, "decel_mps2": 0.0}]


def test_a_carma_vehicle_s_disturbance_goes_to_its_operator_and_a_human_s_stays_the_world_s(tmp_path):
    sc = load_scenario(_write(tmp_path, BASE + """
  - {type: speed_disturbance, vehicle: lead, at_s: 5, target_speed_mps: 15}
"""))
    veh1 = sc.carma_vehicles[0]
    assert veh1.config["operator"]["speed_limits"] == [
        {"at_s": 0.0, "speed_mps": 25.0},
        {"at_s": 20.0, "speed_mps": 20.0, "accel_mps2": 2.0, "decel_mps2": 2.0},
        {"at_s": 42.5, "speed_mps": 25.0, "accel_mps2": 1.0, "decel_mps2": 1.0},
        {"at_s": 47.5, "speed_mps": 25.0, "accel_mps2": 0.0, "decel_mps2": 0.0}]  # the standing limit again
    assert [e.vehicle_id for e in sc.events] == ["veh1", "lead"]
    world = build_world(sc, seed=1)
    speeds = []
    while world.time_s < 30.0 - 1e-9:
        world.step()
        speeds.append({t.vehicle_id: t.speed_mps for t in world.truth(["veh1", "lead"])})
    announced = [(round(e.time_s, 1), e.vehicle_ids) for e in world.event_log if e.kind == "speed_disturbance"]
    assert announced == [(5.0, ("lead",)), (20.0, ("veh1",))]
    assert speeds[-1]["lead"] == pytest.approx(15.0, abs=0.1)  # the world drives the human's profile
    # world alone, nobody engaged: veh1's human drives it; the world does not script its speed
    assert min(s["veh1"] for s in speeds[200:]) > 23.0


def test_a_bad_given_schedule_is_reported_against_the_scenario_file(tmp_path):
    text = BASE.replace("speed_limits: [{at_s: 0.0, speed_mps: 25.0}]", "speed_limits: [{at_s: 0.0, speed: 25.0}]")
    with pytest.raises(ScenarioError, match=r"vehicles\[0\].config.operator.speed_limits\[0\].speed.*unknown key"):
        load_scenario(_write(tmp_path, text))


def test_a_carma_vehicle_follows_the_disturbance_through_its_operator_s_speed_limit(tmp_path):
    """The whole platform: the true speed follows 25 -> 20 (2 m/s^2) -> hold 20 s -> 25 (1 m/s^2)."""
    from carma.session import Session

    session = Session(load_scenario(_write(tmp_path, BASE)), seed=1)
    ctx = session.runner.build()
    trace: list[tuple[float, float]] = []

    class Truth(Node):
        def on_configure(self) -> None:
            self.create_subscription(carma_msgs.SimVehicleTruth, "/veh1/sim/truth",
                                     lambda m: trace.append((self.now(), m.speed_mps)))

    ctx.add_node(Truth, "truth", "/test")
    origin = ctx.now()
    for operator in session.operators.values():
        operator.time_origin_s = origin
    try:
        ctx.spin_until(origin + 60.0)
    finally:
        ctx.shutdown()
    operator = session.operators["veh1"]
    assert [t for t, _ in operator.speed_limits_sent] == [0.0, 20.0, 42.5, 47.5]
    speed = {round(t - origin, 1): v for t, v in trace}
    assert all(abs(speed[round(20.0 - 3.0 + 0.1 * k, 1)] - 25.0) < 0.3 for k in range(30))  # before
    hold = [speed[round(25.0 + 0.1 * k, 1)] for k in range(175)]  # 25-42.5 s: the hold at 20
    assert max(abs(v - 20.0) for v in hold) < 1.0
    assert speed[21.0] == pytest.approx(23.0, abs=1.0)  # braking at about 2 m/s^2
    assert speed[45.0] == pytest.approx(22.5, abs=1.0)  # back up at about 1 m/s^2 from 42.5 s
    after = [speed[round(50.0 + 0.1 * k, 1)] for k in range(100)]  # 50-60 s
    assert max(abs(v - 25.0) for v in after) < 0.5
    assert operator.engaged_at_s is not None and operator.disengagements == 0
