"""``carma sim run NAME --ui --realtime`` and ``carma ui --connect`` as a user runs them:
separate processes, the address and token read from what they print."""

from __future__ import annotations

import json
import os
import queue
import re
import socket
import subprocess
import sys
import threading
import time

import pytest

roslibpy = pytest.importorskip("roslibpy", reason="roslibpy is in the test extra (pip install -e '.[test]')")

from carma.cli import main  # noqa: E402

ANNOUNCE = re.compile(r"^ui: rosbridge at ws://127\.0\.0\.1:(\d+)  operator token: (\S+)$")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proc:
    """A ``carma`` subprocess whose stdout lines arrive on a queue."""

    def __init__(self, *args: str, env: dict | None = None) -> None:
        environ = dict(os.environ)
        environ.update(env or {})
        self.proc = subprocess.Popen([sys.executable, "-m", "carma", *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=environ)
        self.lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def wait_line(self, pattern: re.Pattern, timeout_s: float) -> re.Match:
        deadline = time.monotonic() + timeout_s
        seen = []
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            seen.append(line)
            match = pattern.match(line)
            if match:
                return match
        self.stop()
        raise AssertionError(f"no line like {pattern.pattern!r}; saw {seen}; stderr: {self.proc.stderr.read()[-2000:]}")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
        self.proc.wait(timeout=20)


def connect(port: int, token: str | None = None):
    ros = roslibpy.Ros("127.0.0.1", port, transport="asyncio")
    if token is not None:
        ros.authenticate(token, "", "", "", 0, "operator", 0)
    ros.run(timeout=10)
    return ros


def test_sim_run_ui_prints_the_address_and_token_and_obeys_the_operator(cruise_ui_scenario, tmp_path):
    report = tmp_path / "report.json"
    run = Proc("sim", "run", cruise_ui_scenario, "--ui", "--ui-port", "0", "--realtime", "--duration", "8",
               "--report", str(report))
    try:
        port, token = run.wait_line(ANNOUNCE, 30.0).groups()
        ros = connect(int(port), token)
        try:
            states: list = []
            roslibpy.Topic(ros, "/veh1/guidance/state", "carma_msgs/GuidanceState").subscribe(states.append)
            deadline = time.monotonic() + 10.0
            answer = {"success": False}
            while not answer["success"] and time.monotonic() < deadline:  # drivers may still be starting
                answer = roslibpy.Service(ros, "/veh1/guidance/engage", "carma_msgs/SetGuidanceEngaged").call(
                    roslibpy.ServiceRequest({"engage": True}), timeout=5)
                time.sleep(0.5)
            assert answer["success"], answer
            while not (states and states[-1]["state_name"] == "ENGAGED") and time.monotonic() < deadline + 3:
                time.sleep(0.1)
            assert states[-1]["state_name"] == "ENGAGED"
        finally:
            ros.close()
        assert run.proc.wait(timeout=30) == 0
    finally:
        run.stop()
    figures = json.loads(report.read_text())["metrics"]["ui"]
    assert figures["clients_total"] == 1 and figures["authenticated"] == 1 and figures["refused"] == 0
    assert figures["ops"]["subscribe"] == 1 and figures["ops"]["auth"] == 1


def test_a_taken_port_is_one_line_before_the_run(capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code = main(["sim", "run", "cruise", "--ui", "--ui-port", str(port), "--realtime", "--duration", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert err[-1].startswith(f"error: ui server: cannot listen on 127.0.0.1:{port}")


def test_a_short_token_is_refused(capsys, monkeypatch):
    monkeypatch.setenv("CARMA_UI_TOKEN", "short")
    assert main(["sim", "run", "cruise", "--ui", "--ui-port", "0", "--duration", "1"]) == 1
    assert "operator token (CARMA_UI_TOKEN or --token): must be at least 16 characters" in capsys.readouterr().err


def test_carma_ui_bridges_a_system_over_zenoh():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    system = Proc("sim", "run", "cruise", "--realtime", "--transport", "zenoh", "--zenoh-listen", endpoint,
                  "--duration", "12")
    ui = None
    try:
        time.sleep(3.0)  # the hub listens once the session is built
        ui = Proc("ui", "--connect", endpoint, "--port", "0", "--duration", "6",
                  env={"CARMA_UI_TOKEN": "zenoh-bridge-token-0123"})
        port, token = ui.wait_line(ANNOUNCE, 20.0).groups()
        assert token == "zenoh-bridge-token-0123"
        ros = connect(int(port))
        try:
            # topics and services come from the graph every process announces (refreshed every
            # second), each when its node announces it: wait for both on a loaded machine
            deadline = time.monotonic() + 10.0
            while ("/veh1/environment/host_state" not in ros.get_topics()
                   or "/veh1/guidance/get_plugins" not in ros.get_services()):
                assert time.monotonic() < deadline, "the system's topics and services never appeared"
                time.sleep(0.5)
            assert ros.get_topic_type("/veh1/environment/host_state") == "carma_msgs/msg/HostState"
            hosts: list = []
            roslibpy.Topic(ros, "/veh1/environment/host_state", "carma_msgs/HostState").subscribe(hosts.append)
            plugins = roslibpy.Service(ros, "/veh1/guidance/get_plugins", "carma_msgs/GetPlugins").call(
                roslibpy.ServiceRequest(), timeout=5)
            assert "Cruising" in [p["name"] for p in plugins["plugins"]]
            with pytest.raises(roslibpy.core.ServiceException, match="refused"):
                roslibpy.Service(ros, "/veh1/guidance/engage", "carma_msgs/SetGuidanceEngaged").call(
                    roslibpy.ServiceRequest({"engage": False}), timeout=5)
            deadline = time.monotonic() + 3.0
            while len(hosts) < 10 and time.monotonic() < deadline:
                time.sleep(0.1)
            assert len(hosts) >= 10 and hosts[-1]["speed_mps"] > 10.0
        finally:
            ros.close()
        assert ui.proc.wait(timeout=20) == 0
        assert "1 clients" in ui.proc.stderr.read()
    finally:
        if ui is not None:
            ui.stop()
        system.stop()
