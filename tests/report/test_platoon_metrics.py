"""Platoon metrics from synthetic platooning, mobility, truth and world messages on an
in-process context: membership over time, formation time, steady-state gap error and
time gap from known true gaps, peak spacing errors per follower after a disturbance,
string stability, negotiations, joins, leaves, handovers, fallback time, message rates,
and nothing at all when no platooning data came."""

import math

import pytest

from carma import msgs
from carma.core import Context, Node
from carma.environment.geometry import GeoPoint, enu_to_geodetic
from carma.msgs import carma_msgs, topics
from carma.report.platoon import PlatoonMetrics

M = carma_msgs
I = M.PlatooningInfo
T0 = 100.0  # the run starts here: report times are relative to it
DT = 0.1
ORIGIN = GeoPoint(42.30, -83.70, 200.0)
LENGTHS_M = {"veh1": 12.0, "veh2": 4.8, "veh3": 5.5}  # a truck leads: half lengths differ
VEHICLES = ("veh1", "veh2", "veh3")


class Feed(Node):
    """Publishes what the world and each vehicle's platooning plug-in would."""

    def on_configure(self):
        self.pubs = {}
        for v in VEHICLES:
            for spec in (topics.SIM_TRUTH, topics.PLATOONING_INFO, topics.PLATOONING_EVENTS,
                         topics.MOBILITY_OPERATION_OUTBOUND, topics.MOBILITY_REQUEST_OUTBOUND,
                         topics.MOBILITY_REQUEST_INBOUND, topics.MOBILITY_RESPONSE_OUTBOUND):
                self.pubs[(v, spec.name)] = self.create_publisher(spec.msg_type, spec.under(v))
        self.sim = self.create_publisher(M.SimEvent, topics.SIM_EVENTS.name)
        self.guidance = {v: self.create_publisher(M.GuidanceState, topics.GUIDANCE_STATE.under(v)) for v in VEHICLES}

    def guidance_state(self, v, t, state_name):
        self.guidance[v].publish(M.GuidanceState(header=msgs.header(t), state_name=state_name))

    def truth(self, v, t, s_m, speed_mps, length_m=None):
        """Footprint centre ``s_m`` metres east of the origin, heading east."""
        lat, lon, alt = enu_to_geodetic(s_m, 0.0, 0.0, ORIGIN)
        self.pubs[(v, topics.SIM_TRUTH.name)].publish(M.SimVehicleTruth(
            header=msgs.header(t), vehicle_id=v, latitude_deg=lat, longitude_deg=lon, altitude_m=alt,
            heading_deg=90.0, speed_mps=speed_mps,
            length_m=LENGTHS_M[v] if length_m is None else length_m))

    def info(self, v, t, state, platoon_id, members, position=0, desired_gap_m=math.nan, fallback=False,
             actual_gap_m=math.nan):
        self.pubs[(v, topics.PLATOONING_INFO.name)].publish(I(
            header=msgs.header(t), state=state, platoon_id=platoon_id, leader_id=members[0],
            members=list(members), size=len(members), host_position=position, fallback=fallback,
            desired_gap_m=desired_gap_m, actual_gap_m=actual_gap_m))

    def event(self, v, t, name, platoon_id="", other=""):
        self.pubs[(v, topics.PLATOONING_EVENTS.name)].publish(M.PlatoonEvent(
            header=msgs.header(t), event=name, platoon_id=platoon_id, other_id=other))

    def operation(self, v, t, strategy="Carma/Platooning"):
        self.pubs[(v, topics.MOBILITY_OPERATION_OUTBOUND.name)].publish(M.MobilityOperation(
            m_header=M.MobilityHeader(header=msgs.header(t), sender_id=v), strategy=strategy,
            operation_params="STATUS|CMDSPEED:20.00,DTD:0.00,SPEED:20.00"))

    def disturbance(self, t, vehicle="veh1"):
        self.sim.publish(M.SimEvent(header=msgs.header(t), kind=M.SimEvent.SPEED_DISTURBANCE,
                                    kind_name="speed_disturbance", vehicle_ids=[vehicle]))


@pytest.fixture
def rig():
    ctx = Context.simulated(start_s=T0)
    metrics = PlatoonMetrics(VEHICLES)
    metrics.attach(ctx)
    metrics.time_origin_s = T0
    feed = ctx.add_node(Feed, "feed", "/test")
    yield ctx, feed, metrics
    ctx.shutdown()


def run(ctx, feed, until_s, step):
    """Every DT from the start to ``until_s`` (run seconds): ``step(t_run, t_abs)`` publishes."""
    for k in range(round(until_s / DT) + 1):
        t_run = round(k * DT, 6)
        ctx.spin_until(T0 + t_run)
        step(t_run, T0 + t_run)
        ctx.spin_until(T0 + t_run + 0.001)
    ctx.spin_until(T0 + until_s + 0.05)


def centre_behind(s_ahead_m, gap_m, ahead="veh1", behind="veh2"):
    """Centre of ``behind`` when its front bumper is ``gap_m`` behind the rear bumper of
    ``ahead``, centred at ``s_ahead_m``."""
    return s_ahead_m - gap_m - (LENGTHS_M[ahead] + LENGTHS_M[behind]) / 2.0


def two_vehicle_step(feed, *, join_s=5.0, gap_fn=lambda t: 15.0, desired_m=14.0, speed=20.0,
                     info_offset_s=0.0, radar_short_m=None):
    """veh2 joins veh1 at ``join_s``; ``radar_short_m``: the plug-in's gap is that much short."""
    def step(t, ta):
        s1 = 100.0 + speed * t
        feed.truth("veh1", ta, s1, speed)
        feed.truth("veh2", ta, centre_behind(s1, gap_fn(t)), speed)
        ti = ta + info_offset_s
        if t < join_s:
            feed.info("veh1", ti, I.LEADER, "P1", ["veh1"])
            feed.info("veh2", ti, I.LEADER, "P2", ["veh2"])
        else:
            feed.info("veh1", ti, I.LEADER, "P1", ["veh1", "veh2"])
            feed.info("veh2", ti, I.FOLLOWER, "P1", ["veh1", "veh2"], 1, desired_m,
                      actual_gap_m=math.nan if radar_short_m is None else gap_fn(t) - radar_short_m)
    return step


def test_a_two_vehicle_platoon_formed_at_a_known_time(rig):
    ctx, feed, metrics = rig
    run(ctx, feed, 20.0, two_vehicle_step(feed, join_s=5.0))
    out = metrics.finish()
    assert [p["platoon_id"] for p in out["platoons"]] == ["P1"]  # P2 never had two members
    p = out["platoons"][0]
    assert p["members"] == [{"t_s": 0.0, "members": ["veh1"]}, {"t_s": 5.0, "members": ["veh1", "veh2"]}]
    assert p["formed_at_s"] == 5.0 and p["max_size"] == 2
    assert p["string_stable"] is None and p["max_spacing_error_m"] is None  # no disturbance
    assert out["vehicles"]["veh2"]["final_state"] == "follower"
    assert out["vehicles"]["veh2"]["final_platoon_id"] == "P1"
    assert out["vehicles"]["veh2"]["time_in_state_s"] == {"leader": 5.0, "follower": pytest.approx(15.05, abs=0.01)}


def test_steady_gap_error_rms_and_time_gap_from_true_gaps(rig):
    ctx, feed, metrics = rig
    # A join transient (3 m error) before 12.5 s; after it +-0.3 m about the desired 14 m.
    def gap(t):
        return 17.0 if t < 12.5 else 14.0 + (0.3 if round(t / DT) % 2 else -0.3)
    run(ctx, feed, 20.0, two_vehicle_step(feed, join_s=5.0, gap_fn=gap))
    p = metrics.finish()["platoons"][0]
    # no disturbance: the last half of the time it had two members (5 s .. end of run)
    assert p["steady_window_s"] == [12.525, 20.05]
    assert p["gap_error_rms_m"] == pytest.approx(0.3, abs=1e-3)
    assert p["gap_error_rms_by_position_m"] == [pytest.approx(0.3, abs=1e-3)]
    assert p["time_gap_mean_s"] == pytest.approx(14.0 / 20.0, abs=1e-3)


def test_the_plugins_own_gap_is_reported_beside_the_truth(rig):
    ctx, feed, metrics = rig
    # the controller holds its measured gap on the desired 14 m, but the measurement is 2.4 m
    # short: the true gap is 16.4 m
    run(ctx, feed, 20.0, two_vehicle_step(feed, join_s=5.0, gap_fn=lambda t: 16.4, radar_short_m=2.4))
    p = metrics.finish()["platoons"][0]
    assert p["measured_gap_error_rms_m"] == pytest.approx(0.0, abs=1e-6)
    assert p["measured_gap_bias_m"] == pytest.approx(-2.4, abs=1e-3)
    assert p["gap_error_rms_m"] == pytest.approx(2.4, abs=1e-3)


def test_gaps_are_interpolated_to_infos_stamped_between_steps(rig):
    ctx, feed, metrics = rig
    # veh2 closes in at 1 m/s relative to veh1: the gap at each info (0.05 s after a step)
    # is halfway between two truth samples.
    def step(t, ta):
        s1 = 100.0 + 20.0 * t
        feed.truth("veh1", ta, s1, 20.0)
        feed.truth("veh2", ta, centre_behind(s1, 30.0 - t), 21.0)
        if t < 20.0:
            feed.info("veh1", ta + 0.05, I.LEADER, "P1", ["veh1", "veh2"])
            feed.info("veh2", ta + 0.05, I.FOLLOWER, "P1", ["veh1", "veh2"], 1, 30.0 - (t + 0.05))
    run(ctx, feed, 20.0, step)
    p = metrics.finish()["platoons"][0]
    assert p["steady_samples"] > 90
    assert p["gap_error_rms_m"] == pytest.approx(0.0, abs=1e-3)


def three_vehicle_step(feed, errors, *, t_disturbance=30.0):
    """veh1 leads veh2 and veh3 from the start; ``errors(t) -> (e2, e3)`` spacing errors."""
    def step(t, ta):
        if abs(t - t_disturbance) < 1e-9:
            feed.disturbance(ta)
        s1 = 100.0 + 20.0 * t
        e2, e3 = errors(t)
        s2 = centre_behind(s1, 14.0 + e2)
        s3 = centre_behind(s2, 14.0 + e3, "veh2", "veh3")
        for v, s in (("veh1", s1), ("veh2", s2), ("veh3", s3)):
            feed.truth(v, ta, s, 20.0)
        members = ["veh1", "veh2", "veh3"]
        feed.info("veh1", ta, I.LEADER, "P1", members)
        feed.info("veh2", ta, I.FOLLOWER, "P1", members, 1, 14.0)
        feed.info("veh3", ta, I.FOLLOWER, "P1", members, 2, 14.0)
    return step


def bump(t, t0, peak):
    """A triangular spacing error of height ``peak`` from t0 to t0 + 4 s."""
    return peak * max(0.0, 1.0 - abs(t - t0 - 2.0) / 2.0)


def test_peak_spacing_error_per_follower_with_a_disturbance_and_a_stable_string(rig):
    ctx, feed, metrics = rig
    def errors(t):
        if t < 10.0:  # before the steady window: must not count
            return 0.5, 0.5
        if t < 30.0:  # steady: 0.1 m
            return 0.1, -0.1
        return -bump(t, 31.0, 1.2), bump(t, 32.0, 0.8)  # the response to the disturbance
    run(ctx, feed, 50.0, three_vehicle_step(feed, errors))
    p = metrics.finish()["platoons"][0]
    assert p["disturbance_window_s"] == [30.0, 50.05] and p["disturbance_vehicle"] == "veh1"
    assert p["max_spacing_error_m"] == [pytest.approx(1.2, abs=1e-3), pytest.approx(0.8, abs=1e-3)]
    assert p["max_spacing_error_vehicles"] == ["veh2", "veh3"]
    assert p["string_stable"] is True
    assert p["steady_window_s"] == [10.0, 30.0]  # the 20 s before the disturbance
    assert p["gap_error_rms_m"] == pytest.approx(0.1, abs=1e-3)


def test_a_growing_peak_is_string_unstable(rig):
    ctx, feed, metrics = rig
    errors = lambda t: (0.0, 0.0) if t < 30 else (bump(t, 31.0, 0.9), -bump(t, 32.0, 1.4))
    run(ctx, feed, 45.0, three_vehicle_step(feed, errors))
    p = metrics.finish()["platoons"][0]
    assert p["max_spacing_error_m"] == [pytest.approx(0.9, abs=1e-3), pytest.approx(1.4, abs=1e-3)]
    assert p["string_stable"] is False


def test_samples_after_a_take_over_count_and_are_flagged(rig):
    ctx, feed, metrics = rig
    errors = lambda t: (0.0, 0.0) if t < 30 else (bump(t, 31.0, 0.5), 0.3 if t < 35 else 6.0)
    inner = three_vehicle_step(feed, errors)

    def step(t, ta):
        if t in (0.0, 35.0):  # veh3's driver takes over at 35 s and lets the gap go
            feed.guidance_state("veh3", ta, "ENGAGED" if t == 0.0 else "ACTIVE")
        if t == 38.0:  # every member times veh3 out; only the leader's word is listed
            feed.event("veh2", ta, "member_lost", "P1", "veh3")
            feed.event("veh1", ta, "member_lost", "P1", "veh3")
        inner(t, ta)
    run(ctx, feed, 45.0, step)
    p = metrics.finish()["platoons"][0]
    assert p["max_spacing_error_m"] == [pytest.approx(0.5, abs=1e-3), pytest.approx(6.0, abs=1e-3)]
    assert p["string_stable"] is False
    assert p["disturbance_samples_not_engaged"] == 101 and p["steady_samples_not_engaged"] == 0
    assert p["members_lost"] == [{"t_s": 38.0, "vehicle": "veh3", "other": "veh1"}]


def test_a_disturbance_with_one_follower_has_no_string_verdict(rig):
    ctx, feed, metrics = rig
    inner = two_vehicle_step(feed, join_s=0.0, gap_fn=lambda t: 14.0 + bump(t, 11.0, 0.7))

    def step(t, ta):
        if abs(t - 10.0) < 1e-9:
            feed.disturbance(ta)
        inner(t, ta)
    run(ctx, feed, 20.0, step)
    p = metrics.finish()["platoons"][0]
    assert p["max_spacing_error_m"] == [pytest.approx(0.7, abs=1e-3)] and p["string_stable"] is None
    assert p["steady_window_s"] == [0.0, 10.0]  # cut to when it first had two members


def test_joins_leaves_handovers_negotiations_fallback_and_message_rates(rig):
    ctx, feed, metrics = rig
    m12, m123, m23 = ["veh1", "veh2"], ["veh1", "veh2", "veh3"], ["veh2", "veh3"]

    def step(t, ta):
        s1 = 100.0 + 20.0 * t
        for v, s in (("veh1", s1), ("veh2", s1 - 20.0), ("veh3", s1 - 40.0)):
            feed.truth(v, ta, s, 20.0)
        if t >= 1.0:  # the plug-ins start at 1 s
            feed.operation("veh1", ta)
            feed.operation("veh1", ta, strategy="Carma/LaneChange")  # not platooning: not counted
        events = {
            2.0: [("veh2", "join_requested", "P2", "veh1"), ("veh1", "joiner_accepted", "P1", "veh2"),
                  ("veh2", "join_accepted", "P2", "veh1")],
            4.0: [("veh2", "joined", "P1", "veh1"), ("veh1", "joiner_arrived", "P1", "veh2"),
                  ("veh3", "join_requested", "P3", "veh1"), ("veh1", "joiner_rejected", "P1", "veh3"),
                  ("veh3", "join_rejected", "P3", "veh1")],
            5.0: [("veh3", "join_requested", "P3", "veh1")],
            10.0: [("veh3", "join_timed_out", "P3", "veh1"), ("veh3", "join_requested", "P3", "veh1"),
                   ("veh1", "joiner_accepted", "P1", "veh3")],
            12.0: [("veh3", "joined", "P1", "")],  # transition events may name nobody: filled in
            14.0: [("veh3", "fallback_started", "P1", "veh2")],
            17.0: [("veh3", "fallback_ended", "P1", "veh2")],
            20.0: [("veh1", "left", "L1", ""), ("veh2", "promoted", "P1", "")],
            30.0: [("veh3", "left", "L3", ""), ("veh2", "member_departed", "P1", "veh3")],
        }
        for v, name, platoon, other in events.get(t, []):
            feed.event(v, ta, name, platoon, other)
        if t < 1.0:
            for v in VEHICLES:
                feed.info(v, ta, I.STANDBY, "", [v])
            return
        if t < 20.0:
            feed.info("veh1", ta, I.LEADER, "P1", ["veh1"] if t < 4.0 else m12 if t < 12.0 else m123)
        else:
            feed.info("veh1", ta, I.LEADER, "L1", ["veh1"])
        if t < 2.0:
            feed.info("veh2", ta, I.LEADER, "P2", ["veh2"])
        elif t < 4.0:
            feed.info("veh2", ta, I.CANDIDATE_FOLLOWER, "P2", ["veh2"])
        elif t < 20.0:
            feed.info("veh2", ta, I.FOLLOWER, "P1", m12 if t < 12.0 else m123, 1, 15.0)
        else:
            feed.info("veh2", ta, I.LEADER, "P1", m23 if t < 30.0 else ["veh2"])
        if t < 12.0:
            feed.info("veh3", ta, I.LEADER, "P3", ["veh3"])
        elif t < 30.0:
            members, position = (m123, 2) if t < 20.0 else (m23, 1)
            feed.info("veh3", ta, I.FOLLOWER, "P1", members, position, 15.0, fallback=14.0 <= t < 17.0)
        else:
            feed.info("veh3", ta, I.LEADER, "L3", ["veh3"])
    run(ctx, feed, 40.0, step)
    out = metrics.finish()
    assert [p["platoon_id"] for p in out["platoons"]] == ["P1"]
    p = out["platoons"][0]
    assert p["members"] == [{"t_s": 1.0, "members": ["veh1"]},
                            {"t_s": 4.0, "members": m12}, {"t_s": 12.0, "members": m123},
                            {"t_s": 20.0, "members": m23}, {"t_s": 30.0, "members": ["veh2"]}]
    assert p["formed_at_s"] == 12.0 and p["max_size"] == 3
    assert p["joins"] == [{"t_s": 4.0, "vehicle": "veh2", "other": "veh1"},
                          {"t_s": 12.0, "vehicle": "veh3", "other": "veh1"}]
    assert p["leaves"] == [{"t_s": 20.0, "vehicle": "veh1", "other": "", "event": "left"},
                           {"t_s": 30.0, "vehicle": "veh3", "other": "", "event": "left"}]
    assert p["handovers"] == [{"t_s": 20.0, "vehicle": "veh2", "other": "veh1"}]
    assert p["negotiations"] == {"requests": 4, "accepted": 1, "rejected": 1, "timed_out": 1, "join_failed": 0,
                                 "answers_accepted": 2, "answers_rejected": 1, "joiner_arrived": 1,
                                 "joiner_wait_ended": 0}
    assert p["fallback_time_s"] == {"veh1": 0.0, "veh2": 0.0, "veh3": pytest.approx(3.0, abs=1e-6)}
    v1, v3 = out["vehicles"]["veh1"], out["vehicles"]["veh3"]
    assert v3["fallback_time_s"] == pytest.approx(3.0, abs=1e-6)
    assert v1["time_in_state_s"] == {"standby": 1.0, "leader": pytest.approx(39.05, abs=1e-6)}
    # 391 platooning operations from 1 s to 40 s over 39.05 s active
    assert v1["messages_sent"] == 391 and v1["messages_per_s"] == pytest.approx(391 / 39.05, abs=0.01)
    assert p["messages_per_s"]["veh1"] == v1["messages_per_s"] and p["messages_per_s"]["veh3"] == 0.0
    assert v3["events"]["join_requested"] == 3 and v3["final_state"] == "leader"
    assert v3["final_platoon_id"] == "L3"


def test_responses_to_platooning_requests_count_as_messages(rig):
    ctx, feed, metrics = rig

    def step(t, ta):
        feed.info("veh1", ta, I.LEADER, "P1", ["veh1"])
        if t == 1.0:
            request = M.MobilityRequest(m_header=M.MobilityHeader(header=msgs.header(ta), plan_id="plan-a"),
                                        strategy="Carma/Platooning", plan_type=M.MobilityRequest.PLAN_UNKNOWN)
            feed.pubs[("veh1", topics.MOBILITY_REQUEST_INBOUND.name)].publish(request)
        if t == 1.5:
            for plan_id in ("plan-a", "plan-other"):  # the second answers a lane-change request
                feed.pubs[("veh1", topics.MOBILITY_RESPONSE_OUTBOUND.name)].publish(M.MobilityResponse(
                    m_header=M.MobilityHeader(header=msgs.header(ta), plan_id=plan_id), is_accepted=True,
                    plan_type=M.MobilityRequest.PLAN_CHANGE_LANE_LEFT))
        if t == 2.0:
            feed.pubs[("veh1", topics.MOBILITY_REQUEST_OUTBOUND.name)].publish(M.MobilityRequest(
                m_header=M.MobilityHeader(header=msgs.header(ta)), strategy="Carma/Platooning",
                plan_type=M.MobilityRequest.PLAN_JOIN_PLATOON_AT_REAR))
    run(ctx, feed, 4.0, step)
    assert metrics.finish()["vehicles"]["veh1"]["messages_sent"] == 2


def test_no_platooning_data_gives_no_platoon_section(rig):
    ctx, feed, metrics = rig

    def step(t, ta):
        for k, v in enumerate(VEHICLES):
            feed.truth(v, ta, 100.0 - 30.0 * k + 20.0 * t, 20.0)
            feed.operation(v, ta, strategy="Carma/LaneChange")
        if t == 2.0:
            feed.disturbance(ta)
    run(ctx, feed, 5.0, step)
    assert metrics.finish() == {}


def test_a_dissolved_platoon_ends_with_no_members(rig):
    ctx, feed, metrics = rig
    inner = two_vehicle_step(feed, join_s=2.0)

    def step(t, ta):
        if t < 10.0:
            inner(t, ta)
        else:  # the leader leaves a platoon of two: both are lone leaders again
            feed.info("veh1", ta, I.LEADER, "L1", ["veh1"])
            feed.info("veh2", ta, I.LEADER, "L2", ["veh2"])
    run(ctx, feed, 14.0, step)
    p = metrics.finish()["platoons"][0]
    assert p["members"][-1] == {"t_s": 10.0, "members": []}
    assert p["steady_window_s"] == [6.0, 10.0]  # the last half of 2 s .. 10 s


def test_merge_into_the_report(rig):
    ctx, feed, metrics = rig
    report = {"vehicles": {"veh1": {"distance_m": 1.0}}, "metrics": {}}
    PlatoonMetrics.merge_into(report, {})
    assert "platoons" not in report and "platooning" not in report["vehicles"]["veh1"]
    run(ctx, feed, 3.0, two_vehicle_step(feed, join_s=1.0))
    PlatoonMetrics.merge_into(report, metrics.finish())
    assert [p["platoon_id"] for p in report["platoons"]] == ["P1"]
    assert report["vehicles"]["veh1"]["platooning"]["final_state"] == "leader"
    assert report["vehicles"]["veh2"]["platooning"]["final_state"] == "follower"


def test_lengths_come_from_the_characteristics_when_the_truth_has_none():
    ctx = Context.simulated(start_s=T0)
    metrics = PlatoonMetrics(VEHICLES, lengths_m=LENGTHS_M)
    metrics.attach(ctx)
    metrics.time_origin_s = T0
    feed = ctx.add_node(Feed, "feed", "/test")
    try:
        def step(t, ta):
            s1 = 100.0 + 20.0 * t
            feed.truth("veh1", ta, s1, 20.0, length_m=0.0)
            feed.truth("veh2", ta, centre_behind(s1, 12.0), 20.0, length_m=0.0)
            feed.info("veh1", ta, I.LEADER, "P1", ["veh1", "veh2"])
            feed.info("veh2", ta, I.FOLLOWER, "P1", ["veh1", "veh2"], 1, 12.0)
        run(ctx, feed, 10.0, step)
        p = metrics.finish()["platoons"][0]
        assert p["gap_error_rms_m"] == pytest.approx(0.0, abs=1e-3)
        assert p["time_gap_mean_s"] == pytest.approx(12.0 / 20.0, abs=1e-3)
    finally:
        ctx.shutdown()


def test_repeated_vehicle_ids_are_refused():
    with pytest.raises(ValueError, match="repeat"):
        PlatoonMetrics(["veh1", "veh1"])


def test_the_run_summary_has_a_platoon_section(rig):
    from carma.cli.sim import summary_text

    ctx, feed, metrics = rig
    errors = lambda t: (0.0, 0.0) if t < 30 else (bump(t, 31.0, 0.9), -bump(t, 32.0, 1.4))
    run(ctx, feed, 40.0, three_vehicle_step(feed, errors))
    report = {"scenario": "s", "seed": 1, "sim_time_s": 40.0, "wall_time_s": 2.0, "real_time_factor": 20.0,
              "collisions": 0, "vehicles": {v: {"distance_m": 800.0, "mean_speed_mps": 20.0} for v in VEHICLES}}
    PlatoonMetrics.merge_into(report, metrics.finish())
    lines = summary_text(report, None).splitlines()
    assert any(line.strip().startswith("platooning: follower in P1 (follower 40.") for line in lines)
    assert any(line.startswith("  platoon P1: max 3 members, formed at 0.0 s, 3 at the end") for line in lines)
    assert any("steady 10.0-30.0 s: time gap 0.70 s, gap error rms 0.00 m" in line for line in lines)
    assert any("peak spacing error per follower 0.90, 1.40 m (STRING UNSTABLE)" in line for line in lines)
    report["platoons"][0]["disturbance_samples_not_engaged"] = 7
    assert "(STRING UNSTABLE); 7 samples with guidance NOT ENGAGED" in summary_text(report, None)
    report.pop("platoons")
    assert not any("platoon " in line for line in summary_text(report, None).splitlines())


class _WorldGapInfo(Node):
    """For the world check: every follower's PlatooningInfo carries, as its desired gap, the
    world's own gap (front-bumper downtracks on /sim/world_state), so the spacing error is
    the difference between the two measurements of the same gap."""

    IDS = tuple(f"veh{k}" for k in range(1, 8))

    def on_configure(self):
        self.pubs = {v: self.create_publisher(I, topics.PLATOONING_INFO.under(v)) for v in self.IDS}
        self.create_subscription(M.SimWorldState, topics.SIM_WORLD_STATE.name, self.on_state)

    def on_state(self, msg):
        front = {v.vehicle_id: (d, v.length_m) for v, d in zip(msg.vehicles, msg.downtrack_m)}
        for k, v in enumerate(self.IDS):
            gap = math.nan
            if k:
                ahead_front, ahead_length = front[self.IDS[k - 1]]
                gap = ahead_front - ahead_length - front[v][0]
            self.pubs[v].publish(I(header=msg.header, state=I.FOLLOWER if k else I.LEADER, platoon_id="P",
                                   members=list(self.IDS), host_position=k, desired_gap_m=gap))


def test_true_gaps_agree_with_the_world_and_its_disturbance_sets_the_window():
    from carma.sim.runner import ScenarioRunner

    class Check:
        name = "check"

        def attach(self, ctx):
            ctx.add_node(_WorldGapInfo, "world_gap_info", "/check")

        def finish(self):
            return {}

    collector = PlatoonMetrics(_WorldGapInfo.IDS)
    report = ScenarioRunner("platoon_disturbance", 1, metrics=[Check(), collector]).run(70.0)
    p = report["metrics"]["platoons"]["platoons"][0]
    assert p["steady_window_s"] == [40.0, 60.0] and p["disturbance_window_s"][0] == 60.0
    assert p["steady_samples"] == 6 * 201
    assert p["gap_error_rms_m"] < 1e-3 and max(p["max_spacing_error_m"]) < 1e-3
    assert p["disturbance_vehicle"] == "veh0"  # the CARMA leader (its operator runs the profile)


def test_a_session_without_platooning_has_no_platoon_keys():
    from carma.session import Session

    session = Session("cruise", seed=1)
    assert session.platoon_metrics is not None and session.platoon_metrics.vehicle_ids == ["veh1"]
    report = session.run(2.0)
    assert "platoons" not in report and "platoons" not in report["metrics"]
    assert "platooning" not in report["vehicles"]["veh1"]
