"""Sessions: configure failures stop the run honestly, the world's CARMA plants come from
the vehicles' characteristics, one route file for every node, stop() gives an
interrupted report, real-time reports use run seconds."""

import pytest

from carma.core import Node
from carma.msgs import carma_msgs
from carma.session import Session, StackConfigureError, run_session
from carma.sim.roads import ROUTES_DIR


def test_unknown_plugin_parameter_stops_the_session_with_one_line():
    session = Session("cruise", overrides=["veh1.guidance.plugin_params.LaneChange.negotiaton_wait_s=5"])
    with pytest.raises(StackConfigureError) as info:
        session.run(5.0)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("veh1: guidance failed to configure: ")
    assert "negotiaton_wait_s" in message
    assert info.value.exit_code != 0
    report = info.value.report
    assert report["sim_time_s"] == 0.0
    assert report["vehicles"]["veh1"]["node_failures"] == [message]


def test_unknown_plugin_stops_the_session():
    with pytest.raises(StackConfigureError, match=r"^veh1: guidance failed to configure: "):
        Session("cruise", overrides=["veh1.guidance.plugins=[Foo]"]).run(5.0)


class _Truth(Node):
    def on_configure(self):
        self.got = []
        self.create_subscription(carma_msgs.SimVehicleTruth, "/veh1/sim/truth", self.got.append)


def _world_plant(session):
    ctx = session.runner.build()
    tap = ctx.add_node(_Truth, "truth_tap")
    ctx.spin_for(0.3)
    plant = session.runner.scenario.vehicles[0].dynamics
    length = tap.got[-1].length_m
    ctx.shutdown()
    return plant, length


def _one_vehicle(tmp_path, downtrack_m=200):
    path = tmp_path / "one.yaml"
    path.write_text(f"name: one\nroad: freeway_straight\nvehicles:\n"
                    f"  - {{id: veh1, lane: 1, downtrack_m: {downtrack_m}, speed_mps: 20}}\n")
    return path


def test_set_vehicle_truck_gives_a_truck_in_the_world(tmp_path):
    plant, length = _world_plant(Session(_one_vehicle(tmp_path), overrides=["veh1.vehicle=truck"]))
    assert length == 21.0
    assert (plant.max_accel_mps2, plant.max_decel_mps2, plant.jerk_limit_mps3, plant.actuator_lag_s) == \
        (1.0, 5.5, 6.0, 0.8)


def test_characteristics_set_on_the_command_line_reach_the_world(tmp_path):
    plant, length = _world_plant(Session(_one_vehicle(tmp_path), overrides=["veh1.characteristics.actuator_lag_s=1.0"]))
    assert plant.actuator_lag_s == 1.0 and length == 4.8 and plant.max_decel_mps2 == 8.0


def test_a_truck_that_does_not_fit_its_spawn_is_rejected(tmp_path):
    from carma.sim.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"key 'vehicles\[0\].downtrack_m': 15.0 m is not on lane 1 "
                                            r"\(front bumper must be in 21.0\.\..* m for a 21.0 m vehicle\)"):
        Session(_one_vehicle(tmp_path, downtrack_m=15), overrides=["veh1.vehicle=truck"])


def test_route_file_path_is_honoured_by_every_node(tmp_path):
    text = (ROUTES_DIR / "freeway_straight.yaml").read_text().replace("name: freeway_straight", "name: my_route")
    (tmp_path / "mine.yaml").write_text(text)
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"name: s\nroad: freeway_straight\nvehicles:\n"
                        f"  - {{id: veh1, lane: 1, downtrack_m: 200, speed_mps: 20, route: {tmp_path / 'mine.yaml'}}}\n")
    session = Session(scenario)
    ctx = session.runner.build()
    stack = session.stacks["veh1"]
    assert stack.route.name == "my_route"
    assert stack.nodes["route"].params.route_name == "my_route"
    assert stack.nodes["route"].params.route_directory == str(tmp_path)
    ctx.spin_for(3.0)
    assert stack.nodes["route"].worker.state.name == "FOLLOWING_ROUTE"
    # guidance follows the route node's active route: the same shared route object
    assert stack.nodes["guidance"].host.route.route is stack.route
    ctx.shutdown()


def test_stop_ends_the_run_with_an_interrupted_report():
    session = Session("cruise")
    ctx = session.runner.build()
    ctx.executor.call_at(2.0, session.stop)
    report = session.run(10.0)
    assert report["interrupted"] is True
    assert 1.8 <= report["sim_time_s"] <= 2.1
    assert report["vehicles"]["veh1"]["distance_m"] > 30.0


def test_a_full_run_is_not_interrupted():
    report = run_session("cruise", duration_s=1.0)
    assert report["interrupted"] is False and report["sim_time_s"] == 1.0


def test_realtime_report_times_are_run_seconds():
    report = run_session("cruise", duration_s=4.0, realtime=True)
    v = report["vehicles"]["veh1"]
    assert 3.5 < report["sim_time_s"] < 4.5
    times = [a["t_s"] for a in v["alert_messages"]] + list(v["first_plan_by_planner_s"].values())
    if v["first_engaged_s"] is not None:
        times.append(v["first_engaged_s"])
        assert v["first_engaged_s"] >= 2.0  # the operator presses at engage_at_s of the run
    assert times  # the interface manager always says DRIVERS_READY or NOT_READY
    assert all(-1.0 <= t < 5.0 for t in times), times
