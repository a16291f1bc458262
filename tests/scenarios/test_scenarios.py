"""The shipped scenarios end to end: the whole platform per CARMA vehicle in the simulated world.

Physical outcomes are asserted (limits held, NACK then lane change, yielded without collision),
as the acceptance of issues 3-6 states them.  Each run is seconds of wall time."""

import pytest

from carma.core import Node
from carma.msgs import carma_msgs
from carma.session import build_session, run_session


@pytest.fixture(scope="module")
def cruise():
    return run_session("cruise", seed=11)


def test_cruise_tracks_the_plan(cruise):
    v = cruise["vehicles"]["veh1"]
    assert v["speed_tracking_samples"] > 1000
    assert v["speed_tracking_rms_mps"] < 0.5


def test_cruise_never_exceeds_the_configured_acceleration_limits(cruise):
    v = cruise["vehicles"]["veh1"]
    assert 1.0 < v["max_accel_mps2"] <= 2.0 + 1e-6
    assert 1.0 < v["max_decel_mps2"] <= 0.8 * 3.0 + 1e-6  # plans use 0.8 x the car's comfort decel


def test_cruise_disengages_at_route_end(cruise):
    v = cruise["vehicles"]["veh1"]
    assert "ROUTE_COMPLETED" in v["route_events"]
    assert v["guidance_states"][-2:] == ["ENGAGED", "DRIVERS_READY"]
    assert v["guidance_final_state"] == "DRIVERS_READY"
    assert v["guidance_engaged_s"] > 100
    assert cruise["collisions"] == 0


def test_cruise_route_space_accuracy_with_gnss_noise(cruise):
    v = cruise["vehicles"]["veh1"]
    assert v["downtrack_samples"] > 1000
    assert v["downtrack_error_rms_m"] < 0.5
    assert v["lane_index_correct_fraction"] >= 0.99


@pytest.fixture(scope="module")
def lane_change():
    return run_session("lane-change", seed=11, duration_s=30.0)


def test_lane_change_request_is_nacked_by_the_connected_vehicle(lane_change):
    veh1, veh2 = lane_change["vehicles"]["veh1"], lane_change["vehicles"]["veh2"]
    assert veh2["mobility"]["requests_received"] >= 1
    assert veh2["mobility"]["nacks_sent"] >= 1
    assert veh1["mobility"]["nacks_received"] >= 1


def test_the_nack_delays_the_lane_change(lane_change):
    veh1 = lane_change["vehicles"]["veh1"]
    assert veh1["mobility"]["requests_sent"] >= 2  # asked again after the NACK
    started = [c["t_s"] for c in veh1["lane_changes"] if c["event"] == "lane_change_started"]
    completed = [c for c in veh1["lane_changes"] if c["event"] == "lane_change_completed"]
    assert started and completed and completed[-1]["detail"] == "now in lane 1"
    # The request/NACK round trip, the retry delay (3 s) and the driver's reaction came first.
    assert started[0] > veh1["mobility"]["first_request_s"] + 3.0
    assert lane_change["collisions"] == 0


@pytest.fixture(scope="module")
def onramp_104():
    # seed 104 stood at the end of the acceleration lane for 30 s: no gap acceptable from a stop
    return run_session("onramp_merge", seed=104, duration_s=40.0)


def test_onramp_merge_leaves_the_acceleration_lane_before_its_end(onramp_104):
    v = onramp_104["vehicles"]["veh1"]
    done = [c for c in v["lane_changes"] if c["event"] == "lane_change_completed"]
    assert done and done[0]["detail"] == "now in lane 1"
    assert done[0]["downtrack_m"] < 700.0  # the lane ends at 700 m
    assert not any(c["event"] == "lane_change_started" and "-> 0" in c["detail"] for c in v["lane_changes"])
    assert onramp_104["collisions"] == 0 and v["left_route"] == []


@pytest.fixture(scope="module")
def yield_run():
    return run_session("yield", seed=11, duration_s=30.0)


def test_yield_slows_the_host_for_the_crossing_path(yield_run):
    veh1 = yield_run["vehicles"]["veh1"]
    assert veh1["plans_by_planner"].get("Yield", 0) >= 1
    assert veh1["max_decel_mps2"] > 0.5
    assert yield_run["collisions"] == 0


def test_yield_cut_in_happens(yield_run):
    veh2 = yield_run["vehicles"]["veh2"]
    assert any(c["event"] == "lane_change_completed" for c in veh2["lane_changes"])


def test_same_seed_same_report():
    a = run_session("lane-change", seed=3, duration_s=8.0)
    b = run_session("lane-change", seed=3, duration_s=8.0)
    for report in (a, b):
        report.pop("wall_time_s")
        report.pop("real_time_factor")
    assert a == b


def test_each_vehicle_sees_the_other_through_bsms_over_the_radio():
    """BSMs go encode -> radio bytes (the world's channel) -> decode -> fusion."""
    runner = build_session("lane-change", seed=5)
    ctx = runner.build()
    seen = {"veh1": [], "veh2": []}
    bsm_ids = {"veh1": set(), "veh2": set()}

    class Tap(Node):
        def on_configure(self):
            for vid in seen:
                self.create_subscription(carma_msgs.ExternalObjectList, f"/{vid}/environment/tracked_objects",
                                         lambda m, v=vid: seen[v].append(m))
                self.create_subscription(carma_msgs.V2xFrame, f"/{vid}/drivers/comms/outbound",
                                         lambda m, v=vid: bsm_ids[v].add(len(m.payload)))

    ctx.add_node(Tap, "tap")
    ctx.spin_for(6.0)
    for host, other in (("veh1", "veh2"), ("veh2", "veh1")):
        other_id = runner.stacks[other].nodes["message"].generator.temporary_id.lower()
        last = seen[host][-1]
        v2x = [o for o in last.objects if o.sources & carma_msgs.ExternalObject.SOURCE_V2X]
        assert other_id in {o.bsm_id.lower() for o in v2x}, f"{host} does not track {other} by its BSM id"
    assert bsm_ids["veh1"] and bsm_ids["veh2"]  # bytes went out through each comms driver
    radio = runner.world_node.world.radio.stats
    assert radio.delivered[0] > 0
    ctx.shutdown()


def test_the_same_platform_runs_in_real_time_over_zenoh():
    """Every node, unchanged, on the wall clock with every topic carried over Zenoh."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    report = run_session("cruise", seed=2, duration_s=6.0, realtime=True, transport="zenoh",
                         transport_options={"listen": [endpoint], "connect": []})
    v = report["vehicles"]["veh1"]
    assert 5.0 < report["sim_time_s"] < 7.5
    assert "ENGAGED" in v["guidance_states"] and v["guidance_engaged_s"] > 1.0
    assert v["speed_tracking_rms_mps"] < 0.5
    assert report["callback_errors"] == [] and report["node_failures"] == []


def test_platoon_disturbance_forms_one_platoon_at_the_policy_gap():
    """Issue 11: the 8 CARMA vehicles join at the rear into one platoon, whose true gaps sit
    at the 0.6 s + 2 m policy (the report measures them from ground truth)."""
    report = run_session("platoon_disturbance", seed=3, duration_s=20.0)
    assert report["collisions"] == 0
    platoons = report["platoons"]
    main = max(platoons, key=lambda p: p["max_size"])
    assert main["max_size"] == 8 and main["formed_at_s"] < 10.0
    assert [e["vehicle"] for e in main["joins"]] == [f"veh{k}" for k in range(1, 8)]
    assert main["gap_error_rms_m"] < 0.5 and abs(main["time_gap_mean_s"] - 0.68) < 0.05
    assert abs(main["measured_gap_bias_m"]) < 0.3  # the plug-in's own gap (radar / BSM) is the true one
    states = {vid: v["platooning"]["final_state"] for vid, v in report["vehicles"].items()}
    assert states == {"veh0": "leader", **{f"veh{k}": "follower" for k in range(1, 8)}}
