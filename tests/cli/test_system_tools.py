"""``carma node|topic|service`` against a system started with ``carma launch`` (the README
tour), and their one-line errors when no system runs.  Every wait is a bounded poll for a
condition, never a fixed window."""

from __future__ import annotations

import contextlib
import io
import json
import signal
import socket
import subprocess
import sys
import time

import pytest

from carma.core.transport.zenoh import zenoh_reason

LAUNCH = """
clock: wall
zenoh: {{hub: "{hub}"}}
nodes:
  - {{class: "carma.core.demo:Talker", name: talker, namespace: /demo, process: talker, params: {{period_s: 0.05}}}}
  - {{class: "carma.core.demo:Listener", name: listener, namespace: /demo, process: listener}}
"""


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """Run ``carma ARGS`` in this process (no interpreter start-up per call): exit code and output."""
    from carma.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def wait_for(predicate, timeout_s: float = 60.0, period_s: float = 0.2) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return predicate()



def _sigint_default() -> None:
    """In a child: SIGINT at its default, also when the tests run in the background (where the
    shell starts them with SIGINT ignored, and Python then installs no KeyboardInterrupt)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)

@pytest.fixture(scope="module")
def system(tmp_path_factory):
    """A two-process launch on a free endpoint, up (both nodes in the graph) before use."""
    hub = free_endpoint()
    path = tmp_path_factory.mktemp("launch") / "demo.yaml"
    path.write_text(LAUNCH.format(hub=hub))
    proc = subprocess.Popen([sys.executable, "-m", "carma", "launch", str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_default)

    def up() -> bool:
        out = run_cli("node", "list", "--connect", hub)
        return out.returncode == 0 and {"/demo/talker", "/demo/listener"} <= set(out.stdout.split())

    try:
        assert wait_for(up), "the launched system did not come up"
        yield hub
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


def test_node_list_shows_every_process(system):
    out = run_cli("node", "list", "--connect", system)
    assert out.returncode == 0
    assert out.stdout.split() == ["/demo/listener", "/demo/talker"]


def test_topic_list_shows_publishers_and_subscribers_of_both_processes(system):
    out = run_cli("topic", "list", "-v", "--connect", system)
    assert "/demo/chatter [carma_msgs/msg/Log]" in out.stdout
    assert "publishers:  /demo/talker" in out.stdout and "subscribers: /demo/listener" in out.stdout


def test_topic_echo_prints_n_messages(system):
    out = run_cli("topic", "echo", "/demo/chatter", "-n", "3", "--connect", system)
    lines = out.stdout.strip().splitlines()
    assert out.returncode == 0 and len(lines) == 3
    assert all(json.loads(line)["msg"].startswith("hello ") for line in lines)


def test_topic_echo_on_a_topic_nobody_publishes_says_so_and_fails(system):
    out = run_cli("topic", "echo", "/demo/nobody", "--timeout", "1", "--connect", system)
    assert out.returncode == 1 and out.stdout == ""
    assert out.stderr.strip().splitlines() == ["error: no message on /demo/nobody within 1 s (nobody publishes it)"]


def test_topic_echo_that_gets_fewer_messages_than_asked_fails(system):
    out = run_cli("topic", "echo", "/demo/chatter", "-n", "100000", "--timeout", "1", "--connect", system)
    assert out.returncode == 1
    (line,) = out.stderr.strip().splitlines()
    assert line.startswith("error: ") and "of 100000 messages on /demo/chatter within 1 s" in line
    assert "(publishers: /demo/talker)" in line


def test_topic_echo_without_timeout_says_it_is_waiting_for_nobody(system):
    # SIGINT at its default in the child even when the tests run in the background (ignored there)
    proc = subprocess.Popen([sys.executable, "-m", "carma", "topic", "echo", "/demo/nobody", "--connect", system],
                            preexec_fn=_sigint_default,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stderr.readline()  # blocks until the note (bounded by the timeout below)
        assert first.startswith("waiting for /demo/nobody: nobody publishes it yet")
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert proc.returncode == 0


def test_topic_hz_measures_the_talker(system):
    out = run_cli("topic", "hz", "/demo/chatter", "--window", "2.0", "--reports", "1", "--connect", system)
    assert out.returncode == 0
    rate = float(out.stdout.split("average rate ")[1].split()[0])
    assert 5 < rate < 40  # the talker publishes at 20 Hz


def test_service_call_reaches_the_talker(system):
    out = run_cli("service", "call", "/demo/talker/get_status", "{}", "--connect", system)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["status"]["name"] == "/demo/talker"


def test_service_call_of_an_unknown_service_is_one_line(system):
    out = run_cli("service", "call", "/demo/nobody", "{}", "--connect", system)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines() == ["error: service /demo/nobody: not found in the running system "
                                               "(give --type to call anyway)"]


@pytest.mark.parametrize("args", [
    ("node", "list"), ("topic", "list"), ("topic", "echo", "/demo/chatter", "-n", "1"),
    ("topic", "hz", "/demo/chatter", "--reports", "1"), ("service", "list"),
    ("service", "call", "/demo/talker/get_status", "{}"),
], ids=lambda a: "-".join(a[:2]))
def test_no_system_is_one_line_without_rust_paths(args):
    endpoint = free_endpoint()  # nothing listens there
    out = run_cli(*args, "--connect", endpoint)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines() == [
        f"error: no CARMA system at {endpoint}; start one with 'carma launch FILE' or "
        "'carma sim run NAME --realtime --transport zenoh', or pass --connect ENDPOINT"]


@pytest.mark.parametrize(("raw", "clean"), [
    ("Unable to connect to any of [Single(tcp/127.0.0.1:7447)]!  at /root/.cargo/git/checkouts/zenoh-9c59/cc83980/"
     "zenoh/src/net/runtime/orchestrator.rs:447.", "Unable to connect to any of Single(tcp/127.0.0.1:7447)"),
    ("Can not create a new TCP listener bound to tcp/127.0.0.1:17999: [127.0.0.1:17999: Address already in use "
     "(os error 98) at /root/.cargo/x/io/zenoh-link-commons/src/tcp.rs:61.] at /root/.cargo/x/unicast.rs:365.",
     "Can not create a new TCP listener bound to tcp/127.0.0.1:17999: 127.0.0.1:17999: Address already in use "
     "(os error 98)"),
    ("plain reason", "plain reason"),
])
def test_zenoh_reason_drops_rust_source_locations(raw, clean):
    assert zenoh_reason(Exception(raw)) == clean
