"""The UI service: the bridge and its websocket server on a context, as one object.

:class:`UiService` is what ``carma sim run NAME --ui`` and ``carma ui`` start.  It has the
shape of a scenario runner's metric collector (``attach(ctx)``, ``finish()``), so a session
starts it right after building its nodes and puts its figures in the report
(``report["metrics"]["ui"]``: clients, operations, refusals, frames sent and dropped); it
stops when the context shuts down.

It also serves the browser pages on the same port (:mod:`carma.ui.web`, ``web_dir``):
the operator page at ``/`` (``/operator``), the observer page at ``/observer``,
``/config.json`` (what the pages need to know: title, clock, pacing, whether a scene
exists) and ``/scene.json`` (the road, signals and RSUs the observer's bird's-eye view
draws, from ``scene``; 404 without one).
"""

from __future__ import annotations

import json
import sys
import threading
from pathlib import Path
from typing import Any, Callable

from carma.ui.auth import Authenticator
from carma.ui.bridge import Bridge
from carma.ui.rosapi import GraphView
from carma.ui.server import DEFAULT_HOST, DEFAULT_PORT, BridgeServer

__all__ = ["UiService", "WEB_DIR"]

#: The operator and observer pages (HTML, CSS, ES modules; no build step).
WEB_DIR = Path(__file__).resolve().parent / "web"


def _announce(text: str) -> None:
    print(text, file=sys.stdout, flush=True)


class UiService:
    """rosbridge on ``host:port`` over the context given to :meth:`attach`.

    ``token``: the operator token (None: a fresh one is generated and announced).
    ``announce``: where the address and token line goes (stdout by default).
    ``web_dir``: the pages served beside the bridge (None: the packaged ones; False: none).
    ``scene``: returns the ``/scene.json`` document (:func:`carma.ui.scene.scene_json`), or
    None when there is no road to draw (the bird's-eye view then shows vehicles only).
    ``config``: more keys for ``/config.json`` (e.g. ``source``: "simulation", "recording"),
    read at each request (a callable) or fixed (a dict)."""

    name = "ui"

    def __init__(self, *, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, token: str | None = None,
                 announce: Callable[[str], None] | None = _announce, graph: GraphView | None = None,
                 service_timeout_s: float = 5.0, web_dir: str | Path | bool | None = None,
                 scene: Callable[[], bytes] | None = None,
                 config: dict[str, Any] | Callable[[], dict[str, Any]] | None = None,
                 **server_options: Any) -> None:
        self.authenticator = Authenticator(token)
        self.web_dir: Path | None = None if web_dir is False else Path(web_dir) if web_dir else WEB_DIR
        self.scene = scene
        self.config = config
        self._scene_bytes: bytes | None = None
        self.host = host
        self.port = port
        self.announce = announce
        self.graph = graph
        self.service_timeout_s = service_timeout_s
        self.server_options = server_options
        self.bridge: Bridge | None = None
        self.server: BridgeServer | None = None
        self._final: dict[str, Any] | None = None
        #: Set once the server listens (for code that starts a session on another thread).
        self.ready = threading.Event()

    @property
    def token(self) -> str:
        return self.authenticator.token

    @property
    def url(self) -> str:
        return self.server.url if self.server is not None else f"ws://{self.host}:{self.port}"

    def attach(self, ctx: Any) -> None:
        """Add the bridge node to ``ctx`` and start listening (raises if the port is taken)."""
        self.bridge = Bridge(ctx, self.authenticator, graph=self.graph, service_timeout_s=self.service_timeout_s)
        routes = {"/config.json": self._config_document, "/scene.json": self._scene_document}
        self.server = BridgeServer(self.bridge, host=self.host, port=self.port, static_dir=self.web_dir,
                                   routes=routes, **self.server_options)
        self._clock = "simulated" if getattr(ctx, "simulated_time", False) else "wall"
        try:
            url = self.server.start()
        except BaseException:
            self.bridge.node.shutdown()
            raise
        self.bridge.node.shutdown_hooks.append(self.stop)
        self.ready.set()
        if self.announce is not None:
            self.announce(f"ui: rosbridge at {url}  operator token: {self.token}")
            if self.web_dir is not None:
                self.announce(f"ui: operator page {self.page_url()}#token={self.token}  "
                              f"observer page {self.page_url('observer')}")

    def page_url(self, page: str = "") -> str:
        """The http address of a page (``""``: the operator page, ``"observer"``)."""
        host = self.server.host if self.server is not None else self.host
        port = self.server.port if self.server is not None else self.port
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        return f"http://{shown}:{port}/{page}"

    # ------------------------------------------------------------------ generated documents
    def _config_document(self) -> tuple[str, bytes]:
        extra = self.config() if callable(self.config) else dict(self.config or {})
        doc = {"title": "CARMA", "clock": getattr(self, "_clock", "wall"), "scene": self.scene is not None, **extra}
        return "application/json", json.dumps(doc).encode("utf-8")

    def _scene_document(self) -> tuple[str, bytes]:
        if self.scene is None:
            return "application/json", b"null"
        if self._scene_bytes is None:  # built once, on the first request (the road does not change)
            self._scene_bytes = self.scene()
        return "application/json", self._scene_bytes

    def stop(self) -> None:
        """Stop the server (idempotent); the figures stay readable."""
        if self.server is not None and self._final is None:
            self._final = self.figures()
            self.server.stop()
            if self.bridge is not None:
                self.bridge.close()

    def figures(self) -> dict[str, Any]:
        if self._final is not None:
            return dict(self._final)
        out: dict[str, Any] = {"url": self.url}
        if self.bridge is not None:
            out.update(self.bridge.stats.as_dict())
        if self.server is not None:
            server = self.server.stats()
            out.update({k: server[k] for k in ("sent", "dropped", "frames_received", "bad_frames")})
        return out

    def finish(self) -> dict[str, Any]:
        """The figures for a run report."""
        return self.figures()
