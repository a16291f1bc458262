"""Scenario files: shipped ones load; bad ones are rejected naming file, key and reason."""

import textwrap

import pytest

from carma.core.errors import ConfigError
from carma.sim.errors import ScenarioError
from carma.sim.events import DriverFault, SpeedDisturbance
from carma.sim.scenario import build_world, load_scenario, scenario_names

BASE = """
name: t
road: freeway_straight
vehicles:
  - {id: veh1, type: carma, lane: 1, downtrack_m: 200, speed_mps: 20}
"""


def _write(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


@pytest.mark.parametrize("name", scenario_names())
def test_shipped_scenarios_load_and_build(name):
    sc = load_scenario(name)
    world = build_world(sc, seed=1)
    assert sc.name == name
    assert [v for v in world.carma_ids] == [v.id for v in sc.carma_vehicles]


def test_minimal_scenario_defaults(tmp_path):
    sc = load_scenario(_write(tmp_path, BASE))
    assert sc.step_s == 0.1 and sc.duration_s == 60.0
    assert sc.carma_vehicles[0].route == "freeway_straight"
    assert sc.radio.dsrc.range_m == 300.0


def test_events_are_typed(tmp_path):
    sc = load_scenario(_write(tmp_path, BASE + """
events:
  - {type: driver_fault, vehicle: veh1, at_s: 5, device: radar, kind: fault, duration_s: 2}
  - {type: radio_degradation, at_s: 1, duration_s: 3, extra_loss: 0.5}
"""))
    assert sc.events == (DriverFault("veh1", 5.0, "radar", "fault", 2.0),)
    assert sc.degradations[0].end_s == 4.0


@pytest.mark.parametrize("extra, key, reason", [
    ("colour: red\n", "colour", "unknown key"),
    ("duration_s: fast\n", "duration_s", "expected a number"),
    ("step_s: 2.0\n", "step_s", "above the maximum"),
    ("world: {collision_policy: bounce}\n", "world.collision_policy", "not one of"),
    ("radio: {dsrc: {range_m: -5}}\n", "radio.dsrc", "range_m"),
    ("traffic: {flows: [{lane: 7, rate_vph: 100, entry_speed_mps: 20}]}\n",
     "traffic.flows[0].lane", "lanes 0..2"),
    ("events: [{type: teleport, at_s: 1}]\n", "events[0].type", "'teleport' is not one of"),
    ("events: [{type: brake_tap, vehicle: ghost, at_s: 1}]\n", "events[0].vehicle",
     "not a CARMA vehicle"),
    ("events: [{type: driver_fault, vehicle: veh1, at_s: 1, device: toaster}]\n", "events[0]",
     "device 'toaster'"),
    ("events: [{type: speed_disturbance, vehicle: veh1, at_s: 1}]\n", "events[0].target_speed_mps",
     "required key is missing"),
])
def test_bad_scenarios_rejected_with_file_key_and_reason(tmp_path, extra, key, reason):
    path = _write(tmp_path, BASE + extra)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message and f"'{key}" in message and reason in message, message


@pytest.mark.parametrize("vehicles, key, reason", [
    ("[{id: veh1, lane: 1, downtrack_m: 200}, {id: veh1, lane: 0, downtrack_m: 300}]",
     "vehicles[1].id", "duplicate"),
    ("[{id: veh1, lane: 3, downtrack_m: 200}]", "vehicles[0].lane", "lanes 0..2"),
    ("[{id: veh1, lane: 1, downtrack_m: 5000}]", "vehicles[0].downtrack_m", "not on lane 1"),
    ("[{id: veh1, lane: 1, downtrack_m: 200, route: nowhere}]", "vehicles[0].route", "no route"),
    ("[{id: h, type: human, lane: 1, downtrack_m: 200, config: {a: 1}}]", "vehicles[0]",
     "carma vehicles only"),
    ("[{id: veh1, lane: 1, downtrack_m: 200, dynamics: {actuator_lag_s: -1}}]",
     "vehicles[0].dynamics", "actuator_lag_s"),
])
def test_bad_vehicles_rejected(tmp_path, vehicles, key, reason):
    path = _write(tmp_path, f"name: t\nroad: freeway_straight\nvehicles: {vehicles}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert f"'{key}" in message and reason in message, message


def test_scenario_error_is_a_config_error_and_unknown_name_lists_shipped():
    with pytest.raises(ConfigError, match="no such scenario.*freeway_idm"):
        load_scenario("no_such_scenario")


def test_unknown_road_rejected(tmp_path):
    with pytest.raises(ScenarioError, match="key 'road': unknown road 'moon'"):
        load_scenario(_write(tmp_path, "name: t\nroad: moon\n"))


def test_speed_disturbance_may_target_a_named_human(tmp_path):
    sc = load_scenario(_write(tmp_path, BASE + """
  - {id: lead, type: human, lane: 1, downtrack_m: 260, speed_mps: 20}
events:
  - {type: speed_disturbance, vehicle: lead, at_s: 3, target_speed_mps: 10}
"""))
    assert isinstance(sc.events[0], SpeedDisturbance)
