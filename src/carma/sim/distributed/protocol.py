"""The lockstep protocol over Zenoh: keys, the handshake and the barrier frames.

Every exchange is a Zenoh query from a worker to the coordinator's queryables, so nothing
is lost to a subscriber that was not matched yet and every answer goes to the one worker
that asked:

- ``carma/lockstep/join``: JSON hello (name, platform version, message-definition hash,
  pid, host) -> JSON answer: the assignment (scenario, seed, step, duration, overrides,
  the vehicles to host, every CARMA vehicle in scenario order) or a refusal with its reason;
- ``carma/lockstep/barrier``: a frame (JSON header: worker, barrier number, simulated time,
  new subscriptions, CPU time; then the batch of cross-partition messages) -> the answer
  frame, sent when every worker reached the barrier (header: the barrier number, every
  subscription announced at it, ``end`` and its reason; then the merged messages for this
  worker's subscriptions);
- ``carma/lockstep/final``: JSON with the worker's part of the report.

Each worker also holds the liveliness token ``carma/lockstep/alive/<name>``: when its
process dies, Zenoh withdraws it and the coordinator names the worker at once instead of
waiting for the barrier timeout.  The coordinator holds ``carma/lockstep/coordinator``;
a worker that sees it withdrawn after joining stops at once (exit status 4).
"""

from __future__ import annotations

import hashlib
import json
import socket
import struct
from importlib import resources
from typing import Any

from carma.sim.distributed.transport import Batch, decode_batch, encode_batch

__all__ = ["KEY_JOIN", "KEY_BARRIER", "KEY_FINAL", "ALIVE_PREFIX", "COORDINATOR_TOKEN", "announce_nodes", "message_definitions_hash",
           "platform_version", "hello", "check_hello", "encode_frame", "decode_frame", "free_endpoint",
           "ProtocolError"]

KEY_JOIN = "carma/lockstep/join"
KEY_BARRIER = "carma/lockstep/barrier"
KEY_FINAL = "carma/lockstep/final"
ALIVE_PREFIX = "carma/lockstep/alive"
COORDINATOR_TOKEN = "carma/lockstep/coordinator"
PROTOCOL = 1

_LEN = struct.Struct("<I")


class ProtocolError(ValueError):
    """A lockstep frame or handshake that does not parse or does not fit the run."""


def message_definitions_hash() -> str:
    """SHA-256 (first 16 hex digits) over every shipped .msg/.srv file: path and text.
    Two processes exchange CDR only when this matches."""
    digest = hashlib.sha256()
    root = resources.files("carma.msgs")
    for package in sorted((p for p in root.iterdir() if p.is_dir() and not p.name.startswith(("_", "."))),
                          key=lambda p: p.name):
        for kind in ("msg", "srv"):
            folder = package / kind
            if not folder.is_dir():
                continue
            for entry in sorted(folder.iterdir(), key=lambda p: p.name):
                if entry.name.endswith((".msg", ".srv")):
                    digest.update(f"{package.name}/{kind}/{entry.name}\n".encode())
                    digest.update(entry.read_bytes())
    return digest.hexdigest()[:16]


def platform_version() -> str:
    from carma import __version__

    return __version__


def hello(name: str, pid: int) -> dict[str, Any]:
    """What a worker says when it joins."""
    return {"protocol": PROTOCOL, "name": name, "version": platform_version(),
            "msgs": message_definitions_hash(), "pid": pid, "host": socket.gethostname()}


def check_hello(data: dict[str, Any], expected: set[str], joined: set[str]) -> str | None:
    """Why a worker's hello is refused (one line), or None when it may join."""
    name = data.get("name")
    if not isinstance(name, str) or not name:
        return "hello without a worker name"
    if data.get("protocol") != PROTOCOL:
        return f"worker {name}: lockstep protocol {data.get('protocol')!r}, this run speaks {PROTOCOL}"
    if data.get("version") != platform_version():
        return (f"worker {name}: platform version {data.get('version')!r} differs from the coordinator's "
                f"{platform_version()!r}")
    if data.get("msgs") != message_definitions_hash():
        return (f"worker {name}: message definitions differ (hash {data.get('msgs')} on {data.get('host')}, "
                f"{message_definitions_hash()} here)")
    if name not in expected:
        return f"worker {name}: not a worker of this run (expected {', '.join(sorted(expected))})"
    if name in joined:
        return f"worker {name}: already joined (two workers with one name?)"
    return None


def encode_frame(header: dict[str, Any], batch: Batch) -> bytes:
    """A JSON header then a message batch (:func:`~carma.sim.distributed.transport.encode_batch`)."""
    raw = json.dumps(header, separators=(",", ":")).encode("utf-8")
    return _LEN.pack(len(raw)) + raw + encode_batch(batch)


def decode_frame(data: bytes) -> tuple[dict[str, Any], Batch]:
    try:
        (n,) = _LEN.unpack_from(data, 0)
        header = json.loads(bytes(data[4:4 + n]).decode("utf-8"))
        return header, decode_batch(data, 4 + n)
    except (struct.error, ValueError, UnicodeDecodeError) as exc:
        raise ProtocolError(f"lockstep frame ({len(data)} bytes) does not parse: {exc}") from None


def free_endpoint(host: str = "127.0.0.1") -> str:
    """A TCP endpoint on ``host`` with a port free right now (for local workers)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return f"tcp/{host}:{sock.getsockname()[1]}"


def announce_nodes(zsession: Any, ctx: Any, host: str) -> list[Any]:
    """Liveliness tokens for every node of ``ctx`` and the process hosting it, in the
    graph's key space (``@carma/graph/node/<fqn>``, ``@carma/graph/host/<fqn>/<host>``), so
    ``carma node list --connect <the run's endpoint>`` shows which worker hosts which node."""
    from carma.core.transport.zenoh import graph_key

    tokens = []
    liveliness = zsession.liveliness()
    for fqn in sorted(ctx.nodes):
        tokens.append(liveliness.declare_token(graph_key("node", fqn)))
        tokens.append(liveliness.declare_token(graph_key("host", fqn, host)))
    return tokens
