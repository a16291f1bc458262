"""The RSU ramp meter: message strings, the travel-time model, and the meter's states.

The transport-free :class:`RampMeter` is driven tick by tick with hand-made STATUS reports,
mainline vehicles and platoon rears: sessions (accept within range, refuse a second vehicle
or one too far, NACK, timeout), the approach to about 2.2 m/s and the hold at the meter,
the release into a safe gap only, and a platoon's end within [ETA, ETA + 1 s].  The node
is checked end to end (UPER frames through the RSU's radio topics) in a short run of the
shipped ``ramp-merge`` scenario.
"""

from __future__ import annotations

import math

import pytest

from carma.infrastructure.app import InfrastructureAppError, app_entries
from carma.infrastructure.ramp_meter import (
    MainlineVehicle,
    MeterConfig,
    MeterState,
    PlatoonRear,
    RampMeter,
    travel_time_s,
)
from carma.msgs.cooperative_merge import (
    Command,
    MergeProtocolError,
    MergeRequest,
    Status,
    format_command,
    format_info,
    format_merge,
    format_status,
    parse_command,
    parse_info,
    parse_merge,
    parse_status,
)

MERGE_M = 470.0


def meter(**kw) -> RampMeter:
    cfg = MeterConfig(merge_dist_m=220.0, merge_length_m=230.0, ramp_speed_limit_mps=20.0, ramp_limit_end_m=150.0,
                      **kw)
    return RampMeter(cfg, MERGE_M)


def opened(m: RampMeter, now: float = 0.0) -> RampMeter:
    ok, why = m.on_merge_request("veh1", "plan-1", MergeRequest(2.0, 1.3, 100.0), now)
    assert ok, why
    return m


# ---------------------------------------------------------------------------- strings
def test_strings_round_trip_with_two_decimals():
    assert format_info(5.0, 220.0, 230.0) == "INFO|RADIUS:5.00,MERGE_DIST:220.00,MERGE_LENGTH:230.00"
    assert format_merge(2.0, 1.3, 99.456) == "MERGE|MAX_ACCEL:2.00,LAG:1.30,DIST:99.46"
    assert format_command(2.2, 1.5) == "COMMAND|SPEED:2.20,ACCEL:1.50,STEERING_ANGLE:0.00"
    assert format_status(-1.5, 200.0, 3.0, 0) == "STATUS|METER_DIST:-1.50,MERGE_DIST:200.00,SPEED:3.00,LANE:0"
    assert parse_info(format_info(5.0, 220.0, 230.0)).merge_length_m == 230.0
    assert parse_merge(format_merge(2.0, 1.3, 99.456)) == MergeRequest(2.0, 1.3, 99.46)
    assert parse_command(format_command(2.2, 1.5)) == Command(2.2, 1.5, 0.0)
    assert parse_status(format_status(-1.5, 200.0, 3.0, 1)) == Status(-1.5, 200.0, 3.0, 1)


@pytest.mark.parametrize("parse, text, match", [
    (parse_merge, "MERGE|MAX_ACCEL:2.00,LAG:1.30", "expected fields"),
    (parse_merge, "MERGE|MAX_ACCEL:-2.00,LAG:1.30,DIST:5.00", "MAX_ACCEL must be > 0"),
    (parse_status, "STATUS|METER_DIST:1,MERGE_DIST:2,SPEED:3,LANE:x", "LANE 'x' is not an integer"),
    (parse_status, "INFO|RADIUS:1", "starting 'STATUS|'"),
    (parse_command, "COMMAND|SPEED:nan,ACCEL:1,STEERING_ANGLE:0", "SPEED must be finite"),
    (parse_info, "INFO|RADIUS:0,MERGE_DIST:2,MERGE_LENGTH:3", "must be > 0"),
])
def test_bad_strings_are_one_line_errors_naming_the_field(parse, text, match):
    with pytest.raises(MergeProtocolError, match=match):
        parse(text)


# ---------------------------------------------------------------------------- travel time
def test_travel_time_matches_constant_acceleration_and_the_ramp_cap():
    t, v = travel_time_s(100.0, 0.0, 2.0, 30.0)
    assert t == pytest.approx(10.0, abs=0.01) and v == pytest.approx(20.0, abs=0.05)
    # capped at 10 m/s for the first 100 m: 5 s to reach 10 m/s (25 m), 7.5 s at 10 m/s
    t, v = travel_time_s(100.0, 0.0, 2.0, 30.0, cap_until_m=100.0, cap_mps=10.0)
    assert t == pytest.approx(12.5, abs=0.05) and v == pytest.approx(10.0)
    assert travel_time_s(0.0, 5.0, 2.0, 30.0) == (0.0, 5.0)


# ---------------------------------------------------------------------------- sessions
def test_a_request_within_range_opens_a_session_others_are_refused():
    m = opened(meter())
    assert m.state is MeterState.HOLDING and m.session.vehicle_id == "veh1"
    assert m.on_merge_request("veh1", "plan-1", MergeRequest(2.0, 1.3, 99.0), 0.1) == (True, "")  # a repeat
    ok, why = m.on_merge_request("veh2", "plan-2", MergeRequest(2.0, 1.3, 50.0), 0.2)
    assert not ok and why == "metering veh1"
    far = meter()
    ok, why = far.on_merge_request("veh3", "p", MergeRequest(2.0, 1.3, 151.0), 0.0)
    assert not ok and "150" in why and far.state is MeterState.STANDBY


def test_the_approach_slows_to_the_hold_speed_at_the_meter_and_holds_there():
    m = opened(meter())
    m.on_status("veh1", Status(100.0, 320.0, 15.0, 0), 0.1)
    cmd = m.step(0.1, [], [])
    assert cmd.speed_mps == pytest.approx(math.sqrt(2.2**2 + 2 * 1.5 * 100.0)) and cmd.accel_mps2 == 1.5
    m.on_status("veh1", Status(10.0, 230.0, 5.0, 0), 5.0)
    assert m.step(5.0, [], []).speed_mps == pytest.approx(math.sqrt(2.2**2 + 2 * 1.5 * 10.0))
    # at the meter, no gap: held (speed 0)
    wall = [MainlineVehicle(f"t{i}", MERGE_M - 400.0 + 25.0 * i, 27.0, 4.8, 10.0) for i in range(20)]
    m.on_status("veh1", Status(-0.5, 220.5, 2.2, 0), 10.0)
    cmd = m.step(10.0, wall, [])
    assert cmd.speed_mps == 0.0 and m.state is MeterState.HOLDING


def test_release_only_at_the_meter_and_into_a_safe_gap():
    m = opened(meter())
    m.on_status("veh1", Status(60.0, 280.0, 12.0, 0), 1.0)
    m.step(1.0, [], [])
    assert m.state is MeterState.HOLDING  # an empty mainline, but not at the meter yet
    m.on_status("veh1", Status(0.0, 220.0, 0.0, 0), 20.0)
    cmd = m.step(20.0, [], [])
    assert m.state is MeterState.COMMANDING and cmd.speed_mps == pytest.approx(29.0) and cmd.accel_mps2 == 2.0
    s = m.session
    # 150 m capped at 20 m/s then on to 29 m/s: the arrival it planned is what the model gives
    t, _ = travel_time_s(220.0, 0.0, 2.0, 29.0, 150.0, 20.0)
    assert s.planned_arrival_s == pytest.approx(20.0 + 0.5 + 0.8 + t)  # comms and response lags


def test_a_vehicle_that_would_be_cut_off_keeps_the_meter_closed():
    m = opened(meter())
    m.on_status("veh1", Status(0.0, 220.0, 0.0, 0), 20.0)
    t, v = travel_time_s(220.0, 0.0, 2.0, 27.0, 150.0, 20.0)
    arrival = 20.0 + 1.3 + t
    # a mainline car that reaches the merge point 1 s after the merging one
    follower = MainlineVehicle("f", MERGE_M - 27.0 * (arrival + 1.0 - 20.0), 27.0, 4.8, 20.0)
    assert not m.gap_is_safe(arrival, v, [follower])
    m.step(20.0, [follower], [])
    assert m.state is MeterState.HOLDING
    # the same car 6 s behind: safe
    clear = MainlineVehicle("f", MERGE_M - 27.0 * (arrival + 6.0 - 20.0), 27.0, 4.8, 20.0)
    assert m.gap_is_safe(arrival, v, [clear])


def test_a_passing_platoon_is_joined_within_eta_and_eta_plus_one_second():
    m = opened(meter())
    speed = 25.0
    gap = 5.0 + 1.0 * speed
    t_run, _ = travel_time_s(220.0, 0.0, 2.0, speed, 150.0, 20.0)
    releases = []
    for k in range(300):  # 30 s at 10 Hz; the platoon's rear starts 900 m before the merge point
        now = 10.0 + 0.1 * k
        rear = PlatoonRear("p1", MERGE_M - 900.0 + speed * (now - 10.0), speed, 4, now)
        m.on_status("veh1", Status(0.0, 220.0, 0.0, 0), now)
        m.step(now, [], [rear])
        if m.state is MeterState.COMMANDING:
            releases.append(now)
            break
    assert releases, "never released"
    s = m.session
    eta = 10.0 + (900.0 + gap) / speed  # when the slot behind the rear reaches the merge point
    assert s.platoon_id == "p1" and s.eta_s == pytest.approx(eta, abs=0.15)
    assert eta - 1e-6 <= s.planned_arrival_s <= eta + 1.0
    assert s.planned_arrival_s == pytest.approx(releases[0] + 1.3 + t_run)
    assert s.target_speed_mps == pytest.approx(speed)


def test_nack_timeout_and_merge_return_to_standby():
    m = opened(meter())
    m.on_nack("veh1", 1.0)
    assert m.state is MeterState.STANDBY and m.counts["nacks"] == 1
    m = opened(meter())
    m.on_status("veh1", Status(50.0, 270.0, 10.0, 0), 1.0)
    assert m.step(11.0, [], []) is not None
    assert m.step(11.2, [], []) is None and m.state is MeterState.STANDBY and m.counts["timeouts"] == 1
    m = opened(meter())
    m.on_status("veh1", Status(-220.0, -10.0, 25.0, 1), 30.0)
    assert m.step(30.0, [], []) is None and m.state is MeterState.STANDBY and m.counts["merged"] == 1
    assert [e[1] for e in m.events] == ["accepted", "merged"]


def test_app_params_are_checked_when_the_scenario_loads():
    entries = app_entries([{"app": "ramp_meter", "ramp_route": "freeway_onramp_lane0", "mainline_route": "freeway_onramp",
                            "merge_downtrack_m": 470.0, "merge_length_m": 230.0}], "rsu")
    assert entries[0][0] == "ramp_meter"
    with pytest.raises(InfrastructureAppError, match="merge_length_m"):
        app_entries([{"app": "ramp_meter", "ramp_route": "a", "mainline_route": "b", "merge_downtrack_m": 470.0,
                      "merge_length_m": -1.0}], "rsu")
    with pytest.raises(InfrastructureAppError, match="colour"):
        app_entries([{"app": "ramp_meter", "ramp_route": "a", "mainline_route": "b", "merge_downtrack_m": 470.0,
                      "merge_length_m": 100.0, "colour": "red"}], "rsu")


def test_ramp_merge_scenario_meters_and_merges_the_vehicle():
    from carma.session import run_session

    rep = run_session("ramp-merge", seed=1, duration_s=50.0)
    meter_report = rep["ramp_meters"]["rsu_ramp"]
    events = [e["event"] for e in meter_report["events"]]
    assert events[:2] == ["accepted", "released"] and "merged" in events
    assert meter_report["radio"]["status_heard"] > 50 and meter_report["radio"]["commands_sent"] > 50
    (merge,) = rep["merges"]
    assert merge["vehicle"] == "veh1" and merge["success"] and merge["min_time_to_collision_s"] >= 2.0
    assert rep["collisions"] == 0 and rep["vehicles"]["veh1"]["merge"]["time_s"] == merge["time_s"]
