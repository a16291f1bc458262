"""Two OS processes exchange typed messages and a service call over Zenoh on 127.0.0.1."""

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


# The command-line tools against a running system are tested in tests/cli/test_system_tools.py.


# ---------------------------------------------------------------- the batched receive path
# Two contexts in this process, linked over 127.0.0.1: the test publishes from one and
# spins the other.

@pytest.fixture
def linked():
    endpoint = free_endpoint()
    receiver = Context.realtime(transport="zenoh", rosout=False,
                                transport_options={"listen": [endpoint], "connect": []})
    sender = Context.realtime(transport="zenoh", rosout=False,
                              transport_options={"listen": [], "connect": [endpoint]})
    yield receiver, sender
    sender.shutdown()
    receiver.shutdown()


class Recorder(Node):
    """Records (topic, seq) of carma_msgs/Log on /t/a and /t/b; raises on seq == fail_on."""

    fail_on = None

    def on_configure(self):
        self.seen = []
        self.linked_topics = set()
        self.create_subscription(carma_msgs.Log, "/t/a", lambda m: self.record("a", m))
        self.create_subscription(carma_msgs.Log, "/t/b", lambda m: self.record("b", m))

    def record(self, topic, msg):
        seq = int(msg.msg)
        if seq < 0:  # warm-up
            self.linked_topics.add(topic)
            return
        self.seen.append((topic, seq))
        if seq == self.fail_on:
            raise RuntimeError("callback failed on purpose")


def wait_linked(receiver, recorder, *pubs):
    """Publish warm-up messages until one arrives on every topic: the sessions know each
    other's interests (each key expression's subscription propagates on its own)."""
    topics = {pub.topic.rsplit("/", 1)[-1] for pub in pubs}

    def arrived():
        for pub in pubs:
            pub.publish(carma_msgs.Log(msg="-1"))
        return topics <= recorder.linked_topics
    assert receiver.spin_until_done(arrived, timeout_s=10.0)


def test_a_burst_arrives_complete_and_in_publish_order_per_topic(linked):
    receiver, sender = linked
    recorder = receiver.add_node(Recorder, "recorder")
    source = sender.add_node(Node, "source")
    pubs = {"a": source.create_publisher(carma_msgs.Log, "/t/a"),
            "b": source.create_publisher(carma_msgs.Log, "/t/b")}
    wait_linked(receiver, recorder, pubs["a"], pubs["b"])
    sent = [("a" if i % 3 else "b", i) for i in range(3000)]
    for topic, seq in sent:
        pubs[topic].publish(carma_msgs.Log(msg=str(seq)))
    assert receiver.spin_until_done(lambda: len(recorder.seen) >= len(sent), timeout_s=20.0)
    for topic in ("a", "b"):
        assert [s for s in recorder.seen if s[0] == topic] == [s for s in sent if s[0] == topic]
    assert len(recorder.seen) == len(sent)


def test_a_raising_callback_does_not_stop_later_deliveries(linked):
    receiver, sender = linked
    recorder = receiver.add_node(Recorder, "recorder")
    pub = sender.add_node(Node, "source").create_publisher(carma_msgs.Log, "/t/a")
    wait_linked(receiver, recorder, pub)
    recorder.fail_on = 3
    for seq in range(10):
        pub.publish(carma_msgs.Log(msg=str(seq)))
    assert receiver.spin_until_done(lambda: len(recorder.seen) >= 10, timeout_s=10.0)
    assert [seq for _topic, seq in recorder.seen] == list(range(10))
    assert len(receiver.callback_errors) == 1
    assert receiver.callback_errors[0].endswith("callback raised RuntimeError: callback failed on purpose")


def test_payloads_that_do_not_decode_are_counted_and_never_delivered(linked):
    receiver, sender = linked
    recorder = receiver.add_node(Recorder, "recorder")
    pub = sender.add_node(Node, "source").create_publisher(carma_msgs.Log, "/t/a")
    wait_linked(receiver, recorder, pub)
    sender.transport.session.put(sender.transport.key("/t/a"), b"\x00\x01\x00\x00\xff")
    pub.publish(carma_msgs.Log(msg="7"))
    assert receiver.spin_until_done(lambda: len(recorder.seen) >= 1, timeout_s=10.0)
    assert recorder.seen == [("a", 7)]
    assert receiver.transport.rejected_samples == 1


def test_one_batch_handles_only_the_samples_queued_when_it_started():
    ctx = Context.realtime(transport="zenoh", rosout=False,
                           transport_options={"listen": [free_endpoint()], "connect": []})
    try:
        transport = ctx.transport
        handled = []

        def handle(sample):  # each sample "arrives" with another one behind it
            handled.append(sample)
            transport._pending.append((handle, sample + 10))

        transport._pending.extend([(handle, 1), (handle, 2)])
        transport._drain_posted = True
        transport._drain()
        assert handled == [1, 2]
        assert [item[1] for item in transport._pending] == [11, 12]
        assert transport._drain_posted and list(ctx.executor._inbox) == [(transport._drain, ())]
    finally:
        ctx.shutdown()
