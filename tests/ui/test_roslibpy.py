"""Acceptance: roslibpy, a standard rosbridge client, against ``carma sim run cruise --ui
--realtime`` (the same session objects, on an ephemeral loopback port).

The scenario (``cruise_ui_scenario`` in conftest.py) is cruise where only the UI engages:
the vehicle holds 20 m/s under its simulated driver and speeds up to the route's limit only
once guidance is engaged.
"""

from __future__ import annotations

import threading
import time

import pytest

roslibpy = pytest.importorskip("roslibpy", reason="roslibpy is in the test extra (pip install -e '.[test]')")

from carma.session import Session  # noqa: E402
from carma.ui.service import UiService  # noqa: E402

TOKEN = "acceptance-token-0123456789"
STATE = "/veh1/guidance/state"
HOST = "/veh1/environment/host_state"
ENGAGED = 3


@pytest.fixture(scope="module")
def cruise(cruise_ui_scenario):
    """The scenario in real time with the UI, as ``carma sim run --ui --realtime`` runs it;
    stopped at the end of the module."""
    session = Session(cruise_ui_scenario, seed=1, realtime=True)
    ui = UiService(port=0, token=TOKEN, announce=None)
    session.runner.metrics.append(ui)
    reports: list = []
    runner = threading.Thread(target=lambda: reports.append(session.run(120.0)), daemon=True)
    runner.start()
    assert ui.ready.wait(30.0), "the session did not start the UI"
    yield session, ui
    session.stop()
    runner.join(20.0)
    assert reports, "the session did not end"
    assert reports[0]["metrics"]["ui"]["clients_total"] >= 2


def client(ui: UiService, token: str | None = None):
    ros = roslibpy.Ros("127.0.0.1", ui.server.port, transport="asyncio")
    if token is not None:
        ros.authenticate(token, "", "", "", 0, "operator", 0)  # sent as soon as the connection is ready
    ros.run(timeout=10)
    return ros


def collect(ros, topic: str, type_name: str) -> tuple[list, "roslibpy.Topic"]:
    got: list = []
    sub = roslibpy.Topic(ros, topic, type_name)
    sub.subscribe(got.append)
    return got, sub


def wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        time.sleep(0.05)


def test_list_topics_subscribe_and_read_only_service(cruise):
    session, ui = cruise
    ros = client(ui)
    try:
        topics = ros.get_topics()
        assert {STATE, HOST, "/sim/world_state"} <= set(topics)
        assert ros.get_topic_type(HOST) == "carma_msgs/msg/HostState"
        services = ros.get_services()
        assert {"/veh1/guidance/engage", "/veh1/guidance/get_plugins", "/rosapi/topics"} <= set(services)
        assert ros.get_service_type("/veh1/guidance/engage") == "carma_msgs/srv/SetGuidanceEngaged"
        assert "/ui/rosbridge" in ros.get_nodes()
        states, _ = collect(ros, STATE, "carma_msgs/GuidanceState")
        hosts, _ = collect(ros, HOST, "carma_msgs/msg/HostState")
        t0 = time.monotonic()
        wait_for(lambda: len(hosts) >= 20 and len(states) >= 2, 8.0, "guidance state and host state")
        rate_hz = len(hosts) / (time.monotonic() - t0)
        assert rate_hz > 5.0  # published at 10 Hz
        assert hosts[-1]["speed_mps"] > 15.0 and states[-1]["state_name"]
        plugins = roslibpy.Service(ros, "/veh1/guidance/get_plugins", "carma_msgs/GetPlugins").call(
            roslibpy.ServiceRequest(), timeout=5)
        assert "Cruising" in [p["name"] for p in plugins["plugins"]]
    finally:
        ros.close()


def test_commands_need_the_operator_token(cruise):
    session, ui = cruise
    observer = client(ui)
    operator = None
    try:
        states, _ = collect(observer, STATE, "carma_msgs/GuidanceState")
        hosts, _ = collect(observer, HOST, "carma_msgs/HostState")
        limits, _ = collect(observer, "/veh1/ui/speed_limit", "carma_msgs/OperatorSpeedLimit")
        wait_for(lambda: states and states[-1]["state_name"] in ("DRIVERS_READY", "ACTIVE")
                 and not states[-1]["engage_blocker"], 10.0, "guidance ready to engage")

        engage = roslibpy.Service(observer, "/veh1/guidance/engage", "carma_msgs/SetGuidanceEngaged")
        with pytest.raises(roslibpy.core.ServiceException, match="refused"):
            engage.call(roslibpy.ServiceRequest({"engage": True}), timeout=5)
        command = roslibpy.Topic(observer, "/veh1/ui/speed_limit", "carma_msgs/OperatorSpeedLimit")
        command.publish(roslibpy.Message({"active": True, "speed_mps": 5.0}))
        time.sleep(1.5)
        assert limits == []  # the publish was refused
        assert all(s["state"] != ENGAGED for s in states)
        speed_before = hosts[-1]["speed_mps"]
        assert speed_before < 21.0  # the simulated driver holds about 20 m/s
        bridge_fqn = ui.bridge.node.fqn
        assert bridge_fqn not in session.runner.ctx.graph.topics["/veh1/ui/speed_limit"].publishers

        operator = client(ui, TOKEN)
        answer = roslibpy.Service(operator, "/veh1/guidance/engage", "carma_msgs/SetGuidanceEngaged").call(
            roslibpy.ServiceRequest({"engage": True}), timeout=5)
        assert answer["success"] is True, answer
        wait_for(lambda: states[-1]["state"] == ENGAGED, 5.0, "guidance ENGAGED")
        wait_for(lambda: hosts[-1]["speed_mps"] > speed_before + 1.5, 10.0, "the vehicle to speed up on its route")
    finally:
        observer.close()
        if operator is not None:
            operator.close()
