"""The traffic-signal scenarios: the MAP geometry matches the road, and a CARMA vehicle with
the TrafficSignal plug-in crosses without a red violation where a plain one runs the red."""

from __future__ import annotations

import numpy as np
import pytest

from carma.core.params import load_yaml
from carma.environment.geometry import LocalFrame
from carma.session import Session
from carma.sim.road_catalog import get_road
from carma.sim.scenario import load_scenario, parse_scenario


@pytest.mark.parametrize("name", ["traffic-signal", "traffic-signal-actuated"])
def test_map_lane_points_are_the_road_lane_centres(name):
    scenario = load_scenario(name)
    road = get_road(scenario.road.name)
    app = scenario.infrastructure[0].apps[0]
    frame = LocalFrame(road.reference[0])
    plan = road.signals[0]
    assert app["intersection_id"] == plan.intersection_id
    ref = road.stop_line_point(plan.groups[0])
    assert (app["ref_latitude_deg"], app["ref_longitude_deg"]) == pytest.approx((ref.latitude_deg, ref.longitude_deg),
                                                                                abs=1e-7)
    for k, lane in enumerate(app["lanes"]):
        for key, s_m in (("stop", plan.groups[0].stop_line_m), ("upstream", plan.groups[0].stop_line_m - 250.0)):
            d = float(road.lane_center_offset_m(np.array([k]), np.array([s_m]))[0])
            lat, lon, _ = road.to_geodetic(s_m, d)
            e1, n1, _ = frame.to_enu(lat, lon, 95.0)
            e2, n2, _ = frame.to_enu(lane[f"{key}_latitude_deg"], lane[f"{key}_longitude_deg"], 95.0)
            assert np.hypot(e1 - e2, n1 - n2) < 0.05


def _session(name, offset_s=None, plugins_off=False):
    sc = load_scenario(name)
    data = load_yaml(sc.source, what="scenario file")
    if offset_s is not None:
        data["infrastructure"][0]["apps"][0]["offset_s"] = offset_s
    if plugins_off:
        data["vehicles"][0]["config"] = {"operator": {"plugins_off": ["TrafficSignal"]}}
    return Session(parse_scenario(data, sc.source), seed=3)


def _plugin(session):
    manager = session.stacks["veh1"].nodes["guidance"].plugin_manager
    return next(h.plugin for h in manager._handles.values() if h.name == "TrafficSignal")


def test_fixed_time_red_at_arrival_glides_through_on_green_plain_vehicle_runs_red():
    # offset 30 s: red until 30 s, when veh1 would reach the line at the limit
    session = _session("traffic-signal", offset_s=30.0)
    report = session.run(45.0)
    [approach] = report["vehicles"]["veh1"]["signal_approaches"]
    assert approach["red_violations"] == 0 and approach["passed"] and approach["stops"] == 0
    kinds = {d[3] for d in _plugin(session).decisions}
    assert "glide" in kinds
    assert report["signals"]["red_violations_total"] == 0
    plain = _session("traffic-signal", offset_s=30.0, plugins_off=True).run(45.0)
    assert plain["vehicles"]["veh1"]["signal_approaches"][0]["red_violations"] == 1
    assert plain["events"]["red_violation"] >= 1


def test_actuated_controller_heard_the_vehicle_and_it_crossed_legally():
    session = _session("traffic-signal-actuated")
    controller = session.runner.build().nodes["/rsu1/signal_controller"]
    report = session.run(45.0)
    [approach] = report["vehicles"]["veh1"]["signal_approaches"]
    assert approach["red_violations"] == 0 and approach["passed"]
    assert controller.stats["detections"] > 0 and controller.stats["spat_sent"] >= 440
    assert controller.stats["map_sent"] >= 44
