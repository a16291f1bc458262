"""The rosbridge v2 protocol: parsing, validation and encoding of its JSON operations.

Transport-free and stateless: the websocket server (:mod:`carma.ui.server`) hands the text
of each frame to :func:`decode_frame`, the bridge (:mod:`carma.ui.bridge`) turns the object
into a typed operation with :func:`parse_op` and answers with the ``*_frame`` encoders.
A frame that is not JSON, not an object, has no known ``op`` or a field of the wrong type
raises :class:`ProtocolError`, whose text names the operation and the field, and which
carries the operation's ``id`` (when it had one) for the status message that answers it.

Operations (rosbridge v2 protocol, ``ROSBRIDGE_PROTOCOL.md``):

==================  =====================================================================
``advertise``       ``topic``, ``type``; optional ``latch``, ``queue_size`` (accepted, unused)
``unadvertise``     ``topic``
``publish``         ``topic``, ``msg`` (the message's JSON form, :func:`carma.msgs.to_dict`)
``subscribe``       ``topic``; optional ``type``, ``throttle_rate`` [ms], ``queue_length``,
                    ``fragment_size`` (accepted, messages are never fragmented),
                    ``compression`` (``none`` only)
``unsubscribe``     ``topic`` (and the ``id`` of the subscription, or every one)
``call_service``    ``service``; optional ``args`` (object, or list in field order),
                    ``type``, ``fragment_size``, ``compression``, ``timeout`` [s]
``service_response`` ``service``, ``values``, ``result`` (only a service provider sends it;
                    this bridge provides every service itself, so it is refused)
``auth``            ``mac``, ``client``, ``dest``, ``rand``, ``t``, ``level``, ``end`` (rosauth)
``set_level``       ``level``: ``none``, ``error``, ``warning`` or ``info``
==================  =====================================================================

Every operation may carry an ``id`` (a string or a number; echoed in the answer).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from carma.errors import CarmaError

__all__ = [
    "ProtocolError", "Op", "Advertise", "Unadvertise", "Publish", "Subscribe", "Unsubscribe",
    "CallService", "ServiceResponse", "Auth", "SetLevel", "Unsupported", "STATUS_LEVELS",
    "decode_frame", "parse_op", "encode", "status_frame", "publish_frame", "service_response_frame",
]

#: Status levels from the most to the least severe; a client hears the levels up to the one
#: it set with ``set_level`` (rosbridge's default: ``error``).
STATUS_LEVELS = ("none", "error", "warning", "info")

#: Operations of the protocol this bridge knows but does not provide.
_UNSUPPORTED = {
    "advertise_service": "clients cannot provide services through this bridge",
    "unadvertise_service": "clients cannot provide services through this bridge",
    "send_action_goal": "actions are not part of the platform",
    "cancel_action_goal": "actions are not part of the platform",
    "fragment": "fragmented frames are not accepted; send the whole operation in one frame",
    "png": "png-compressed frames are not accepted",
}


class ProtocolError(CarmaError):
    """A frame or operation that does not follow the protocol.  ``op_id`` is the ``id`` of
    the operation (None when it had none or could not be read), ``op`` its name."""

    def __init__(self, message: str, op_id: Any = None, op: str = "") -> None:
        super().__init__(message)
        self.op_id = op_id
        self.op = op


@dataclass(frozen=True)
class Op:
    """Base of the parsed operations: ``id`` as the client gave it (None when absent)."""

    id: Any


@dataclass(frozen=True)
class Advertise(Op):
    topic: str
    type: str


@dataclass(frozen=True)
class Unadvertise(Op):
    topic: str


@dataclass(frozen=True)
class Publish(Op):
    topic: str
    msg: dict


@dataclass(frozen=True)
class Subscribe(Op):
    topic: str
    type: str            # "" when the client did not give one (the topic's type is used)
    throttle_rate_ms: int
    queue_length: int


@dataclass(frozen=True)
class Unsubscribe(Op):
    topic: str


@dataclass(frozen=True)
class CallService(Op):
    service: str
    args: dict | list
    type: str            # "" when not given
    timeout_s: float | None


@dataclass(frozen=True)
class ServiceResponse(Op):
    service: str
    values: Any
    result: bool


@dataclass(frozen=True)
class Auth(Op):
    mac: str
    client: str
    dest: str
    rand: str
    t_s: float
    level: str
    end_s: float


@dataclass(frozen=True)
class SetLevel(Op):
    level: str


@dataclass(frozen=True)
class Unsupported(Op):
    op: str
    reason: str


# ---------------------------------------------------------------------------- decoding

def decode_frame(text: str | bytes, max_bytes: int) -> dict:
    """The JSON object of one text frame.  Raises :class:`ProtocolError` for a frame over
    ``max_bytes``, a binary frame, text that is not JSON, or JSON that is not an object."""
    if isinstance(text, (bytes, bytearray, memoryview)):
        raise ProtocolError(f"binary frame of {len(text)} bytes refused: this bridge speaks JSON text frames only")
    size = len(text)  # characters; bytes are at least as many, checked exactly only near the limit
    if size > max_bytes or (size * 4 > max_bytes and len(text.encode("utf-8")) > max_bytes):
        raise ProtocolError(f"frame of {len(text.encode('utf-8'))} bytes refused: the limit is {max_bytes} bytes")
    try:
        obj = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError(f"frame is not JSON: {_short(str(exc))}") from None
    if not isinstance(obj, dict):
        raise ProtocolError(f"frame is JSON {type(obj).__name__}, not an object with an 'op'")
    return obj


def parse_op(obj: dict) -> Op:
    """The typed operation of a decoded frame; :class:`ProtocolError` names what is wrong."""
    op_id = obj.get("id")
    if op_id is not None and (isinstance(op_id, bool) or not isinstance(op_id, (str, int, float))):
        raise ProtocolError(f"'id' must be a string or a number, got {_kind(op_id)}")
    op = obj.get("op")
    if not isinstance(op, str) or not op:
        raise ProtocolError("frame has no 'op' (a string naming the operation)", op_id)
    parser = _PARSERS.get(op)
    if parser is None:
        if op in _UNSUPPORTED:
            return Unsupported(op_id, op, _UNSUPPORTED[op])
        raise ProtocolError(f"unknown op {_short(op)!r}", op_id, op)
    return parser(_Fields(obj, op, op_id))


class _Fields:
    """Typed field access for one operation; every error names the op and the field."""

    def __init__(self, obj: dict, op: str, op_id: Any) -> None:
        self.obj, self.op, self.id = obj, op, op_id

    def error(self, text: str) -> ProtocolError:
        return ProtocolError(f"{self.op}: {text}", self.id, self.op)

    def name(self, key: str, required: bool = True) -> str:
        value = self.obj.get(key)
        if value is None:
            if required:
                raise self.error(f"'{key}' is required")
            return ""
        if not isinstance(value, str) or not value:
            raise self.error(f"'{key}' must be a non-empty string, got {_kind(value)}")
        if key in ("topic", "service") and not value.startswith("/"):
            value = "/" + value  # rosbridge clients often omit the leading slash
        return value

    def text(self, key: str, default: str = "") -> str:
        value = self.obj.get(key, default)
        if value is None:
            return default
        if not isinstance(value, str):
            raise self.error(f"'{key}' must be a string, got {_kind(value)}")
        return value

    def count(self, key: str, default: int = 0) -> int:
        value = self.obj.get(key, default)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0 or not math.isfinite(value) \
                or value != int(value):
            raise self.error(f"'{key}' must be a non-negative integer, got {_kind(value)}")
        return int(value)

    def number(self, key: str) -> float:
        value = self.obj.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(f"'{key}' must be a number, got {_kind(value)}")
        return float(value)

    def compression(self) -> None:
        value = self.text("compression", "none")
        if value not in ("", "none"):
            raise self.error(f"'compression' {_short(value)!r} is not supported (only 'none')")


def _advertise(f: _Fields) -> Op:
    f.count("queue_size")
    if not isinstance(f.obj.get("latch", False), bool):
        raise f.error(f"'latch' must be true or false, got {_kind(f.obj.get('latch'))}")
    return Advertise(f.id, f.name("topic"), f.name("type"))


def _unadvertise(f: _Fields) -> Op:
    return Unadvertise(f.id, f.name("topic"))


def _publish(f: _Fields) -> Op:
    msg = f.obj.get("msg", {})
    if not isinstance(msg, dict):
        raise f.error(f"'msg' must be an object (the message's JSON form), got {_kind(msg)}")
    return Publish(f.id, f.name("topic"), msg)


def _subscribe(f: _Fields) -> Op:
    f.count("fragment_size")
    f.compression()
    return Subscribe(f.id, f.name("topic"), f.name("type", required=False), f.count("throttle_rate"),
                     f.count("queue_length"))


def _unsubscribe(f: _Fields) -> Op:
    return Unsubscribe(f.id, f.name("topic"))


def _call_service(f: _Fields) -> Op:
    args = f.obj.get("args", {})
    if args is None:
        args = {}
    if not isinstance(args, (dict, list)):
        raise f.error(f"'args' must be an object or a list, got {_kind(args)}")
    f.count("fragment_size")
    f.compression()
    timeout = f.obj.get("timeout")
    timeout_s = None if timeout is None else f.number("timeout")
    if timeout_s is not None and not timeout_s > 0:
        raise f.error(f"'timeout' must be > 0 s, got {timeout_s:g}")
    return CallService(f.id, f.name("service"), args, f.name("type", required=False), timeout_s)


def _service_response(f: _Fields) -> Op:
    result = f.obj.get("result", True)
    if not isinstance(result, bool):
        raise f.error(f"'result' must be true or false, got {_kind(result)}")
    return ServiceResponse(f.id, f.name("service"), f.obj.get("values"), result)


def _auth(f: _Fields) -> Op:
    for key in ("mac", "client", "dest", "rand", "level"):
        if not isinstance(f.obj.get(key), str):
            raise f.error(f"'{key}' must be a string, got {_kind(f.obj.get(key))}")
    return Auth(f.id, f.obj["mac"], f.obj["client"], f.obj["dest"], f.obj["rand"], f.number("t"),
                f.obj["level"], f.number("end"))


def _set_level(f: _Fields) -> Op:
    level = f.text("level", "")
    if level not in STATUS_LEVELS:
        raise f.error(f"'level' must be one of {', '.join(STATUS_LEVELS)}, got {_short(level)!r}")
    return SetLevel(f.id, level)


_PARSERS = {
    "advertise": _advertise, "unadvertise": _unadvertise, "publish": _publish, "subscribe": _subscribe,
    "unsubscribe": _unsubscribe, "call_service": _call_service, "service_response": _service_response,
    "auth": _auth, "set_level": _set_level,
}


# ---------------------------------------------------------------------------- encoding

def encode(obj: dict) -> str:
    """Compact JSON text of one outgoing operation (NaN never appears: ``to_dict`` gives null)."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


def _with_id(frame: dict, op_id: Any) -> dict:
    if op_id is not None:
        frame["id"] = op_id
    return frame


def status_frame(level: str, msg: str, op_id: Any = None) -> str:
    return encode(_with_id({"op": "status", "level": level, "msg": msg}, op_id))


def publish_frame(topic: str, msg: dict) -> str:
    return encode({"op": "publish", "topic": topic, "msg": msg})


def service_response_frame(service: str, op_id: Any, values: Any, result: bool) -> str:
    """``values``: the response's JSON form, or the error text when ``result`` is false (as
    rosbridge sends it; roslibpy hands it to the call's errback)."""
    return encode(_with_id({"op": "service_response", "service": service, "values": values,
                            "result": result}, op_id))


# ---------------------------------------------------------------------------- helpers

def _short(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return repr(_short(value, 40))
    return {"dict": "an object", "list": "a list"}.get(type(value).__name__, type(value).__name__)
