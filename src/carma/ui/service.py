"""The UI service: the bridge and its websocket server on a context, as one object.

:class:`UiService` is what ``carma sim run NAME --ui`` and ``carma ui`` start.  It has the
shape of a scenario runner's metric collector (``attach(ctx)``, ``finish()``), so a session
starts it right after building its nodes and puts its figures in the report
(``report["metrics"]["ui"]``: clients, operations, refusals, frames sent and dropped); it
stops when the context shuts down.
"""

from __future__ import annotations

import sys
import threading
from typing import Any, Callable

from carma.ui.auth import Authenticator
from carma.ui.bridge import Bridge
from carma.ui.rosapi import GraphView
from carma.ui.server import DEFAULT_HOST, DEFAULT_PORT, BridgeServer

__all__ = ["UiService"]


def _announce(text: str) -> None:
    print(text, file=sys.stdout, flush=True)


class UiService:
    """rosbridge on ``host:port`` over the context given to :meth:`attach`.

    ``token``: the operator token (None: a fresh one is generated and announced).
    ``announce``: where the address and token line goes (stdout by default)."""

    name = "ui"

    def __init__(self, *, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, token: str | None = None,
                 announce: Callable[[str], None] | None = _announce, graph: GraphView | None = None,
                 service_timeout_s: float = 5.0, **server_options: Any) -> None:
        self.authenticator = Authenticator(token)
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
        self.server = BridgeServer(self.bridge, host=self.host, port=self.port, **self.server_options)
        try:
            url = self.server.start()
        except BaseException:
            self.bridge.node.shutdown()
            raise
        self.bridge.node.shutdown_hooks.append(self.stop)
        self.ready.set()
        if self.announce is not None:
            self.announce(f"ui: rosbridge at {url}  operator token: {self.token}")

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
