"""Malformed frames and slow clients: 1,000 bad frames and a client that never reads do not
stop a well-behaved client from receiving updates at the expected rate, nor the platform's
timers from running on time."""

from __future__ import annotations

import contextlib
import json
import socket
import threading
import time

import pytest

roslibpy = pytest.importorskip("roslibpy", reason="roslibpy is in the test extra (pip install -e '.[test]')")
from websockets.exceptions import ConnectionClosed  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

from carma.core import Context, Node  # noqa: E402
from carma.msgs import std_msgs  # noqa: E402
from carma.ui.service import UiService  # noqa: E402

from .test_bridge import TOKEN, Vehicle  # noqa: E402

MAX_FRAME_BYTES = 64_000


class Blaster(Node):
    """20 kB strings at 50 Hz (1 MB/s): what a client that never reads falls behind on."""

    def on_configure(self) -> None:
        self.pub = self.create_publisher(std_msgs.String, "/test/blast")
        self.create_timer(0.02, lambda: self.pub.publish(std_msgs.String(data="x" * 20_000)))


@pytest.fixture
def live():
    ctx = Context.realtime(seed=1)
    vehicle = ctx.add_node(Vehicle, "guidance", "/veh1/guidance")
    ctx.add_node(Blaster, "blaster", "/test")
    ui = UiService(port=0, token=TOKEN, announce=None, max_queue=50, max_frame_bytes=MAX_FRAME_BYTES)
    ui.attach(ctx)
    spinner = threading.Thread(target=ctx.spin_for, args=(60.0,), daemon=True)
    spinner.start()
    yield ctx, vehicle, ui
    ctx.stop()
    spinner.join(10.0)
    ctx.shutdown()


def never_reading_client(url: str):
    """A websocket client whose socket is read by nobody once its one-frame queue is full."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    host, port = url.removeprefix("ws://").split(":")
    sock.connect((host, int(port)))
    return connect(url, sock=sock, max_queue=1, open_timeout=5, close_timeout=0.5)


def test_bad_frames_and_a_stalled_client_do_not_disturb_others(live):
    ctx, vehicle, ui = live
    url = ui.url
    good = roslibpy.Ros("127.0.0.1", ui.server.port, transport="asyncio")
    good.run(timeout=10)
    with contextlib.ExitStack() as clients:
        clients.callback(good.close)
        got: list[float] = []
        roslibpy.Topic(good, "/veh1/guidance/state", "carma_msgs/GuidanceState").subscribe(
            lambda m: got.append(time.monotonic()))

        stalled = clients.enter_context(never_reading_client(url))
        stalled.send(json.dumps({"op": "subscribe", "topic": "/test/blast"}))

        bad = clients.enter_context(connect(url, open_timeout=5, close_timeout=0.5))
        bad.send("{not json")  # answered with a status error naming the problem
        first = json.loads(bad.recv(timeout=5))
        assert first["op"] == "status" and first["level"] == "error" and "not JSON" in first["msg"]
        junk = ["{not json", "[1, 2, 3]", '{"op": "explode"}', '{"op": "subscribe", "topic": 7}',
                '{"op": "publish", "topic": "/veh1/ui/speed_limit", "msg": {"active": true}}',
                '{"op": "call_service", "service": "/veh1/guidance/engage", "args": {"engage": true}}',
                '{"op": "x", "pad": "' + "y" * MAX_FRAME_BYTES + '"}']
        t_flood = time.monotonic()

        def flood() -> None:
            for k in range(1000):
                if k % 100 == 99:
                    bad.send(b"\x00binary")
                else:
                    bad.send(junk[k % len(junk)])

        flooder = threading.Thread(target=flood)
        flooder.start()
        time.sleep(4.0)
        flooder.join(10.0)
        window = [t for t in got if t >= t_flood + 0.5]
        span_s = time.monotonic() - (t_flood + 0.5)
        rate_hz = len(window) / span_s
        assert rate_hz > 8.0, f"the well-behaved client got {rate_hz:.1f} Hz of a 10 Hz topic"
        assert vehicle.engaged is False  # the refused call never reached the service

        # a frame over four times the limit closes that connection only
        huge = clients.enter_context(connect(url, open_timeout=5, close_timeout=0.5))
        huge.send('{"op": "x", "pad": "' + "z" * (5 * MAX_FRAME_BYTES) + '"}')
        with pytest.raises(ConnectionClosed) as closed:
            for _ in range(10):
                huge.recv(timeout=5)
        assert closed.value.rcvd is not None and closed.value.rcvd.code == 1009
        count = len(got)
        time.sleep(1.0)
        assert len(got) - count >= 8

        figures = ui.figures()
        # every bad frame was answered: the undecodable ones by the server, the rest by the bridge
        assert figures["frames_received"] >= 1001
        assert figures["bad_frames"] + figures["errors"] >= 1001
        assert figures["dropped"] > 0, figures  # the stalled client's frames were dropped, counted
        stalled_stats = [c for c in ui.server.stats()["clients"] if c["dropped"] > 0]
        assert len(stalled_stats) >= 1 and stalled_stats[0]["pending"] <= 50
        # the executor kept its timers on time throughout
        assert ctx.executor.worst_timer_lag_s < 0.5, ctx.executor.stall_report()
        print(f"flood: good client {rate_hz:.1f} Hz; frames received {figures['frames_received']}, "
              f"bad {figures['bad_frames']}, bridge errors {figures['errors']}, dropped {figures['dropped']}; "
              f"worst timer lag {ctx.executor.worst_timer_lag_s * 1000:.1f} ms")

