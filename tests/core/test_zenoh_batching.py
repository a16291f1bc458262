"""The Zenoh transport's publish batching: a burst published in node callbacks goes out as
few samples, arrives whole and in order, and tools still see one message per sample."""

import socket
import time

import pytest

from carma.core import Context
from carma.core.node import Node
from carma.core.transport.zenoh import BATCH_MAGIC, MAX_BATCH_MESSAGES, pack_batch, split_batch
from carma.msgs import carma_msgs


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def test_frames_split_back_into_their_payloads():
    payloads = [b"\x00\x01\x00\x00" + bytes([i]) * i for i in range(5)]
    frame = pack_batch(payloads)
    assert frame.startswith(BATCH_MAGIC) and frame[0] != 0  # a CDR payload starts with a zero byte
    assert [bytes(p) for p in split_batch(frame)] == payloads
    with pytest.raises(ValueError, match="cut after 4 of 5"):
        split_batch(frame[:-1])


class Source(Node):
    def on_configure(self):
        self.pub = self.create_publisher(carma_msgs.SimFault, "/batch/burst")

    def burst(self, n):
        for i in range(n):
            self.pub.publish(carma_msgs.SimFault(vehicle_id=f"v{i}", device="gnss", kind="dropout"))


class Sink(Node):
    def on_configure(self):
        self.got = []
        self.create_subscription(carma_msgs.SimFault, "/batch/burst", lambda m: self.got.append(m.vehicle_id))


@pytest.fixture
def pair():
    endpoint = free_endpoint()
    a = Context.realtime(transport="zenoh", transport_options={"listen": [endpoint], "connect": []}, rosout=False)
    b = Context.realtime(transport="zenoh", transport_options={"listen": [], "connect": [endpoint]}, rosout=False)
    samples, raw_messages = [], []
    b.transport.session.declare_subscriber("batch/burst", lambda s: samples.append(s.payload.to_bytes()))
    b.transport.subscribe_raw("batch/burst", lambda key, payload, enc: raw_messages.append(payload))
    source, sink = a.add_node(Source, "source"), b.add_node(Sink, "sink")
    time.sleep(0.5)  # let the sessions learn each other's interests
    yield a, b, source, sink, samples, raw_messages
    a.shutdown()
    b.shutdown()


def _spin_both(a, b, done, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not done():
        a.spin_for(0.02)
        b.spin_for(0.02)
    return done()


def test_a_burst_in_a_callback_goes_out_in_few_samples_and_arrives_in_order(pair):
    a, b, source, sink, samples, raw_messages = pair
    n = 2 * MAX_BATCH_MESSAGES + 88
    a.executor.call_soon_threadsafe(source.burst, n)
    assert _spin_both(a, b, lambda: len(sink.got) == n)
    assert sink.got == [f"v{i}" for i in range(n)]
    assert len(samples) == 3 and all(s.startswith(BATCH_MAGIC) for s in samples)
    assert len(raw_messages) == n and all(m[0] == 0 for m in raw_messages)  # tools: one CDR each


def test_publishing_outside_the_spinning_executor_puts_at_once(pair):
    a, b, source, sink, samples, _raw = pair
    source.burst(5)  # the main thread, executor not spinning: nothing waits for a flush
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and len(samples) < 5:
        b.spin_for(0.05)
    b.spin_for(0.1)
    assert len(samples) == 5 and not any(s.startswith(BATCH_MAGIC) for s in samples)
    assert sink.got == [f"v{i}" for i in range(5)]


def test_a_single_message_goes_out_as_plain_cdr(pair):
    a, b, source, sink, samples, _raw = pair
    a.executor.call_soon_threadsafe(source.burst, 1)
    assert _spin_both(a, b, lambda: len(sink.got) == 1)
    assert len(samples) == 1 and samples[0][0] == 0
