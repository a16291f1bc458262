"""The lockstep transport: inside a partition at once, across partitions at the barrier,
in (publishing partition, publish order), decoded from CDR."""

import pytest

from carma.core import Context, Node
from carma.msgs import carma_msgs
from carma.sim.distributed.transport import LockstepTransport, decode_batch, encode_batch


class Talker(Node):
    def on_configure(self):
        self.pub = self.create_publisher(carma_msgs.SimFault, "out")


class Listener(Node):
    def on_configure(self):
        self.heard = []
        self.create_subscription(carma_msgs.SimFault, self.params_topic, self._on)

    def _on(self, msg):
        self.heard.append((msg.vehicle_id, self.context.now()))


def _listener(ctx, name, ns, topic):
    class L(Listener):
        params_topic = topic
    return ctx.add_node(L, name, ns)


@pytest.fixture
def ctx():
    transport = LockstepTransport(["veh1", "veh2"])
    context = Context.simulated(seed=1, transport=transport)
    yield context
    context.shutdown()


def _fault(text):
    return carma_msgs.SimFault(vehicle_id=text, device="gnss", kind="dropout", duration_s=1.0)


def test_partitions_come_from_the_vehicle_namespace(ctx):
    part = ctx.transport.partition_of
    assert part("/veh1/guidance/node") == 1
    assert part("/veh2/ui/operator") == 2
    assert part("/sim/world") == 0
    assert part("/rsu1/app") == 0  # not a CARMA vehicle: the world's partition


def test_same_partition_at_once_other_partitions_at_the_barrier(ctx):
    talker = ctx.add_node(Talker, "talker", "/veh1")
    same = _listener(ctx, "same", "/veh1", "/veh1/out")
    other = _listener(ctx, "other", "/veh2", "/veh1/out")
    world = _listener(ctx, "world", "/sim", "/veh1/out")
    ctx.transport.add_subscriptions(ctx.transport.local_subscriptions())  # the start barrier
    talker.pub.publish(_fault("a"))
    ctx.spin_until(0.05)
    assert same.heard == [("a", 0.0)]
    assert other.heard == [] and world.heard == []  # held in the outbox
    ctx.transport.barrier()
    ctx.spin_until(0.05)
    assert other.heard == [("a", 0.05)] and world.heard == [("a", 0.05)]
    assert same.heard == [("a", 0.0)]  # never twice


def test_the_merged_order_is_partition_then_publish_order(ctx):
    p2 = ctx.add_node(Talker, "talker", "/veh2")
    p1 = ctx.add_node(Talker, "talker", "/veh1")
    order = []

    class Sink(Node):
        def on_configure(self):
            for v in ("veh1", "veh2"):
                self.create_subscription(carma_msgs.SimFault, f"/{v}/out", lambda m: order.append(m.vehicle_id))

    ctx.add_node(Sink, "sink", "/sim")
    ctx.transport.add_subscriptions(ctx.transport.local_subscriptions())
    p2.pub.publish(_fault("2a"))
    p1.pub.publish(_fault("1a"))
    p2.pub.publish(_fault("2b"))
    p1.pub.publish(_fault("1b"))
    ctx.transport.barrier()
    ctx.spin_until(0.0)
    assert order == ["1a", "1b", "2a", "2b"]


def test_a_cross_partition_message_is_a_decoded_copy(ctx):
    talker = ctx.add_node(Talker, "talker", "/veh1")
    got = []

    class Sink(Node):
        def on_configure(self):
            self.create_subscription(carma_msgs.SimFault, "/veh1/out", got.append)

    ctx.add_node(Sink, "sink", "/sim")
    ctx.transport.add_subscriptions(ctx.transport.local_subscriptions())
    sent = _fault("x")
    talker.pub.publish(sent)
    sent.vehicle_id = "changed after publishing"
    ctx.transport.barrier()
    ctx.spin_until(0.0)
    assert [m.vehicle_id for m in got] == ["x"] and got[0] is not sent


def test_a_new_subscription_of_another_partition_counts_from_the_next_barrier(ctx):
    talker = ctx.add_node(Talker, "talker", "/veh1")
    ctx.transport.add_subscriptions(ctx.transport.local_subscriptions())
    late = _listener(ctx, "late", "/veh2", "/veh1/out")
    talker.pub.publish(_fault("before"))  # no other partition subscribed at the last barrier
    ctx.transport.barrier()
    talker.pub.publish(_fault("after"))
    ctx.transport.barrier()
    ctx.spin_until(0.0)
    assert [h[0] for h in late.heard] == ["after"]


def test_batches_frame_and_unframe():
    batch = [(0, 0, "/sim/events", b"\x00\x01\x00\x00abc"), (3, 7, "/veh2/sim/radio/tx", b""),
             (1, 2**31, "/vehé/x", bytes(range(256)))]
    data = encode_batch(batch)
    assert decode_batch(data) == batch
    assert decode_batch(encode_batch([])) == []
    with pytest.raises(ValueError, match="trailing bytes"):
        decode_batch(data + b"x")
