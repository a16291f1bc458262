"""The speed harmonization core: the advisory algorithm, the corridor, the service, the HTTP
codec on the cellular link, and the simulated app answering over a frame loopback."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from carma.core import Context, Node
from carma.environment.v2x.http_link import (
    PSID_HTTP,
    CellularHttpClient,
    HttpCodecError,
    HttpRequest,
    HttpResponse,
    decode_request,
    decode_response,
    encode_request,
    encode_response,
)
from carma.infrastructure.speed_harmonization.algorithm import (
    AlgorithmParams,
    Report,
    advisory_speed,
    estimate_queue,
    rate_limited,
)
from carma.infrastructure.speed_harmonization.app import SpeedHarmonizationNode, build_service
from carma.infrastructure.speed_harmonization.corridor import load_corridor
from carma.infrastructure.speed_harmonization.errors import RequestError, SpeedHarmonizationError
from carma.msgs import carma_msgs
from carma.sim.road_catalog import get_road

ROAD = get_road("freeway_speed_zones")


def _limit(s: float) -> float:
    return 26.8 if s < 2400.0 else 17.9


# ------------------------------------------------------------------------ algorithm
def test_ramp_decelerates_at_the_advisory_rate_and_stays_within_limit_and_floor():
    p = AlgorithmParams(bottleneck_downtrack_m=2400.0, advisory_decel_mps2=0.3, queue_buffer_m=100.0,
                        control_distance_m=1200.0, min_speed_mps=5.0)
    q = estimate_queue([], 0.0, p, _limit)
    assert (q.source, q.tail_m, q.target_speed_mps) == ("configured", 2400.0, 17.9)
    s = np.arange(1000.0, 2400.0, 10.0)
    v = np.array([advisory_speed(x, q, p, _limit(x)) for x in s])
    assert np.all(np.diff(v) <= 1e-9)  # never speeds up towards the zone
    assert np.all(v <= 26.8 + 1e-9) and np.all(v >= 17.9 - 1e-9)
    assert advisory_speed(1100.0, q, p, 26.8) == 26.8  # beyond control_distance_m: the limit
    assert advisory_speed(2350.0, q, p, 26.8) == pytest.approx(17.9)  # inside the buffer: the target
    # on the ramp, v^2 falls by 2 * a per metre: the deceleration is advisory_decel_mps2
    v1, v2 = advisory_speed(2000.0, q, p, 99.0), advisory_speed(2100.0, q, p, 99.0)
    assert (v1**2 - v2**2) / (2.0 * 100.0) == pytest.approx(0.3)
    # the limit drops right at the bottleneck's start (a waypoint a few cm off): the zone's limit counts
    from carma.infrastructure.speed_harmonization.corridor import load_corridor as _load
    corridor = _load("speed_harmonization_lane0")
    assert estimate_queue([], 0.0, p, corridor.speed_limit_at).target_speed_mps == pytest.approx(17.88, abs=0.01)
    slow = AlgorithmParams(bottleneck_downtrack_m=2400.0, bottleneck_speed_mps=1.0, min_speed_mps=5.0)
    assert advisory_speed(2390.0, estimate_queue([], 0.0, slow, _limit), slow, 26.8) == 5.0  # the floor
    assert advisory_speed(3100.0, q, p, 17.9) == 17.9  # past the bottleneck's end: the limit


def test_queue_tail_comes_from_fresh_slow_reports_upstream_of_the_bottleneck():
    p = AlgorithmParams(bottleneck_downtrack_m=2400.0, slow_speed_ratio=0.6, status_timeout_s=3.0)
    reports = [Report("a", 2100.0, 8.0, 10.0), Report("b", 2200.0, 10.0, 10.0), Report("c", 2300.0, 12.0, 10.0),
               Report("d", 1900.0, 25.0, 10.0),        # fast: not congestion
               Report("e", 1800.0, 3.0, 5.0)]          # slow but stale (5 s old)
    q = estimate_queue(reports, 10.0, p, _limit)
    assert (q.source, q.tail_m, q.target_speed_mps, q.slow_reports) == ("reports", 2100.0, 10.0, 3)
    none = estimate_queue([Report("a", 1000.0, 3.0, 0.0)], 0.0, AlgorithmParams(), _limit)
    assert none.source == "reports" and none.tail_m == 1000.0  # no bottleneck configured: anywhere
    assert estimate_queue([], 0.0, AlgorithmParams(), _limit).source == "none"
    assert advisory_speed(500.0, estimate_queue([], 0.0, AlgorithmParams(), _limit), AlgorithmParams(), 26.8) == 26.8


def test_command_changes_are_rate_limited_in_time():
    p = AlgorithmParams(command_decel_mps2=1.0, command_accel_mps2=0.5)
    assert rate_limited(None, 18.0, 1.0, p, 26.8) == 18.0
    assert rate_limited(25.0, 18.0, 1.0, p, 26.8) == 24.0
    assert rate_limited(18.0, 25.0, 2.0, p, 26.8) == 19.0
    assert rate_limited(26.0, 30.0, 10.0, p, 26.8) == 26.8  # never above the limit


# ------------------------------------------------------------------------ corridor, service
def test_corridor_locates_lane_centres_along_the_route():
    corridor = load_corridor("speed_harmonization_lane0")
    for s in (0.0, 799.0, 1555.0, 2999.0):
        lat, lon, _ = ROAD.to_geodetic(s, 3.7 + 1.85)  # lane 1's centre
        along, off = corridor.locate(float(lat), float(lon))
        assert along == pytest.approx(s, abs=0.3) and off == pytest.approx(3.7, abs=0.1)
    assert corridor.speed_limit_at(1000.0) == pytest.approx(50 * 0.44704)
    assert corridor.speed_limit_at(2500.0) == pytest.approx(40 * 0.44704)
    with pytest.raises(SpeedHarmonizationError, match="no route file 'nope'"):
        load_corridor("nope")


def test_service_refusals_change_nothing():
    service = build_service({"bottleneck_downtrack_m": 2400.0, "max_vehicles": 1}, "test")
    vid = service.register(0.0, {"name": "veh1"})
    with pytest.raises(RequestError) as full:
        service.register(0.0)
    assert full.value.status == 503 and len(service.sessions) == 1
    with pytest.raises(RequestError, match="missing field 'heading'"):
        service.post_status(1.0, vid, {"speed": 20.0, "lat": 38.98, "lon": -77.08, "accel": 0.0,
                                       "automatedControlState": "ENGAGED"})
    assert service.sessions[vid].status is None and service.sessions[vid].last_seen_s == 0.0
    with pytest.raises(SpeedHarmonizationError, match="test"):
        build_service({"route": "nope"}, "test")


def test_sessions_without_status_expire():
    service = build_service({"session_timeout_s": 5.0}, "test")
    service.register(0.0)
    service.register(4.0)
    service.register(6.0)  # the first has been silent for 6 s
    assert sorted(service.sessions) == ["2", "3"] and service.stats.expired == 1


# ------------------------------------------------------------------------ HTTP/1.1 codec
def test_http_codec_round_trips_and_refuses_malformed_messages():
    req = HttpRequest("POST", "/status/3", (("X-Carma-Request-Id", "9"),), b'{"speed": 1}')
    assert decode_request(encode_request(req)).body == b'{"speed": 1}'
    assert decode_request(encode_request(req)).header("x-carma-request-id") == "9"
    resp = HttpResponse(201, (("Location", "/vehicles/1"),), b"")
    raw = encode_response(resp)
    assert raw.startswith(b"HTTP/1.1 201 Created\r\n")
    assert decode_response(raw).header("location") == "/vehicles/1"
    for bad, needle in ((b"GET /x HTTP/1.1\r\n", "no blank line"),
                        (b"GET /x HTTP/1.0\r\n\r\n", "not 'METHOD /path HTTP/1.1'"),
                        (b"POST /x HTTP/1.1\r\nContent-Length: 5\r\n\r\nab", "Content-Length 5 but 2"),
                        (b"POST /x HTTP/1.1\r\nbroken\r\n\r\n", "malformed header"),
                        (b"POST /x HTTP/1.1\r\n\r\nbody", "without Content-Length")):
        with pytest.raises(HttpCodecError, match=needle):
            decode_request(bad)
    with pytest.raises(HttpCodecError, match="method 'BREW'"):
        encode_request(HttpRequest("BREW", "/pot"))


# ------------------------------------------------------------------------ the app over frames
class _Air(Node):
    """A loopback for the test: frames from one comms outbound arrive at the other's inbound
    after ``latency_s`` (the radio model's job in a scenario), the sender as ``peer_id``."""

    def on_configure(self) -> None:
        self.dropped = 0
        for src, dst in (("veh1", "sh_server"), ("sh_server", "veh1")):
            pub = self.create_publisher(carma_msgs.V2xFrame, f"/{dst}/drivers/comms/inbound")
            self.create_subscription(carma_msgs.V2xFrame, f"/{src}/drivers/comms/outbound",
                                     lambda f, src=src, pub=pub: self._carry(f, src, pub))

    def _carry(self, frame, src, pub) -> None:
        if self.params.get("drop", False):
            self.dropped += 1
            return
        out = carma_msgs.V2xFrame(header=frame.header, psid=frame.psid, channel=frame.channel, peer_id=src,
                                  payload=np.asarray(frame.payload, dtype=np.uint8))
        self.call_later(self.params.get("latency_s", 0.05), lambda: pub.publish(out))


class _Vehicle(Node):
    def on_configure(self) -> None:
        self.client = CellularHttpClient(self, "sh_server")


def _world(drop: bool = False):
    ctx = Context.simulated(seed=1)
    service = build_service({"bottleneck_downtrack_m": 2400.0}, "test")
    server = ctx.add_node(SpeedHarmonizationNode, "speed_harmonization", "/sh_server", service=service)
    air = ctx.add_node(_Air, "air", "/sim", {"drop": drop})
    veh = ctx.add_node(_Vehicle, "sh_client", "/veh1/guidance")
    return ctx, service, server, air, veh


def test_app_answers_http_frames_over_the_cellular_link():
    ctx, service, server, _air, veh = _world()
    results = []
    try:
        lat, lon, _ = ROAD.to_geodetic(2000.0, 1.85)
        veh.client.request("POST", "/vehicles", {"name": "veh1"}, on_response=results.append)
        ctx.spin_for(0.5)
        assert results[0].ok and results[0].response.header("Location") == "/vehicles/1"
        assert results[0].round_trip_s == pytest.approx(0.1)
        status = {"speed": 25.0, "lat": float(lat), "lon": float(lon), "heading": 45.0, "accel": 0.0,
                  "automatedControlState": "ENGAGED"}
        veh.client.request("POST", "/status/1", status, on_response=results.append)
        veh.client.request("GET", "/commands/1", on_response=results.append)
        veh.client.request("GET", "/commands/2", on_response=results.append)
        ctx.spin_for(0.5)
        assert [r.response.status for r in results[1:]] == [204, 200, 404]
        command = results[2].response.json()
        assert 17.9 < command["speedCommand"] < 26.9 and command["commandConfidence"] == 0.8
        assert "no vehicle session '2'" in results[3].response.json()["error"]
        assert service.stats.requests == {"register": 1, "status": 1, "commands": 2}
        assert service.stats.errors == {404: 1}
        # a frame that is not HTTP is counted and never answered
        pub = server.create_publisher(carma_msgs.V2xFrame, "/sh_server/drivers/comms/inbound")
        pub.publish(carma_msgs.V2xFrame(psid=PSID_HTTP, channel="cellular", peer_id="veh1",
                                        payload=np.frombuffer(b"hello", dtype=np.uint8)))
        ctx.spin_for(0.2)
        assert server.bad_frames == 1 and veh.client.counters.bad_frames == 0
    finally:
        ctx.shutdown()


def test_lost_requests_time_out_once():
    ctx, _service, _server, air, veh = _world(drop=True)
    results = []
    try:
        veh.client.request("POST", "/vehicles", on_response=results.append, timeout_s=1.0)
        ctx.spin_for(3.0)
        assert len(results) == 1 and results[0].response is None
        assert "no response from sh_server within 1 s" in results[0].error
        assert veh.client.counters.timeouts == 1 and air.dropped == 1
    finally:
        ctx.shutdown()


@pytest.mark.parametrize("name", ["speed-harmonization", "speed-harmonization-lane-drop"])
def test_scenario_files_differ_only_by_the_server_and_the_plugin(name):
    import yaml

    from carma.sim.scenario import SCENARIOS_DIR

    on = yaml.safe_load((SCENARIOS_DIR / f"{name}.yaml").read_text())
    off = yaml.safe_load((SCENARIOS_DIR / f"{name}-baseline.yaml").read_text())
    assert [a["app"] for a in on["infrastructure"][0].pop("apps")] == ["speed_harmonization"]
    for v in on["vehicles"]:
        v["config"] = copy.deepcopy(v["config"])  # the files share one config through a YAML anchor
        assert v["config"]["operator"].pop("plugins_on") == ["SpeedHarmonization"]
        assert v["config"].pop("guidance")["plugin_params"]["SpeedHarmonization"]["server_url"] == \
            "cellular://sh_server"
    for key in ("name", "description"):
        on.pop(key), off.pop(key)
    assert on == off
    assert not math.isnan(on["duration_s"])


def test_message_node_leaves_http_frames_alone():
    """HTTP on the cellular link arrives on the same comms inbound topic as J2735: the Message
    node counts it as ignored, never as a decode error."""
    from carma.environment.v2x.node import MessageNode

    ctx = Context.simulated(seed=7)
    try:
        node = ctx.add_node(MessageNode, "message", namespace="/veh1/environment")
        feeder = ctx.add_node(Node, "feeder", "/test")
        pub = feeder.create_publisher(carma_msgs.V2xFrame, "/veh1/drivers/comms/inbound")
        raw = encode_response(HttpResponse(204, (("X-Carma-Request-Id", "1"),)))
        pub.publish(carma_msgs.V2xFrame(psid=PSID_HTTP, channel="cellular", peer_id="sh_server",
                                        payload=np.frombuffer(raw, dtype=np.uint8)))
        ctx.spin_for(0.05)
        assert node.counts["ignored"] == 1 and node.counts["decode_errors"] == 0
    finally:
        ctx.shutdown()
