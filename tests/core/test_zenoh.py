"""Two OS processes exchange typed messages and a service call over Zenoh on 127.0.0.1."""

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from carma.core import Context
from carma.core.demo import Listener
from carma.core.node import Node
from carma.msgs import carma_msgs

PEER = Path(__file__).with_name("zenoh_peer.py")


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@pytest.fixture
def peer():
    endpoint = free_endpoint()
    proc = subprocess.Popen([sys.executable, str(PEER), endpoint, "20"], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    yield endpoint
    proc.terminate()
    proc.wait(timeout=10)


def test_typed_messages_and_a_service_call_cross_processes(peer):
    ctx = Context.realtime(transport="zenoh", transport_options={"connect": [peer], "listen": []})
    try:
        listener = ctx.add_node(Listener, "listener", "/demo")
        assert ctx.spin_until_done(lambda: listener.count >= 5, timeout_s=10.0)
        assert listener.last.startswith("hello ")
        caller = ctx.add_node(Node, "caller", "/demo")
        client = caller.create_client(carma_msgs.GetStatus, "/demo/talker/get_status")
        response = client.call(carma_msgs.GetStatus.Request(), timeout_s=5.0)
        assert response.status.name == "/demo/talker"
        assert response.status.status == carma_msgs.DriverStatus.OPERATIONAL
        entries = ctx.transport.graph_snapshot(2.0)
        assert ("publisher", "/demo/talker", "/demo/chatter", "carma_msgs/msg/Log") in entries
        assert ("service", "/demo/talker", "/demo/talker/get_status", "carma_msgs/srv/GetStatus") in entries
    finally:
        ctx.shutdown()


def run_cli(*args, timeout=30):
    return subprocess.run([sys.executable, "-m", "carma", *args], capture_output=True, text=True, timeout=timeout)


def test_cli_node_list(peer):
    out = run_cli("node", "list", "--connect", peer)
    assert out.returncode == 0, out.stderr
    assert "/demo/talker" in out.stdout.split()


def test_cli_topic_list_and_echo(peer):
    listing = run_cli("topic", "list", "--connect", peer)
    assert "/demo/chatter [carma_msgs/msg/Log]" in listing.stdout
    echo = run_cli("topic", "echo", "/demo/chatter", "-n", "2", "--timeout", "10", "--connect", peer)
    lines = echo.stdout.strip().splitlines()
    assert echo.returncode == 0 and len(lines) == 2
    assert json.loads(lines[0])["msg"].startswith("hello ")


def test_cli_topic_hz(peer):
    out = run_cli("topic", "hz", "/demo/chatter", "--window", "1.0", "--reports", "1", "--connect", peer)
    rate = float(out.stdout.split("average rate ")[1].split()[0])
    assert 30 < rate < 70  # the peer publishes at 50 Hz


def test_cli_service_call(peer):
    out = run_cli("service", "call", "/demo/talker/get_status", "{}", "--connect", peer)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["status"]["name"] == "/demo/talker"


def test_cli_service_call_unknown_service_is_one_line_error(peer):
    out = run_cli("service", "call", "/demo/nobody", "{}", "--connect", peer)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines() == ["error: service /demo/nobody: not found in the running system "
                                               "(give --type to call anyway)"]
