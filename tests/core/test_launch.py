"""Launch files: validation, one process and several."""

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from carma.core import Context
from carma.core.errors import ConfigError, NoSystemAt
from carma.core.launch import load_launch_file, run_launch
from carma.core.node import Node
from carma.msgs import carma_msgs

DEMO = Path(__file__).resolve().parents[2] / "src" / "carma" / "data" / "launch" / "demo.yaml"


def write(tmp_path, text):
    path = tmp_path / "launch.yaml"
    path.write_text(text)
    return path


def test_single_process_sim_launch(tmp_path):
    path = write(tmp_path, """
clock: sim
duration_s: 2
nodes:
  - {class: "carma.core.demo:Talker", name: talker, namespace: /demo, params: {period_s: 0.1}}
  - {class: "carma.core.demo:Listener", name: listener, namespace: /demo}
""")
    summary = run_launch(load_launch_file(path))
    assert summary["reports"]["/demo/talker"] == {"published": 20}
    assert summary["reports"]["/demo/listener"]["received"] == 20
    assert summary["sim_time_s"] == 2.0


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def wait_for(predicate, timeout_s: float = 60.0, period_s: float = 0.1) -> bool:
    """Poll ``predicate`` until it holds or a generous overall timeout passes (no fixed window)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return predicate()


def start_launch(path, *extra):
    # Its own session, like a job in a terminal: Ctrl-C there is SIGINT to the whole group.
    return subprocess.Popen([sys.executable, "-m", "carma", "launch", str(path), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


class Watcher:
    """A client of a launched system: counts /demo/chatter and reads the graph."""

    def __init__(self, endpoint: str) -> None:
        self.endpoint = endpoint
        self.ctx = None
        self.count = 0

    def connect(self) -> bool:
        try:
            self.ctx = Context.realtime(transport="zenoh", rosout=False,
                                        transport_options={"connect": [self.endpoint], "mode": "client"})
        except NoSystemAt:
            return False
        node = self.ctx.add_node(Node, "watcher", "/test")
        node.create_subscription(carma_msgs.Log, "/demo/chatter", self._on_message)
        return True

    def _on_message(self, _msg) -> None:
        self.count += 1

    def spin_until(self, predicate, timeout_s: float = 60.0) -> bool:
        return self.ctx.spin_until_done(predicate, timeout_s)

    def graph_has(self, *entries) -> bool:
        graph = set(self.ctx.transport.graph_snapshot(0.5))
        return all(entry in graph for entry in entries)

    def close(self) -> None:
        if self.ctx is not None:
            self.ctx.shutdown()


@pytest.fixture
def watcher_for():
    made = []

    def make(endpoint):
        watcher = Watcher(endpoint)
        made.append(watcher)
        assert wait_for(watcher.connect), f"no system came up at {endpoint}"
        return watcher

    yield make
    for watcher in made:
        watcher.close()


TWO_PROCESSES = """
clock: wall
zenoh: {{hub: "{hub}"}}
nodes:
  - {{class: "carma.core.demo:Listener", name: listener, namespace: /demo, process: a}}
  - {{class: "carma.core.demo:Talker", name: talker, namespace: /demo, process: b, params: {{period_s: 0.05}}}}
"""


@pytest.mark.parametrize(("stop_signal", "to_group"), [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=["ctrl-c-in-the-terminal", "sigterm-to-the-launch"])
def test_two_processes_over_zenoh_run_until_stopped(tmp_path, watcher_for, stop_signal, to_group):
    hub = free_endpoint()
    path = write(tmp_path, TWO_PROCESSES.format(hub=hub))
    launch = start_launch(path)
    try:
        watcher = watcher_for(hub)
        # Conditions, not a wall-clock window: both processes' nodes are in the graph, then
        # 40 messages (2 s at 20 Hz) pass while the listener is subscribed.
        assert wait_for(lambda: watcher.graph_has(
            ("subscription", "/demo/listener", "/demo/chatter", "carma_msgs/msg/Log"),
            ("publisher", "/demo/talker", "/demo/chatter", "carma_msgs/msg/Log")))
        seen = watcher.count
        assert watcher.spin_until(lambda: watcher.count >= seen + 40)
        if to_group:
            os.killpg(launch.pid, stop_signal)  # every process of the launch gets it
        else:
            launch.send_signal(stop_signal)  # the children only hear from their parent
        out, err = launch.communicate(timeout=60)
    finally:
        if launch.poll() is None:
            launch.kill()
            launch.communicate()
    assert launch.returncode == 0, err
    summary = json.loads(out)
    assert summary["stopped_by"] == stop_signal.name
    assert summary["children"] == {"b": 0}
    assert summary["reports"]["/demo/listener"]["received"] >= 20
    assert summary["reports"]["/demo/talker"]["published"] >= 40


def test_a_second_launch_on_the_same_endpoint_is_refused(tmp_path, watcher_for):
    hub = free_endpoint()
    path = write(tmp_path, f"""
transport: zenoh
zenoh: {{hub: "{hub}"}}
nodes:
  - {{class: "carma.core.demo:Talker", name: talker, namespace: /demo}}
""")
    first = start_launch(path)
    try:
        watcher = watcher_for(hub)
        assert wait_for(lambda: watcher.graph_has(("node", "/demo/talker", "", "")))
        second = subprocess.run([sys.executable, "-m", "carma", "launch", str(path)], capture_output=True,
                                text=True, timeout=60)
        assert second.returncode == 1
        assert second.stderr.strip().splitlines() == [
            f"error: {path}: cannot start: {hub} is already in use (another CARMA system is running there?); "
            "stop that system or set zenoh.hub to another endpoint"]
        assert first.poll() is None  # the running system is untouched
        first.send_signal(signal.SIGTERM)
        out, _ = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
            first.communicate()
    assert first.returncode == 0
    assert json.loads(out)["reports"]["/demo/talker"]["published"] > 0


def _children_of(path) -> list[int]:
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if str(path).encode() in cmdline and b"--child" in cmdline:
            pids.append(int(entry.name))
    return pids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


def test_children_stop_when_the_parent_is_killed(tmp_path, watcher_for):
    hub = free_endpoint()
    path = write(tmp_path, TWO_PROCESSES.format(hub=hub))
    launch = start_launch(path)
    try:
        watcher = watcher_for(hub)
        assert wait_for(lambda: watcher.graph_has(("node", "/demo/talker", "", "")))
        children = _children_of(path)
        assert len(children) == 1
        launch.kill()  # SIGKILL: no chance to stop the children itself
        launch.communicate()
        assert wait_for(lambda: not _alive(children[0])), "the child outlived its parent"
    finally:
        if launch.poll() is None:
            launch.kill()
            launch.communicate()
        for pid in _children_of(path):  # never leave an orphan behind, even when the test fails
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


def test_the_shipped_demo_uses_the_tools_default_endpoint_and_runs_until_stopped():
    from carma.cli._common import DEFAULT_HUB
    from carma.core.launch import transport_options

    launch = load_launch_file(DEMO)
    assert launch.zenoh.hub == DEFAULT_HUB == "tcp/127.0.0.1:7447"
    assert launch.duration_s is None
    assert launch.processes == ["talker", "listener"] and launch.transport == "zenoh"
    assert transport_options(launch, hub_role=True)["listen"] == [DEFAULT_HUB]
    assert transport_options(launch, hub_role=False) == {"connect": [DEFAULT_HUB], "mode": "client", "prefix": ""}


@pytest.mark.parametrize("text, message", [
    ("nodes: []\n", "a non-empty list of nodes is required"),
    ("nodes:\n  - {name: x}\n", r"nodes\[0\]: key 'class'"),
    ("nodes:\n  - {class: 'nomodule_xyz:X', name: x}\n", "cannot import module 'nomodule_xyz'"),
    ("nodes:\n  - {class: 'carma.core.demo:Nope', name: x}\n", "has no attribute 'Nope'"),
    ("nodes:\n  - {class: 'carma.core.demo:Talker', name: x, colour: red}\n", "key 'colour': unknown key"),
    ("clock: sim\nnodes:\n  - {class: 'carma.core.demo:Talker', name: x}\n", "required when clock is sim"),
    ("transport: dds\nnodes:\n  - {class: 'carma.core.demo:Talker', name: x}\n", "'dds' is not one of"),
])
def test_launch_file_rejections(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match=message):
        launch = load_launch_file(path)
        run_launch(launch)


def test_cli_launch_error_is_one_line(tmp_path):
    path = write(tmp_path, "nodes: []\n")
    out = subprocess.run([sys.executable, "-m", "carma", "launch", str(path)], capture_output=True, text=True)
    assert out.returncode == 1
    assert out.stderr.startswith("error: ") and len(out.stderr.strip().splitlines()) == 1
