"""The speed harmonization server over real HTTP on 127.0.0.1 (uvicorn in a thread, httpx)."""

from __future__ import annotations

import socket
import threading
import time

import httpx
import pytest
import uvicorn

from carma.cli import main as cli_main
from carma.infrastructure.speed_harmonization.http_app import create_app, load_service
from carma.sim.road_catalog import get_road

ROAD = get_road("freeway_speed_zones")


def _status(downtrack_m: float, speed_mps: float, lane_offset_m: float = 1.85, **extra) -> dict:
    lat, lon, _ = ROAD.to_geodetic(float(downtrack_m), lane_offset_m)
    body = {"speed": speed_mps, "lat": float(lat), "lon": float(lon), "heading": 45.0, "accel": 0.0,
            "radarDistance": 40.0, "radarRelativeSpeed": -1.0, "automatedControlState": "ENGAGED",
            "latency": {"roundTripMs": 80.0}}
    body.update(extra)
    return body


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def server():
    """(base URL, service, clock setter): uvicorn serving the app on a free 127.0.0.1 port."""
    service = load_service({"bottleneck_downtrack_m": 2400.0, "bottleneck_length_m": 600.0})
    now = {"t": 10.0}
    app = create_app(service, clock=lambda: now["t"])
    port = _free_port()
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="error", lifespan="off")
    srv = uvicorn.Server(config)
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10.0
    while not srv.started:
        assert time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.02)
    try:
        yield f"http://127.0.0.1:{port}", service, now
    finally:
        srv.should_exit = True
        thread.join(timeout=10.0)


def test_session_status_and_command_over_http(server):
    url, service, now = server
    with httpx.Client(base_url=url) as client:
        r = client.post("/vehicles", json={"name": "veh1"})
        assert r.status_code == 201
        vid = r.json()["id"]
        assert r.headers["location"] == f"/vehicles/{vid}"
        # 1 km upstream of the configured work zone at 2400 m: inside control_distance_m (1200 m)
        assert client.post(f"/status/{vid}", json=_status(1400.0, 26.0)).status_code == 204
        r = client.get(f"/commands/{vid}")
        assert r.status_code == 200
        cmd = r.json()
        assert set(cmd) == {"speedCommand", "commandConfidence", "timestamp"}
        limit = 22.352  # 1400 m lies in the 50 mph zone
        assert 17.88 < cmd["speedCommand"] <= limit + 1e-3
        assert cmd["commandConfidence"] == pytest.approx(0.8)  # the configured bottleneck alone
        assert cmd["timestamp"] == 10_000
        # in the work zone the command is the zone's speed (the 40 mph limit)
        now["t"] = 60.0
        client.post(f"/status/{vid}", json=_status(2500.0, 17.0))
        assert client.get(f"/commands/{vid}").json()["speedCommand"] == pytest.approx(17.882, abs=0.01)
        info = client.get("/").json()
        assert info["sessions"] == 1 and info["queue"]["source"] == "configured"
        assert client.delete(f"/vehicles/{vid}").status_code == 204
        assert client.get(f"/commands/{vid}").status_code == 404
    assert service.stats.registered == 1 and service.stats.deregistered == 1


@pytest.mark.parametrize("method, path, body, status, needle", [
    ("POST", "/status/1", b"{not json", 400, "body is not JSON"),
    ("POST", "/status/1", b'{"speed": 20}', 400, "missing field 'lat'"),
    ("POST", "/status/1", None, 400, "must be a JSON object"),
    ("GET", "/commands/99", None, 404, "no vehicle session '99'"),
    ("DELETE", "/vehicles/99", None, 404, "no vehicle session '99'"),
    ("GET", "/nowhere", None, 404, "no such endpoint"),
    ("PUT", "/vehicles", None, 405, "method not allowed"),
    ("POST", "/vehicles", b'{"nam": "x"}', 400, "unknown field(s) ['nam']"),
    ("POST", "/status/1", b"x" * 20000, 413, "exceeds"),
])
def test_bad_requests_get_4xx_json_errors_and_change_nothing(server, method, path, body, status, needle):
    url, service, _now = server
    with httpx.Client(base_url=url) as client:
        vid = client.post("/vehicles").json()["id"]
        assert vid == "1"
        client.post("/status/1", json=_status(1000.0, 22.0))
        before = dict(service.sessions["1"].status)
        r = client.request(method, path, content=body)
        assert r.status_code == status
        assert r.headers["content-type"].startswith("application/json")
        assert needle in r.json()["error"]
        assert service.sessions["1"].status == before and list(service.sessions) == ["1"]


def test_bad_status_values_are_refused_by_field(server):
    url, service, _now = server
    with httpx.Client(base_url=url) as client:
        client.post("/vehicles")
        cases = [
            (_status(1000.0, 22.0, automatedControlState="ON"), "automatedControlState"),
            (_status(1000.0, float("nan")) | {"speed": "fast"}, "'speed' must be a finite number"),
            (_status(1000.0, 22.0, heading=400.0), "'heading' = 400.0 is outside"),
            (_status(1000.0, 22.0, lane_offset_m=200.0), "off the corridor"),
            (_status(1000.0, 22.0, latency={"rtt": 1}), "unknown latency field(s) ['rtt']"),
        ]
        for body, needle in cases:
            r = client.post("/status/1", json=body)
            assert r.status_code == 400, body
            assert needle in r.json()["error"]
        assert service.sessions["1"].status is None
        r = client.get("/commands/1")
        assert r.status_code == 409 and "no status yet" in r.json()["error"]
    assert service.stats.errors == {400: 5, 409: 1}


def test_cli_refuses_a_bad_configuration(tmp_path, capsys):
    config = tmp_path / "sh.yaml"
    config.write_text("advisory_decel_mps2: -1\n")
    assert cli_main(["infra", "speed-harmonization", "--port", "0", "--config", str(config)]) != 0
    err = capsys.readouterr().err
    assert "advisory_decel_mps2" in err and str(config) in err
    assert cli_main(["infra", "speed-harmonization", "--port", "0", "--set", "route=nowhere"]) != 0
    assert "no route file 'nowhere'" in capsys.readouterr().err


def test_the_plugins_httpx_client_talks_to_the_real_server(server):
    """``http_link.HttpxClient`` (what ``services.http_client("http://...")`` builds in a
    real-time run): requests on its worker thread, answers handed to ``deliver``."""
    from carma.environment.v2x.http_link import HttpxClient

    url, service, _now = server
    results = []
    done = threading.Event()

    def deliver(callback, result):
        callback(result)
        if len(results) == 4:
            done.set()

    client = HttpxClient(url, deliver, time.monotonic)
    try:
        client.request("POST", "/vehicles", {"name": "veh9"}, on_response=results.append)
        client.request("POST", "/status/1", _status(1500.0, 24.0), on_response=results.append)
        client.request("GET", "/commands/1", on_response=results.append)
        client.request("GET", "/commands/5", on_response=results.append)
        assert done.wait(10.0)
    finally:
        client.close()
    assert [r.response.status for r in results] == [201, 204, 200, 404]
    assert results[0].response.header("location") == "/vehicles/1"
    assert results[2].response.json()["commandConfidence"] == pytest.approx(0.8)
    assert all(r.round_trip_s > 0.0 for r in results)
    assert service.sessions["1"].name == "veh9"
    # a server that is not there: the error, never an exception
    dead = HttpxClient(f"http://127.0.0.1:{_free_port()}", lambda cb, r: cb(r), time.monotonic)
    failed = []
    dead.request("GET", "/", on_response=failed.append, timeout_s=1.0)
    dead.close(wait_s=5.0)
    assert failed and failed[0].response is None and "ConnectError" in failed[0].error
