"""The HTTP side of the port: plain requests are not websocket upgrades; static files (for
the web UI) are served beside the bridge when a directory is configured, never outside it."""

from __future__ import annotations

import urllib.error
import urllib.request

import pytest

pytest.importorskip("websockets", reason="websockets is a dependency of carma.ui")

from carma.core import Context  # noqa: E402
from carma.core.errors import ConfigError  # noqa: E402
from carma.ui.auth import Authenticator  # noqa: E402
from carma.ui.bridge import Bridge  # noqa: E402
from carma.ui.server import BridgeServer  # noqa: E402


def get(url: str) -> tuple[int, bytes, str]:
    try:
        with urllib.request.urlopen(url, timeout=5) as response:
            return response.status, response.read(), response.headers.get("Content-Type", "")
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read(), exc.headers.get("Content-Type", "")


@pytest.fixture
def ctx():
    ctx = Context.realtime(seed=1)
    yield ctx
    ctx.shutdown()


def test_plain_http_gets_404_without_a_static_dir(ctx):
    server = BridgeServer(Bridge(ctx, Authenticator("t" * 16)), port=0)
    server.start()
    try:
        status, body, _ = get(f"http://127.0.0.1:{server.port}/")
        assert status == 404 and b"rosbridge" in body
    finally:
        server.stop()


def test_static_files_beside_the_bridge(ctx, tmp_path):
    web = tmp_path / "web"
    web.mkdir()
    (web / "index.html").write_text("<h1>operator</h1>")
    (web / "app.js").write_text("console.log(1)")
    (tmp_path / "secret.txt").write_text("no")
    server = BridgeServer(Bridge(ctx, Authenticator("t" * 16)), port=0, static_dir=web)
    server.start()
    base = f"http://127.0.0.1:{server.port}"
    try:
        assert get(base + "/") == (200, b"<h1>operator</h1>", "text/html")
        status, body, ctype = get(base + "/app.js?v=2")
        assert status == 200 and body == b"console.log(1)" and "javascript" in ctype
        assert get(base + "/../secret.txt")[0] == 404
        assert get(base + "/%2e%2e/secret.txt")[0] == 404
        assert get(base + "/missing.css")[0] == 404
    finally:
        server.stop()


def test_bad_server_options_are_one_line(ctx, tmp_path):
    bridge = Bridge(ctx, Authenticator("t" * 16))
    with pytest.raises(ConfigError, match="ui port: must be an integer in 0..65535"):
        BridgeServer(bridge, port=70000)
    with pytest.raises(ConfigError, match="ui max_queue: must be a positive integer"):
        BridgeServer(bridge, max_queue=0)
    with pytest.raises(ConfigError, match="not a directory"):
        BridgeServer(bridge, static_dir=tmp_path / "nope")


def test_a_connection_queue_drops_the_oldest_frames_and_counts_them():
    import asyncio

    from carma.ui.server import Connection

    loop = asyncio.new_event_loop()
    try:
        conn = Connection(1, "test", loop, max_queue=3, max_queue_chars=1000)
        for k in range(5):
            conn.send(f"frame{k}")
        assert conn.dropped == 2 and conn.pending() == 3
        assert [conn._pop() for _ in range(4)] == ["frame2", "frame3", "frame4", None]
        small = Connection(2, "test", loop, max_queue=100, max_queue_chars=10)
        for text in ("aaaa", "bbbb", "cccc"):
            small.send(text)
        assert small.dropped == 1 and [small._pop(), small._pop()] == ["bbbb", "cccc"]
        small.send("x" * 50)  # one frame larger than the bound still goes (alone)
        assert small.pending() == 1
        small.close()
        small.send("after")
        assert small.pending() == 0
    finally:
        loop.close()
