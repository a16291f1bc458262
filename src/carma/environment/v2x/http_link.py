"""HTTP/1.1 over the cellular link: the vehicle side of speed harmonization's server protocol.

CARMA v2 reached its speed harmonization server over cellular with HTTP/JSON (REFERENCE.md,
"Speed harmonization in CARMA v2").  This module is that link for the vehicle, with one
client interface (:class:`HttpClient`) and two transports:

* :class:`CellularHttpClient`: in a simulation the request is a real HTTP/1.1 message
  (request line, headers, body, ``Content-Length``) carried as the payload of a
  ``carma_msgs/V2xFrame`` on ``channel "cellular"`` to one named peer (the server's radio
  node id), through the vehicle's cellular driver (``drivers/comms/outbound``); the answer
  is an HTTP/1.1 response frame back from that peer on ``drivers/comms/inbound``.  The
  world's cellular model (``carma.sim.radio``: connection set-up, latency, jitter, loss)
  decides when, and whether, it arrives.  Frames carry :data:`PSID_HTTP` so that the
  Message node leaves them alone, and a ``X-Carma-Request-Id`` header that the server echoes,
  which pairs every response with its request (cellular delivery is in order, but a lost
  request or response must not shift the pairing).
* :class:`HttpxClient`: in a real-time run the same requests go to a real server
  (``carma infra speed-harmonization``) with httpx on a worker thread; the response is
  handed back on the executor thread.

Why here (the Message package) and not in a driver: the seed's drivers move bytes and
never look inside a payload; encoding and decoding what goes over a radio is the Message
package's job (``environment.v2x``), as it is for J2735.  Guidance builds a client per
plug-in that asks for one (``PluginServices.http_client``), so plug-ins keep importing only
the plug-in API.

The codec (:func:`encode_request`, :func:`decode_request`, :func:`encode_response`,
:func:`decode_response`) is also what the server's simulated infrastructure app uses, so
both ends speak the same bytes.  A request or response that cannot be parsed raises
:class:`HttpCodecError` with what is wrong.
"""

from __future__ import annotations

import json
import queue
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from http import HTTPStatus
from typing import Any, Protocol

import numpy as np

from carma.environment.v2x.errors import V2xError

__all__ = [
    "PSID_HTTP",
    "REQUEST_ID_HEADER",
    "HttpCodecError",
    "HttpRequest",
    "HttpResponse",
    "HttpResult",
    "HttpClient",
    "encode_request",
    "decode_request",
    "encode_response",
    "decode_response",
    "CellularHttpClient",
    "HttpxClient",
    "make_http_client",
]

#: The PSID of HTTP frames on the cellular link (a private value; never sent over DSRC).
PSID_HTTP = 0xBFF0
#: The header that pairs a response with its request; the server echoes it.
REQUEST_ID_HEADER = "X-Carma-Request-Id"
#: Largest message either side accepts [bytes] (the cellular driver's default payload limit).
MAX_MESSAGE_BYTES = 65000

_METHODS = frozenset({"GET", "POST", "PUT", "DELETE", "PATCH", "HEAD", "OPTIONS"})


class HttpCodecError(V2xError):
    """An HTTP message on the cellular link could not be encoded or parsed."""


Headers = tuple[tuple[str, str], ...]


def _header(headers: Headers, name: str) -> str | None:
    low = name.lower()
    for key, value in headers:
        if key.lower() == low:
            return value
    return None


@dataclass(frozen=True)
class HttpRequest:
    """One HTTP request: method, path (with any query), headers, body bytes."""

    method: str
    path: str
    headers: Headers = ()
    body: bytes = b""

    def header(self, name: str) -> str | None:
        """The value of header ``name`` (case-insensitive), None when absent."""
        return _header(self.headers, name)


@dataclass(frozen=True)
class HttpResponse:
    """One HTTP response: status code, headers, body bytes."""

    status: int
    headers: Headers = ()
    body: bytes = b""

    def header(self, name: str) -> str | None:
        """The value of header ``name`` (case-insensitive), None when absent."""
        return _header(self.headers, name)

    def json(self) -> Any:
        """The body parsed as JSON (None for an empty body)."""
        if not self.body:
            return None
        try:
            return json.loads(self.body.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise HttpCodecError(f"HTTP {self.status} response body is not JSON: {exc}") from None


@dataclass(frozen=True)
class HttpResult:
    """What a request came to: a response, or ``error`` saying why there is none
    (timeout, refused connection, unparsable answer).  ``round_trip_s`` is the time from
    sending to the answer on the client's clock."""

    response: HttpResponse | None
    error: str = ""
    round_trip_s: float = 0.0

    @property
    def ok(self) -> bool:
        """A 2xx response arrived."""
        return self.response is not None and 200 <= self.response.status < 300


# ------------------------------------------------------------------------- the codec
def _json_body(body: Any) -> bytes:
    if body is None:
        return b""
    if isinstance(body, (bytes, bytearray)):
        return bytes(body)
    return json.dumps(body, separators=(",", ":"), allow_nan=False).encode("utf-8")


def _head(start_line: str, headers: Sequence[tuple[str, str]], body: bytes) -> bytes:
    lines = [start_line]
    seen = set()
    for key, value in headers:
        if "\r" in key or "\n" in key or "\r" in value or "\n" in value or ":" in key:
            raise HttpCodecError(f"HTTP header {key!r}: names and values must be one line (no ':' in names)")
        if key.lower() == "content-length":
            continue
        seen.add(key.lower())
        lines.append(f"{key}: {value}")
    if body and "content-type" not in seen:
        lines.append("Content-Type: application/json")
    lines.append(f"Content-Length: {len(body)}")
    data = ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1") + body
    if len(data) > MAX_MESSAGE_BYTES:
        raise HttpCodecError(f"HTTP message of {len(data)} bytes exceeds {MAX_MESSAGE_BYTES}")
    return data


def encode_request(request: HttpRequest) -> bytes:
    """The HTTP/1.1 bytes of ``request`` (``Content-Length`` computed, JSON content type
    added for a body without one)."""
    method = request.method.upper()
    if method not in _METHODS:
        raise HttpCodecError(f"HTTP method {request.method!r} is not one of {sorted(_METHODS)}")
    if not request.path.startswith("/") or any(c in request.path for c in " \r\n"):
        raise HttpCodecError(f"HTTP path {request.path!r} must start with '/' and hold no spaces")
    return _head(f"{method} {request.path} HTTP/1.1", request.headers, request.body)


def encode_response(response: HttpResponse) -> bytes:
    """The HTTP/1.1 bytes of ``response``."""
    if not 100 <= response.status <= 599:
        raise HttpCodecError(f"HTTP status {response.status} is not in 100..599")
    try:
        reason = HTTPStatus(response.status).phrase
    except ValueError:
        reason = "Unknown"
    return _head(f"HTTP/1.1 {response.status} {reason}", response.headers, response.body)


def _split(data: bytes, what: str) -> tuple[str, Headers, bytes]:
    if len(data) > MAX_MESSAGE_BYTES:
        raise HttpCodecError(f"HTTP {what} of {len(data)} bytes exceeds {MAX_MESSAGE_BYTES}")
    head, sep, body = data.partition(b"\r\n\r\n")
    if not sep:
        raise HttpCodecError(f"HTTP {what}: no blank line after the headers")
    try:
        text = head.decode("latin-1")
    except UnicodeDecodeError as exc:  # pragma: no cover - latin-1 decodes every byte
        raise HttpCodecError(f"HTTP {what}: {exc}") from None
    lines = text.split("\r\n")
    headers: list[tuple[str, str]] = []
    for line in lines[1:]:
        key, colon, value = line.partition(":")
        if not colon or not key.strip() or key != key.strip():
            raise HttpCodecError(f"HTTP {what}: malformed header line {line!r}")
        headers.append((key, value.strip()))
    length_text = _header(tuple(headers), "Content-Length")
    if length_text is not None:
        if not length_text.isdigit():
            raise HttpCodecError(f"HTTP {what}: Content-Length {length_text!r} is not a number")
        if int(length_text) != len(body):
            raise HttpCodecError(f"HTTP {what}: Content-Length {length_text} but {len(body)} body bytes")
    elif body:
        raise HttpCodecError(f"HTTP {what}: a body without Content-Length")
    return lines[0], tuple(headers), body


def decode_request(data: bytes) -> HttpRequest:
    """Parse HTTP/1.1 request bytes (the inverse of :func:`encode_request`)."""
    start, headers, body = _split(bytes(data), "request")
    parts = start.split(" ")
    if len(parts) != 3 or parts[2] != "HTTP/1.1":
        raise HttpCodecError(f"HTTP request line {start!r} is not 'METHOD /path HTTP/1.1'")
    method, path = parts[0], parts[1]
    if method not in _METHODS or not path.startswith("/"):
        raise HttpCodecError(f"HTTP request line {start!r}: unknown method or a path without '/'")
    return HttpRequest(method, path, headers, body)


def decode_response(data: bytes) -> HttpResponse:
    """Parse HTTP/1.1 response bytes (the inverse of :func:`encode_response`)."""
    start, headers, body = _split(bytes(data), "response")
    parts = start.split(" ", 2)
    if len(parts) < 2 or parts[0] != "HTTP/1.1" or not parts[1].isdigit():
        raise HttpCodecError(f"HTTP status line {start!r} is not 'HTTP/1.1 CODE REASON'")
    return HttpResponse(int(parts[1]), headers, body)


# ------------------------------------------------------------------------ the clients
ResponseCallback = Callable[[HttpResult], None]


class HttpClient(Protocol):
    """Asynchronous HTTP/JSON requests to one server.

    ``request`` returns at once; ``on_response`` is called later on the executor thread
    with the :class:`HttpResult` (a response, or the error: timeout, unreachable, bad
    answer).  It is called exactly once per request.
    """

    def request(self, method: str, path: str, body: Any = None, *, on_response: ResponseCallback,
                timeout_s: float = 2.0) -> None: ...

    def close(self) -> None: ...


class LinkNode(Protocol):
    """What :class:`CellularHttpClient` uses of the node it runs in."""

    vehicle_ns: str

    def now(self) -> float: ...
    def create_publisher(self, msg_type: type, topic: str) -> Any: ...
    def create_subscription(self, msg_type: type, topic: str, callback: Callable[[Any], None]) -> Any: ...
    def call_later(self, delay_s: float, callback: Callable[[], None]) -> Any: ...


@dataclass
class _Pending:
    callback: ResponseCallback
    sent_s: float
    timer: Any = None


@dataclass
class LinkCounters:
    """Requests sent, responses matched, timeouts and unparsable frames of one client."""

    sent: int = 0
    answered: int = 0
    timeouts: int = 0
    bad_frames: int = 0
    errors: dict[str, int] = field(default_factory=dict)


class CellularHttpClient:
    """HTTP/1.1 requests as cellular frames to radio node ``peer_id`` (see the module doc).

    ``inbound_topic`` / ``outbound_topic`` are the vehicle's comms topics (relative to its
    namespace).  Each request waits at most ``timeout_s`` for its response.
    """

    def __init__(self, node: LinkNode, peer_id: str, *, outbound_topic: str = "drivers/comms/outbound",
                 inbound_topic: str = "drivers/comms/inbound") -> None:
        from carma.msgs import carma_msgs, header

        if not peer_id or "/" in peer_id:
            raise HttpCodecError(f"cellular HTTP client: peer id {peer_id!r} must be a radio node id")
        self._msgs = carma_msgs
        self._header = header
        self._node = node
        self.peer_id = peer_id
        ns = node.vehicle_ns.rstrip("/")
        self._pub = node.create_publisher(carma_msgs.V2xFrame, f"{ns}/{outbound_topic}")
        node.create_subscription(carma_msgs.V2xFrame, f"{ns}/{inbound_topic}", self._on_frame)
        self._pending: dict[str, _Pending] = {}
        self._next_id = 0
        self._closed = False
        self.counters = LinkCounters()

    def request(self, method: str, path: str, body: Any = None, *, on_response: ResponseCallback,
                timeout_s: float = 2.0) -> None:
        """Send one request; ``on_response`` gets the answer or the error."""
        if self._closed:
            on_response(HttpResult(None, "client closed"))
            return
        if not timeout_s > 0.0:
            raise HttpCodecError(f"cellular HTTP client: timeout_s must be > 0, got {timeout_s}")
        self._next_id += 1
        rid = f"{self._next_id}"
        payload = encode_request(HttpRequest(method, path, ((REQUEST_ID_HEADER, rid),
                                                            ("Host", self.peer_id)), _json_body(body)))
        now = self._node.now()
        pending = _Pending(on_response, now)
        self._pending[rid] = pending
        pending.timer = self._node.call_later(timeout_s, lambda: self._expire(rid, timeout_s))
        self.counters.sent += 1
        m = self._msgs
        self._pub.publish(m.V2xFrame(header=self._header(now), psid=PSID_HTTP, channel="cellular",
                                     peer_id=self.peer_id, payload=np.frombuffer(payload, dtype=np.uint8)))

    def _expire(self, rid: str, timeout_s: float) -> None:
        pending = self._pending.pop(rid, None)
        if pending is None:
            return
        self.counters.timeouts += 1
        pending.callback(HttpResult(None, f"no response from {self.peer_id} within {timeout_s:g} s",
                                    self._node.now() - pending.sent_s))

    def _on_frame(self, frame: Any) -> None:
        if frame.psid != PSID_HTTP or frame.channel != "cellular" or frame.peer_id != self.peer_id:
            return
        try:
            response = decode_response(bytes(np.asarray(frame.payload, dtype=np.uint8)))
        except HttpCodecError:
            self.counters.bad_frames += 1
            return
        rid = response.header(REQUEST_ID_HEADER)
        pending = self._pending.pop(rid or "", None)
        if pending is None:
            return  # the answer to a request that already timed out
        if pending.timer is not None:
            pending.timer.cancel()
        self.counters.answered += 1
        pending.callback(HttpResult(response, "", self._node.now() - pending.sent_s))

    def close(self) -> None:
        """Fail every waiting request ("client closed") and refuse new ones."""
        self._closed = True
        pending, self._pending = self._pending, {}
        for item in pending.values():
            if item.timer is not None:
                item.timer.cancel()
            item.callback(HttpResult(None, "client closed"))


class HttpxClient:
    """Real HTTP to ``base_url`` (e.g. ``http://127.0.0.1:8080``) with httpx.

    Requests run in order on one worker thread, so the caller never blocks; each result is
    handed to ``deliver(callback, result)``, which must run it on the executor thread (the
    guidance node passes its executor's ``call_soon_threadsafe``).  ``clock`` times round
    trips.
    """

    def __init__(self, base_url: str, deliver: Callable[[ResponseCallback, HttpResult], None],
                 clock: Callable[[], float]) -> None:
        import httpx

        if not base_url.startswith(("http://", "https://")):
            raise HttpCodecError(f"HTTP client: base URL {base_url!r} must start with http:// or https://")
        self.base_url = base_url.rstrip("/")
        self._deliver = deliver
        self._clock = clock
        self._client = httpx.Client(base_url=self.base_url)
        self._httpx = httpx
        self._queue: queue.Queue[tuple[str, str, Any, ResponseCallback, float] | None] = queue.Queue()
        self._thread = threading.Thread(target=self._work, name=f"http-client {self.base_url}", daemon=True)
        self._closed = False
        self.counters = LinkCounters()
        self._thread.start()

    def request(self, method: str, path: str, body: Any = None, *, on_response: ResponseCallback,
                timeout_s: float = 2.0) -> None:
        """Queue one request; ``on_response`` gets the answer or the error."""
        if self._closed:
            self._deliver(on_response, HttpResult(None, "client closed"))
            return
        self.counters.sent += 1
        self._queue.put((method.upper(), path, body, on_response, timeout_s))

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            method, path, body, callback, timeout_s = item
            t0 = self._clock()
            content = _json_body(body)
            try:
                r = self._client.request(method, path, content=content or None, timeout=timeout_s,
                                         headers={"Content-Type": "application/json"} if content else None)
                result = HttpResult(HttpResponse(r.status_code, tuple(r.headers.items()), r.content), "",
                                    self._clock() - t0)
                self.counters.answered += 1
            except self._httpx.HTTPError as exc:
                self.counters.timeouts += 1
                result = HttpResult(None, f"{type(exc).__name__}: {exc}", self._clock() - t0)
            self._deliver(callback, result)

    def close(self, wait_s: float = 2.0) -> None:
        """Stop the worker after the queued requests (waits up to ``wait_s``)."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        self._thread.join(timeout=wait_s)
        self._client.close()


def make_http_client(url: str, node: LinkNode, deliver: Callable[[ResponseCallback, HttpResult], None]) -> HttpClient:
    """The client for ``url``: ``cellular://<radio node id>`` over the simulated cellular
    link, ``http://host:port`` over real HTTP."""
    if url.startswith("cellular://"):
        return CellularHttpClient(node, url[len("cellular://"):].strip("/"))
    if url.startswith(("http://", "https://")):
        return HttpxClient(url, deliver, node.now)
    raise HttpCodecError(f"HTTP client: URL {url!r} must be cellular://<node id> or http://host:port")
