"""The transports' taps (additive: subscribers see the same) and ``carma bag play`` over Zenoh."""

from __future__ import annotations

import socket
import threading
import time

from carma.bag import BagReader, Recorder
from carma.cli import main
from carma.core import Context
from carma.core.node import Node
from carma.msgs import carma_msgs


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def test_inproc_tap_sees_every_publish_and_changes_no_delivery():
    ctx = Context.simulated(seed=1, rosout=False)
    seen, delivered = [], []
    tap = lambda topic, msg: seen.append((topic, msg.state_name, ctx.now()))
    ctx.transport.add_tap(tap)
    node = ctx.add_node(Node, "n", "/veh1")
    node.create_subscription(carma_msgs.GuidanceState, "a", lambda m: delivered.append(m.state_name))
    pub = node.create_publisher(carma_msgs.GuidanceState, "a")
    ctx.executor.call_at(0.5, lambda: pub.publish(carma_msgs.GuidanceState(state_name="X")))
    ctx.spin_for(1.0)
    assert seen == [("/veh1/a", "X", 0.5)] and delivered == ["X"]
    ctx.transport.remove_tap(tap)
    pub.publish(carma_msgs.GuidanceState(state_name="Y"))
    ctx.spin_for(0.1)
    assert len(seen) == 1 and delivered == ["X", "Y"]
    assert ctx.transport.clock is ctx.clock
    ctx.shutdown()


def test_zenoh_tap_records_this_process_publications(tmp_path):
    from carma.core.transport.zenoh import ZenohTransport

    transport = ZenohTransport(listen=[_free_endpoint()], connect=[])
    ctx = Context.simulated(seed=1, transport=transport, rosout=False)
    rec = Recorder(tmp_path / "z.mcap", flush_thread=False)
    rec.attach(ctx.transport)
    node = ctx.add_node(Node, "n", "/veh1")
    pub = node.create_publisher(carma_msgs.GuidanceState, "guidance/state")
    node.create_timer(0.1, lambda: pub.publish(carma_msgs.GuidanceState(state_name="Z")))
    ctx.spin_for(1.0)
    ctx.shutdown()
    rec.close()
    assert [round(m.log_time_s, 3) for m in BagReader(tmp_path / "z.mcap").messages()] == \
        [round(0.1 * k, 3) for k in range(1, 11)]


def test_bag_play_publishes_over_zenoh(tmp_path, capsys):
    from carma.core.transport.zenoh import ZenohTransport

    path = tmp_path / "p.mcap"
    with Recorder(path, flush_thread=False) as rec:
        for k in range(40):
            rec.write("/veh1/guidance/state", carma_msgs.GuidanceState(state_name=f"S{k}", planning_failures=k),
                      0.05 * k)
    hub = _free_endpoint()
    listener = ZenohTransport(listen=[hub], connect=[])  # holds the hub: the player joins it
    got = []
    lock = threading.Lock()

    def on_sample(key, payload, encoding):
        with lock:
            got.append((key, encoding))

    listener.subscribe_raw("veh1/**", on_sample)
    try:
        t0 = time.monotonic()
        assert main(["bag", "play", str(path), "--rate", "2", "--hub", hub]) == 0
        elapsed = time.monotonic() - t0
        time.sleep(0.3)
    finally:
        listener.close()
    out = capsys.readouterr().out
    assert "published 40 messages on 1 topics" in out
    assert elapsed >= 0.95  # 1.95 s of recording at rate 2
    with lock:
        assert len(got) >= 30  # the first samples may go before the routes are known
        assert got[-1] == ("veh1/guidance/state", "application/cdr;carma_msgs/msg/GuidanceState")


def test_playback_skips_types_it_does_not_know(tmp_path):
    from carma.bag.player import BagPlayer

    path = tmp_path / "foreign.mcap"
    with Recorder(path, flush_thread=False) as rec:
        rec.write("/ok", carma_msgs.GuidanceState(), 0.0)
        rec.write_raw("/bad", "carma_msgs/msg/GuidanceState", b"\x00\x01\x00\x00\x07", 1)  # truncated CDR
    ctx = Context.simulated(seed=1, rosout=False)
    player = ctx.add_node(BagPlayer, "bag_player", "/", None, reader=BagReader(path))
    ctx.spin_until(player.schedule() + 0.1)
    assert player.result.published == 1 and player.result.skipped_undecodable == 1
    ctx.shutdown()
