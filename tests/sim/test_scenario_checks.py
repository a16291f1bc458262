"""Scenarios that cannot lie: routes on the road, no overlapping spawns, one route file
found the same way by every node, CARMA limits in one place (the characteristics)."""

import shutil

import pytest

from carma.sim.roads import ROUTES_DIR
from carma.sim.scenario import (
    dynamics_from_characteristics,
    parse_scenario,
)
from carma.sim.errors import ScenarioError
from carma.sim.vehicles import VehicleDynamics
from carma.core.vehicle import load_vehicle_characteristics


def scenario(vehicles, road="freeway_straight"):
    return parse_scenario({"name": "t", "road": road, "vehicles": vehicles}, "t.yaml")


def test_route_of_another_road_is_rejected_with_the_distance():
    with pytest.raises(ScenarioError) as info:
        scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200, "route": "freeway_long"}])
    message = str(info.value)
    assert message.startswith("t.yaml: key 'vehicles[0].route': route 'freeway_long' leaves road freeway_straight by ")
    assert " m at waypoint 0" in message
    miss = float(message.split(" by ")[1].split(" m ")[0])
    assert miss > 1000.0


def test_route_that_drifts_off_the_road_names_where(tmp_path):
    """A copy of the shipped route whose last waypoint is moved 20 m to the side."""
    import yaml

    doc = yaml.safe_load((ROUTES_DIR / "freeway_straight.yaml").read_text())
    last = doc["waypoints"][-1]
    last["latitude"] += 20.0 / 111_000.0 * 0.5
    last["longitude"] -= 20.0 / 86_000.0 * 0.866
    path = tmp_path / "drift.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ScenarioError, match=r"leaves road freeway_straight by (1\d|2\d)\.\d m at .*waypoint"):
        scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200, "route": str(path)}])


def test_route_of_the_same_road_is_accepted():
    sc = scenario([{"id": "veh1", "lane": 0, "downtrack_m": 200, "route": "freeway_onramp_lane0"}],
                  road="freeway_onramp")
    assert sc.carma_vehicles[0].route == "freeway_onramp_lane0"


def test_overlapping_spawns_are_rejected():
    with pytest.raises(ScenarioError) as info:
        scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200},
                  {"id": "lead", "type": "human", "lane": 1, "downtrack_m": 203}])
    assert str(info.value) == ("t.yaml: key 'vehicles[1].downtrack_m': lead (198.2..203.0 m) overlaps "
                               "vehicles[0] veh1 (195.2..200.0 m) in lane 1 by 1.8 m")


def test_touching_and_other_lane_spawns_are_fine():
    sc = scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200},
                   {"id": "a", "type": "human", "lane": 1, "downtrack_m": 204.8},
                   {"id": "b", "type": "human", "lane": 0, "downtrack_m": 200}])
    assert len(sc.vehicles) == 3


def test_longer_plant_is_rechecked_for_overlap():
    sc = scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200},
                   {"id": "lead", "type": "human", "lane": 1, "downtrack_m": 215}])
    with pytest.raises(ScenarioError, match=r"lead \(194\.0\.\.215\.0 m\) overlaps vehicles\[0\] veh1 .* by 4\.8 m"):
        sc.with_vehicle_dynamics({"lead": VehicleDynamics(length_m=21.0)})


def test_carma_dynamics_limits_move_into_characteristics():
    sc = scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200,
                    "dynamics": {"actuator_lag_s": 1.0, "jerk_limit_mps3": 4.0, "speed_gain_per_s": 2.0},
                    "config": {"characteristics": {"max_accel_mps2": 2.0}}}])
    v = sc.carma_vehicles[0]
    assert v.config["characteristics"] == {"max_accel_mps2": 2.0, "actuator_lag_s": 1.0, "max_jerk_mps3": 4.0}
    assert v.dynamics.speed_gain_per_s == 2.0  # world-only keys stay in dynamics


def test_carma_limit_in_both_places_is_one_line_error():
    with pytest.raises(ScenarioError) as info:
        scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200, "dynamics": {"actuator_lag_s": 1.0},
                   "config": {"characteristics": {"actuator_lag_s": 0.2}}}])
    assert str(info.value) == ("t.yaml: key 'vehicles[0].dynamics.actuator_lag_s': also set as "
                               "config.characteristics.actuator_lag_s; a CARMA vehicle's limits belong "
                               "in config.characteristics only")


def test_human_dynamics_stay_in_the_world():
    sc = scenario([{"id": "h", "type": "human", "lane": 1, "downtrack_m": 200,
                    "dynamics": {"actuator_lag_s": 1.0}}])
    assert sc.vehicles[0].dynamics.actuator_lag_s == 1.0 and sc.vehicles[0].config == {}


def test_plant_from_characteristics():
    truck = load_vehicle_characteristics(ROUTES_DIR.parent / "vehicles" / "truck.yaml")
    base = VehicleDynamics(speed_gain_per_s=1.5, command_timeout_s=0.3)
    d = dynamics_from_characteristics(base, truck)
    assert (d.length_m, d.width_m, d.max_accel_mps2, d.max_decel_mps2, d.jerk_limit_mps3, d.actuator_lag_s) == \
        (21.0, 2.6, 1.0, 5.5, 6.0, 0.8)
    assert (d.speed_gain_per_s, d.command_timeout_s) == (1.5, 0.3)


def test_route_file_path_resolves_to_its_directory_and_name(tmp_path):
    shutil.copy(ROUTES_DIR / "freeway_straight.yaml", tmp_path / "my_route.yaml")
    sc = scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200, "route": str(tmp_path / "my_route.yaml")}])
    from carma.sim.scenario import resolve_route
    resolved = resolve_route(sc.road, sc.carma_vehicles[0], {}, "t.yaml", "vehicles[0]")
    assert resolved.route_name == "freeway_straight"  # the name inside the file
    assert resolved.route_directory == str(tmp_path)


def test_route_name_is_looked_up_in_the_configured_route_directory(tmp_path):
    shutil.copy(ROUTES_DIR / "freeway_straight.yaml", tmp_path / "elsewhere.yaml")
    sc = scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200, "route": "freeway_straight",
                    "config": {"route": {"route_directory": str(tmp_path)}}}])
    assert sc.carma_vehicles[0].route == "freeway_straight"
    with pytest.raises(ScenarioError, match=r"key 'vehicles\[0\].route': no route 'freeway_long' in "):
        scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200, "route": "freeway_long",
                   "config": {"route": {"route_directory": str(tmp_path)}}}])


def test_route_name_in_config_must_match_the_vehicle_route():
    with pytest.raises(ScenarioError, match=r"route_name': 'freeway_long' differs from the vehicle's route"):
        scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200, "route": "freeway_straight",
                   "config": {"route": {"route_name": "freeway_long"}}}])


def test_route_file_shadowed_by_another_of_the_same_name_is_rejected(tmp_path):
    """The route node loads the directory; the first file holding the name wins."""
    shutil.copy(ROUTES_DIR / "freeway_straight.yaml", tmp_path / "a_first.yaml")
    shutil.copy(ROUTES_DIR / "freeway_straight.yaml", tmp_path / "b_mine.yaml")
    with pytest.raises(ScenarioError, match=r"a_first.yaml in the same directory also holds route 'freeway_straight'"):
        scenario([{"id": "veh1", "lane": 1, "downtrack_m": 200, "route": str(tmp_path / "b_mine.yaml")}])
