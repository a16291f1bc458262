"""The websocket server: rosbridge v2 over a running context, beside its executor.

:class:`BridgeServer` runs an asyncio loop (``websockets``) on its own thread.  The loop
only moves frames: it decodes each text frame (:func:`carma.ui.protocol.decode_frame`,
size-limited) and hands the object to the :class:`~carma.ui.bridge.Bridge` on the
executor thread with ``executor.call_soon_threadsafe``; the executor thread, which owns the
nodes, carries the operation out and queues the answers on the connection.  So:

- a malformed, binary or oversized frame is answered with a status error on the loop and
  never reaches the platform (a frame over ``max_frame_bytes`` is refused, one over four
  times that closes the connection, code 1009);
- each connection has a bounded outgoing queue (``max_queue`` frames and
  ``max_queue_chars`` characters): when a client reads too slowly the oldest frames are
  dropped and counted (:attr:`Connection.dropped`; the
  client is told once with a status warning when it catches up), and neither the executor
  nor any other client ever waits for it;
- each connection may have at most ``max_in_flight`` operations waiting for the executor;
  more are refused with a status error, so a flood of valid operations cannot fill the
  executor's queue either.

The server binds to loopback (``127.0.0.1``) unless told otherwise.  HTTP requests that are
not websocket upgrades are answered from ``routes`` (generated documents such as the web
UI's ``/config.json`` and ``/scene.json``) and then from ``static_dir`` (the operator and
observer pages, :mod:`carma.ui.web`), so one address serves the UI and its bridge; a path
without an extension is also tried as ``PATH.html`` (``/observer``).  Without either, 404.
"""

from __future__ import annotations

import asyncio
import errno
import logging
import mimetypes
import threading
from collections import deque
from http import HTTPStatus
from pathlib import Path
from typing import Any, Callable
from urllib.parse import unquote

from carma.core.errors import ConfigError, EndpointInUse
from carma.ui import protocol as P
from carma.ui.bridge import Bridge

__all__ = ["BridgeServer", "Connection", "DEFAULT_HOST", "DEFAULT_PORT", "Route"]

#: A generated HTTP document: called for each request, returns (content type, body).
Route = Callable[[], tuple[str, bytes]]

_log = logging.getLogger("carma.ui.server")

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 9090


class Connection:
    """One websocket client: the bounded queue of frames the executor (or the loop) has for
    it and the counters of what was dropped.  :meth:`send` is thread-safe and never blocks."""

    def __init__(self, number: int, peer: str, loop: asyncio.AbstractEventLoop, max_queue: int,
                 max_queue_chars: int = 16_000_000) -> None:
        self.number = number
        self.peer = peer
        self.status_level = "error"
        self._loop = loop
        self._queue: deque[str] = deque()
        self._max_queue = max_queue
        self._max_chars = max_queue_chars
        self._chars = 0
        self._lock = threading.Lock()
        self._wake_pending = False
        self._ready = asyncio.Event()
        self.closed = False
        #: Frames dropped because the client read too slowly (oldest first).
        self.dropped = 0
        self._dropped_told = 0
        self.sent = 0
        self.frames_received = 0
        self.bad_frames = 0
        #: Operations handed to the executor (loop thread) and carried out (executor thread).
        self.submitted = 0
        self.processed = 0

    def send(self, text: str) -> None:
        with self._lock:
            if self.closed:
                return
            queue = self._queue
            queue.append(text)
            self._chars += len(text)
            while len(queue) > self._max_queue or (self._chars > self._max_chars and len(queue) > 1):
                self._chars -= len(queue.popleft())
                self.dropped += 1
            if self._wake_pending:
                return
            self._wake_pending = True
        try:
            self._loop.call_soon_threadsafe(self._wake)
        except RuntimeError:  # the loop is closed: the server is stopping
            pass

    def _wake(self) -> None:
        with self._lock:
            self._wake_pending = False
        self._ready.set()

    def _pop(self) -> str | None:
        with self._lock:
            if self._queue:
                text = self._queue.popleft()
                self._chars -= len(text)
                return text
            self._ready.clear()
            return None

    def pending(self) -> int:
        return len(self._queue)

    def close(self) -> None:
        with self._lock:
            self.closed = True
            self._queue.clear()
            self._chars = 0
        self._ready.set()

    def status(self, level: str, text: str, op_id: Any = None) -> None:
        """A status message from the loop side, if the client's level shows it."""
        wanted = self.status_level
        if wanted != "none" and P.STATUS_LEVELS.index(level) <= P.STATUS_LEVELS.index(wanted):
            self.send(P.status_frame(level, text, op_id))

    def stats(self) -> dict[str, Any]:
        return {"peer": self.peer, "sent": self.sent, "dropped": self.dropped, "pending": self.pending(),
                "frames_received": self.frames_received, "bad_frames": self.bad_frames}


class BridgeServer:
    """rosbridge websocket server for one :class:`Bridge`; :meth:`start` and :meth:`stop`
    from any thread (the bridge's executor must be spinning for operations to be carried out)."""

    def __init__(self, bridge: Bridge, *, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 max_frame_bytes: int = 1_000_000, max_queue: int = 1000, max_queue_chars: int = 16_000_000,
                 max_in_flight: int = 256,
                 static_dir: str | Path | None = None, ping_interval_s: float | None = 20.0,
                 routes: dict[str, Route] | None = None) -> None:
        if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
            raise ConfigError(f"ui port: must be an integer in 0..65535 (0 = any free port), got {port!r}")
        for name, value in (("max_frame_bytes", max_frame_bytes), ("max_queue", max_queue),
                            ("max_queue_chars", max_queue_chars), ("max_in_flight", max_in_flight)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"ui {name}: must be a positive integer, got {value!r}")
        if static_dir is not None and not Path(static_dir).is_dir():
            raise ConfigError(f"ui static_dir {static_dir}: not a directory")
        self.bridge = bridge
        self.host = host
        self.port = port
        self.max_frame_bytes = max_frame_bytes
        self.max_queue = max_queue
        self.max_queue_chars = max_queue_chars
        self.max_in_flight = max_in_flight
        self.static_dir = Path(static_dir).resolve() if static_dir is not None else None
        for path in routes or {}:
            if not path.startswith("/"):
                raise ConfigError(f"ui route {path!r}: must start with '/'")
        #: Generated documents by path (on the loop thread: keep them quick).
        self.routes: dict[str, Route] = dict(routes or {})
        self.ping_interval_s = ping_interval_s
        self._executor = bridge.ctx.executor
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: Any = None
        self._stopped: asyncio.Event | None = None
        self._started = threading.Event()
        self._start_error: BaseException | None = None
        self._connections: dict[int, Connection] = {}
        self._count = 0
        #: Totals over closed connections (the open ones add theirs in :meth:`stats`).
        self._closed_totals = {"sent": 0, "dropped": 0, "frames_received": 0, "bad_frames": 0}

    # ------------------------------------------------------------------ lifecycle
    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def start(self, timeout_s: float = 10.0) -> str:
        """Start listening; returns the URL.  Raises :class:`EndpointInUse` when the port is taken."""
        if self._thread is not None:
            return self.url
        self._thread = threading.Thread(target=self._run, name="carma-ui-server", daemon=True)
        self._thread.start()
        if not self._started.wait(timeout_s):
            raise ConfigError(f"ui server: not listening on {self.host}:{self.port} after {timeout_s:g} s")
        if self._start_error is not None:
            self._thread.join(1.0)
            self._thread = None
            error = self._start_error
            if isinstance(error, OSError):
                reason = (error.strerror or str(error)).lower()
                if error.errno == errno.EADDRINUSE:
                    raise EndpointInUse(f"ui server: cannot listen on {self.host}:{self.port}: {reason} "
                                        f"(pass another port)") from None
                raise ConfigError(f"ui server: cannot listen on {self.host}:{self.port}: {reason}") from None
            raise ConfigError(f"ui server: {type(error).__name__}: {error}") from None
        return self.url

    def stop(self, timeout_s: float = 5.0) -> None:
        """Close every connection and stop listening (idempotent)."""
        loop, thread = self._loop, self._thread
        if loop is None or thread is None:
            return
        try:
            loop.call_soon_threadsafe(self._stopped.set)
        except RuntimeError:
            pass
        thread.join(timeout_s)
        self._thread = None

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._main())
        except BaseException as exc:  # noqa: BLE001 - reported to start()
            if not self._started.is_set():
                self._start_error = exc
                self._started.set()
            else:
                _log.error("ui server stopped: %s: %s", type(exc).__name__, exc)
        finally:
            loop.close()

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self._stopped = asyncio.Event()
        async with serve(self._handler, self.host, self.port, max_size=4 * self.max_frame_bytes,
                         max_queue=64, process_request=self._process_request, compression=None,
                         ping_interval=self.ping_interval_s, close_timeout=2.0, logger=_log) as server:
            self._server = server
            sockets = list(server.sockets)
            if sockets:
                self.port = sockets[0].getsockname()[1]
            self._started.set()
            await self._stopped.wait()
            for conn in list(self._connections.values()):
                conn.close()
            server.close()
            await server.wait_closed()

    # ------------------------------------------------------------------ HTTP beside the websocket
    def _process_request(self, connection: Any, request: Any) -> Any:
        upgrade = request.headers.get("Upgrade", "")
        if upgrade.lower() == "websocket":
            return None
        path = request.path.split("?", 1)[0]
        route = self.routes.get(path)
        if route is not None:
            try:
                ctype, body = route()
            except Exception as exc:  # noqa: BLE001 - a failing document is a 500, not a dead server
                _log.error("ui route %s failed: %s: %s", path, type(exc).__name__, exc)
                return connection.respond(HTTPStatus.INTERNAL_SERVER_ERROR,
                                          f"{path}: {type(exc).__name__}: {exc}\n")
            return self._body(connection, body, ctype)
        if self.static_dir is None:
            return connection.respond(HTTPStatus.NOT_FOUND, "this port serves the rosbridge websocket protocol\n")
        return self._static(connection, path)

    def _static(self, connection: Any, path: str) -> Any:
        relative = unquote(path).lstrip("/") or "index.html"
        target = (self.static_dir / relative).resolve()
        if not target.suffix and not target.is_file():
            target = target.with_name(target.name + ".html")  # /observer -> observer.html
        if self.static_dir not in target.parents or not target.is_file():  # never outside static_dir
            return connection.respond(HTTPStatus.NOT_FOUND, f"not found: /{relative}\n")
        ctype = mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        if target.suffix == ".js":
            ctype = "text/javascript"  # ES modules need a JavaScript type whatever the host's mime table says
        return self._body(connection, target.read_bytes(), ctype)

    @staticmethod
    def _body(connection: Any, body: bytes, ctype: str) -> Any:
        response = connection.respond(HTTPStatus.OK, "")
        response.body = body
        del response.headers["Content-Type"]
        del response.headers["Content-Length"]
        response.headers["Content-Type"] = ctype
        response.headers["Content-Length"] = str(len(body))
        response.headers["Cache-Control"] = "no-cache"
        return response

    # ------------------------------------------------------------------ one connection
    async def _handler(self, ws: Any) -> None:
        self._count += 1
        remote = ws.remote_address
        peer = f"{remote[0]}:{remote[1]}" if isinstance(remote, tuple) and len(remote) >= 2 else str(remote)
        conn = Connection(self._count, peer, asyncio.get_running_loop(), self.max_queue, self.max_queue_chars)
        self._connections[conn.number] = conn
        bridge, executor = self.bridge, self._executor
        executor.call_soon_threadsafe(bridge.connect, conn)
        sender = asyncio.create_task(self._send_loop(ws, conn))
        try:
            async for frame in ws:
                conn.frames_received += 1
                try:
                    obj = P.decode_frame(frame, self.max_frame_bytes)
                except P.ProtocolError as exc:
                    conn.bad_frames += 1
                    conn.status("error", str(exc))
                    continue
                if conn.submitted - conn.processed >= self.max_in_flight:
                    conn.bad_frames += 1
                    conn.status("error", f"{obj.get('op', 'frame')}: refused, {self.max_in_flight} operations of "
                                         f"this client are still waiting to be carried out", obj.get("id"))
                    continue
                conn.submitted += 1
                executor.call_soon_threadsafe(self._carry_out, conn, obj)
        except Exception as exc:  # noqa: BLE001 - a connection error ends this connection only
            _log.info("ui client %s: connection ended: %s: %s", peer, type(exc).__name__, exc)
        finally:
            conn.close()
            sender.cancel()
            self._connections.pop(conn.number, None)
            for key in self._closed_totals:
                self._closed_totals[key] += getattr(conn, key)
            executor.call_soon_threadsafe(bridge.disconnect, conn)

    def _carry_out(self, conn: Connection, obj: dict) -> None:  # on the executor thread
        conn.processed += 1
        self.bridge.handle(conn, obj)

    async def _send_loop(self, ws: Any, conn: Connection) -> None:
        try:
            while not conn.closed:
                frame = conn._pop()
                if frame is None:
                    if conn.dropped > conn._dropped_told:
                        told, conn._dropped_told = conn.dropped - conn._dropped_told, conn.dropped
                        if conn.status_level in ("warning", "info"):
                            conn.send(P.status_frame("warning", f"dropped {told} messages: the client read "
                                                                f"too slowly (queue of {self.max_queue})"))
                            continue
                    await conn._ready.wait()
                    continue
                await ws.send(frame)
                conn.sent += 1
        except asyncio.CancelledError:
            raise
        except Exception as exc:  # noqa: BLE001 - the client went away
            _log.info("ui client %s: send failed: %s: %s", conn.peer, type(exc).__name__, exc)

    # ------------------------------------------------------------------ figures
    def stats(self) -> dict[str, Any]:
        totals = dict(self._closed_totals)
        open_connections = list(self._connections.values())
        for conn in open_connections:
            for key in totals:
                totals[key] += getattr(conn, key)
        return {"url": self.url, "connections_open": len(open_connections), **totals,
                "clients": [c.stats() for c in open_connections]}
