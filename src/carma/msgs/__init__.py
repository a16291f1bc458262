"""Message and service types, defined once as ROS 2 ``.msg``/``.srv`` files.

Definitions live in ``carma/msgs/<package>/msg/*.msg`` and ``.../srv/*.srv`` (ROS 2 interface
syntax).  At import, every definition is parsed with ``rosbags`` and a Python class is made
for it: a slotted dataclass with a default for every field (0, 0.0, False, "", empty or
zero-filled numpy arrays for numeric arrays, lists for string and message sequences).
Constants are class attributes.  Standard shapes (``std_msgs``, ``geometry_msgs``,
``builtin_interfaces`` ...) come from rosbags' ROS 2 type store and get classes the same way.

Every message serialises to ROS 2 CDR (:func:`serialize` / :func:`deserialize`) through a
codec compiled per type by :mod:`carma.msgs.cdr` (byte-identical to rosbags, which stays the
reference and decodes what the codec does not handle), and to a JSON-compatible dict in rosbridge's conventions (:func:`to_dict` /
:func:`from_dict`: uint8 arrays as base64 text, time as ``{"sec", "nanosec"}``).

Usage::

    from carma.msgs import carma_msgs, std_msgs
    status = carma_msgs.DriverStatus(name="/veh1/drivers/gnss", status=carma_msgs.DriverStatus.OPERATIONAL)
    data = carma.msgs.serialize(status)
    req = carma_msgs.GetStatus.Request()
"""

from __future__ import annotations

import base64
import dataclasses
import math
import sys
import types
from importlib import resources
from typing import Any, Callable, ClassVar

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from carma.errors import CarmaError
from carma.msgs.cdr import Codec, UnsupportedType, compile_codec

__all__ = [
    "MessageError",
    "ServiceType",
    "codec",
    "deserialize",
    "definition_text",
    "from_dict",
    "get_type",
    "header",
    "is_message",
    "serialize",
    "stamp",
    "to_dict",
    "to_seconds",
    "typename_of",
]


class MessageError(CarmaError):
    """A message type is unknown or a value does not fit its definition."""


_NUMPY_DTYPES = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}
_SCALAR_DEFAULTS = {name: (False if name == "bool" else 0) for name in _NUMPY_DTYPES}
_SCALAR_DEFAULTS.update({"float32": 0.0, "float64": 0.0, "string": "", "wstring": ""})
_FLOAT_TYPES = {"float32", "float64"}

# Node types in rosbags' field descriptions.
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4

_store = get_typestore(Stores.ROS2_HUMBLE)
_classes: dict[str, type] = {}
_services: dict[str, "ServiceType"] = {}


@dataclasses.dataclass(frozen=True)
class ServiceType:
    """A service: its name and its request and response message classes."""

    name: str
    Request: type
    Response: type

    def __repr__(self) -> str:
        return f"ServiceType({self.name!r})"


def _load_definitions() -> None:
    """Register every .msg/.srv shipped in this package with the rosbags type store."""
    root = resources.files(__name__)
    found: dict[str, str] = {}
    service_names: list[str] = []
    for package_dir in sorted(root.iterdir(), key=lambda p: p.name):
        if not package_dir.is_dir() or package_dir.name.startswith(("_", ".")):
            continue
        for kind in ("msg", "srv"):
            kind_dir = package_dir / kind
            if not kind_dir.is_dir():
                continue
            for entry in sorted(kind_dir.iterdir(), key=lambda p: p.name):
                if not entry.name.endswith(f".{kind}"):
                    continue
                stem = entry.name[: -len(kind) - 1]
                text = entry.read_text(encoding="utf-8")
                if kind == "msg":
                    found[f"{package_dir.name}/msg/{stem}"] = text
                else:
                    lines = text.splitlines()
                    separators = [i for i, line in enumerate(lines) if line.strip() == "---"]
                    if len(separators) != 1:
                        raise MessageError(f"{entry}: a service needs exactly one '---' line")
                    cut = separators[0]
                    base = f"{package_dir.name}/srv/{stem}"
                    # Parsed under the msg namespace so bare type names resolve to the
                    # package's messages, then renamed to pkg/srv/Name_Request|_Response.
                    found[f"{package_dir.name}/msg/{stem}_Request"] = "\n".join(lines[:cut]) + "\n"
                    found[f"{package_dir.name}/msg/{stem}_Response"] = "\n".join(lines[cut + 1:]) + "\n"
                    service_names.append(base)
    typedefs: dict[str, Any] = {}
    for name, text in found.items():
        try:
            typedefs.update(get_types_from_msg(text, name))
        except Exception as exc:  # rosbags raises its own parse errors
            raise MessageError(f"definition {name}: {exc}") from exc
    for base in service_names:
        package, _srv, stem = base.split("/")
        for part in ("Request", "Response"):
            typedefs[f"{base}_{part}"] = typedefs.pop(f"{package}/msg/{stem}_{part}")
    _store.register(typedefs)
    for base in service_names:
        _services[base] = ServiceType(base, get_type(f"{base}_Request"), get_type(f"{base}_Response"))


def _field_default(desc: tuple) -> tuple[Any, Any]:
    """(default, default_factory) for one rosbags field description."""
    node, info = desc
    if node == _BASE:
        return _SCALAR_DEFAULTS[info[0]], dataclasses.MISSING
    if node == _NAME:
        cls = get_type(info)
        return dataclasses.MISSING, cls
    sub, size = info
    subnode, subinfo = sub
    if subnode == _BASE and subinfo[0] in _NUMPY_DTYPES:
        dtype = _NUMPY_DTYPES[subinfo[0]]
        count = size if node == _ARRAY else 0
        return dataclasses.MISSING, (lambda dtype=dtype, count=count: np.zeros(count, dtype=dtype))
    if subnode == _BASE:  # strings
        count = size if node == _ARRAY else 0
        return dataclasses.MISSING, (lambda count=count: [""] * count)
    cls = get_type(subinfo)
    count = size if node == _ARRAY else 0
    return dataclasses.MISSING, (lambda cls=cls, count=count: [cls() for _ in range(count)])


def _make_class(name: str) -> type:
    consts, fields = _store.fielddefs[name]
    package, kind, short = name.split("/")
    spec = []
    array_fields: list[tuple[str, Any]] = []
    for field_name, desc in fields:
        default, factory = _field_default(desc)
        if factory is dataclasses.MISSING:
            spec.append((field_name, Any, dataclasses.field(default=default)))
        else:
            spec.append((field_name, Any, dataclasses.field(default_factory=factory)))
        node, info = desc
        if node in (_ARRAY, _SEQUENCE) and info[0][0] == _BASE and info[0][1][0] in _NUMPY_DTYPES:
            array_fields.append((field_name, _NUMPY_DTYPES[info[0][1][0]]))
    namespace: dict[str, Any] = {"__msgtype__": name, "__annotations__": {"__msgtype__": ClassVar[str]}}
    for const_name, _ctype, value in consts:
        namespace[const_name] = value
        namespace["__annotations__"][const_name] = ClassVar[type(value)]
    if array_fields:
        # Messages are built on every publish: the common case (an ndarray of the field's
        # dtype already, e.g. the default or a codec's output) is one type and one identity
        # check (native dtypes are singletons); anything else takes the full check.
        def __post_init__(self, _array_fields=tuple((n, d, np.dtype(d)) for n, d in array_fields),
                          _ndarray=np.ndarray):
            for field_name, dtype, want in _array_fields:
                value = getattr(self, field_name)
                if type(value) is _ndarray and value.dtype is want:
                    continue
                if not isinstance(value, np.ndarray) or value.dtype != dtype:
                    if isinstance(value, (bytes, bytearray, memoryview)):
                        value = np.frombuffer(bytes(value), dtype=dtype)
                    else:
                        value = np.asarray(value, dtype=dtype)
                    setattr(self, field_name, value)
        namespace["__post_init__"] = __post_init__
    cls = dataclasses.make_dataclass(
        short, spec, namespace=namespace, slots=True, eq=False,
    )
    cls.__module__ = f"{__name__}.{package}"
    cls.__qualname__ = short
    cls.__eq__ = _message_eq
    cls.__hash__ = None
    return cls


def _message_eq(self, other: object) -> bool:
    if type(self) is not type(other):
        return NotImplemented
    for field in dataclasses.fields(self):
        a, b = getattr(self, field.name), getattr(other, field.name)
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            if not np.array_equal(np.asarray(a), np.asarray(b)):
                return False
        elif a != b:
            return False
    return True


def get_type(name: str) -> type:
    """The class for a fully qualified type name (``pkg/msg/Name``; ``pkg/Name`` also accepted)."""
    cls = _classes.get(name)
    if cls is not None:
        return cls
    full = name if name.count("/") == 2 else _normalize(name)
    cls = _classes.get(full)
    if cls is None:
        if full not in _store.fielddefs:
            raise MessageError(f"unknown message type {name!r}")
        cls = _make_class(full)
        _classes[full] = cls
        # Deserialisation then builds our classes (positional fields, same order).
        _store.types[full] = cls
        _store.cache.pop(full, None)
    _classes[name] = cls
    return cls


def get_service(name: str) -> ServiceType:
    """The :class:`ServiceType` for ``pkg/srv/Name`` (or ``pkg/Name``)."""
    full = name if name.count("/") == 2 else f"{name.split('/')[0]}/srv/{name.split('/')[-1]}"
    try:
        return _services[full]
    except KeyError:
        raise MessageError(f"unknown service type {name!r}") from None


def _normalize(name: str) -> str:
    parts = name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    raise MessageError(f"malformed type name {name!r}")


def is_message(obj: object) -> bool:
    return hasattr(type(obj), "__msgtype__") and dataclasses.is_dataclass(obj)


def typename_of(msg_or_cls: object) -> str:
    cls = msg_or_cls if isinstance(msg_or_cls, type) else type(msg_or_cls)
    try:
        return cls.__msgtype__  # type: ignore[attr-defined]
    except AttributeError:
        raise MessageError(f"{cls.__name__} is not a message type") from None


# Compiled codecs by full type name (None: not supported, rosbags does the work), and the
# encode / decode functions by message class and by type name as callers pass them.
_codecs: dict[str, Codec | None] = {}
_encoders: dict[type, Callable[[Any], bytes]] = {}
_decoders: dict[type | str, Callable[[Any], Any]] = {}


def codec(msg_type: type | str) -> Codec | None:
    """The compiled CDR codec for a type, or None when rosbags handles it (see :mod:`carma.msgs.cdr`)."""
    name = get_type(msg_type).__msgtype__ if isinstance(msg_type, str) else typename_of(msg_type)
    try:
        return _codecs[name]
    except KeyError:
        pass
    get_type(name)

    def rosbags_decode(data: Any, _name: str = name) -> Any:
        return _store.deserialize_cdr(data, _name)

    try:
        compiled: Codec | None = compile_codec(name, _store.fielddefs, get_type, rosbags_decode)
    except UnsupportedType:
        compiled = None
    _codecs[name] = compiled
    return compiled


def _encoder_for(cls: type) -> Callable[[Any], bytes]:
    name = typename_of(cls)
    compiled = codec(name)
    if compiled is not None:
        encode = compiled.encode
    else:
        def encode(msg: Any, _name: str = name) -> bytes:
            return bytes(_store.serialize_cdr(msg, _name))
    _encoders[cls] = encode
    return encode


def _decoder_for(msg_type: type | str) -> Callable[[Any], Any]:
    name = msg_type if isinstance(msg_type, str) else typename_of(msg_type)
    full = get_type(name).__msgtype__  # our class is the one that gets built
    compiled = codec(full)
    if compiled is not None:
        decode = compiled.decode
    else:
        def decode(data: Any, _name: str = full) -> Any:
            return _store.deserialize_cdr(data, _name)
    _decoders[msg_type] = decode
    return decode


def serialize(msg: object) -> bytes:
    """ROS 2 CDR (little endian, with the 4-byte encapsulation header)."""
    try:
        encode = _encoders[type(msg)]
    except KeyError:
        encode = _encoder_for(type(msg))
    try:
        return encode(msg)
    except Exception as exc:
        raise MessageError(f"cannot serialise {typename_of(msg)}: {exc}") from exc


def deserialize(data: bytes | memoryview, msg_type: type | str) -> Any:
    """The message of type ``msg_type`` (class or ``pkg/msg/Name``) in CDR ``data``."""
    try:
        decode = _decoders[msg_type]
    except KeyError:
        decode = _decoder_for(msg_type)
    try:
        return decode(data)
    except Exception as exc:
        name = msg_type if isinstance(msg_type, str) else typename_of(msg_type)
        raise MessageError(f"cannot deserialise {name} ({len(data)} bytes): {exc}") from exc


def definition_text(msg_type: type | str) -> str:
    """The ros2msg definition text with dependencies (as written in MCAP schemas)."""
    name = msg_type if isinstance(msg_type, str) else typename_of(msg_type)
    text, _encoding = _store.generate_msgdef(name, ros_version=2)
    return text


# ---------------------------------------------------------------- JSON (rosbridge) form

def to_dict(msg: Any) -> dict[str, Any]:
    """A JSON-compatible dict: rosbridge conventions (uint8[] as base64, NaN/inf as null)."""
    consts, fields = _store.fielddefs[typename_of(msg)]
    out: dict[str, Any] = {}
    for field_name, (node, info) in fields:
        value = getattr(msg, field_name)
        out[field_name] = _value_to_json(node, info, value)
    return out


def _value_to_json(node: int, info: Any, value: Any) -> Any:
    if node == _BASE:
        if info[0] in _FLOAT_TYPES:
            value = float(value)
            return value if math.isfinite(value) else None
        if info[0] == "bool":
            return bool(value)
        if info[0] in ("string", "wstring"):
            return value
        return int(value)
    if node == _NAME:
        return to_dict(value)
    (subnode, subinfo), _size = info
    if subnode == _BASE:
        base = subinfo[0]
        if base in ("uint8", "char", "byte"):
            return base64.b64encode(np.asarray(value, dtype=np.uint8).tobytes()).decode("ascii")
        if base in _FLOAT_TYPES:
            return [v if math.isfinite(v) else None for v in np.asarray(value, dtype=float).tolist()]
        if base in _NUMPY_DTYPES:
            return np.asarray(value).tolist()
        return list(value)
    return [to_dict(v) for v in value]


def from_dict(msg_type: type | str, data: dict[str, Any], *, path: str = "") -> Any:
    """Build a message from its JSON form.  Unknown keys and wrong types raise MessageError
    naming the dotted field path.  Missing keys keep their defaults."""
    cls = get_type(msg_type) if isinstance(msg_type, str) else msg_type
    name = typename_of(cls)
    if not isinstance(data, dict):
        raise MessageError(f"{path or name}: expected an object, got {type(data).__name__}")
    _consts, fields = _store.fielddefs[name]
    known = {f for f, _ in fields}
    unknown = sorted(set(data) - known)
    if unknown:
        raise MessageError(f"{path or name}: unknown field {unknown[0]!r} for {name}")
    kwargs = {}
    for field_name, (node, info) in fields:
        if field_name in data:
            kwargs[field_name] = _value_from_json(node, info, data[field_name], f"{path}{field_name}")
    return cls(**kwargs)


def _value_from_json(node: int, info: Any, value: Any, path: str) -> Any:
    if node == _BASE:
        base = info[0]
        if base in _FLOAT_TYPES:
            if value is None:
                return math.nan
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise MessageError(f"{path}: expected a number, got {value!r}")
            return float(value)
        if base == "bool":
            if not isinstance(value, bool):
                raise MessageError(f"{path}: expected true/false, got {value!r}")
            return value
        if base in ("string", "wstring"):
            if not isinstance(value, str):
                raise MessageError(f"{path}: expected a string, got {value!r}")
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise MessageError(f"{path}: expected an integer, got {value!r}")
        info_dtype = np.iinfo(_NUMPY_DTYPES[base])
        if not info_dtype.min <= value <= info_dtype.max:
            raise MessageError(f"{path}: {value} out of range for {base}")
        return value
    if node == _NAME:
        return from_dict(info, value, path=f"{path}.")
    (subnode, subinfo), size = info
    if subnode == _BASE and subinfo[0] in ("uint8", "char", "byte") and isinstance(value, str):
        try:
            value = base64.b64decode(value, validate=True)
        except ValueError as exc:
            raise MessageError(f"{path}: not valid base64") from exc
        return np.frombuffer(value, dtype=np.uint8)
    if not isinstance(value, list):
        raise MessageError(f"{path}: expected an array, got {type(value).__name__}")
    if node == _ARRAY and len(value) != size:
        raise MessageError(f"{path}: expected {size} elements, got {len(value)}")
    items = [_value_from_json(subnode, subinfo, v, f"{path}[{i}]") for i, v in enumerate(value)]
    if subnode == _BASE and subinfo[0] in _NUMPY_DTYPES:
        return np.asarray(items, dtype=_NUMPY_DTYPES[subinfo[0]])
    return items


# ---------------------------------------------------------------- time helpers

# (sec, nanosec) of recently stamped times.  Many messages of one executor instant share a
# few times (now, the measurement epoch of the truth a driver sampled), so the conversion
# runs about once per distinct time; the table is emptied when it fills.  Dict reads and
# writes are atomic under the GIL, so threads (plug-in workers, transports) may share it.
_stamp_parts: dict[Any, tuple[int, int]] = {}
_STAMP_PARTS_MAX = 256


def _time_parts(t_s: float) -> tuple[int, int]:
    sec = math.floor(t_s)
    nanosec = int(round((t_s - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    parts = (int(sec), nanosec)
    if len(_stamp_parts) >= _STAMP_PARTS_MAX:
        _stamp_parts.clear()
    _stamp_parts[t_s] = parts  # an equal key (5 == 5.0) gives equal parts
    return parts


def stamp(t_s: float) -> Any:
    """builtin_interfaces/Time for a time in seconds (a new object on every call: a
    message's stamp is its own)."""
    parts = _stamp_parts.get(t_s)
    if parts is None:
        parts = _time_parts(t_s)
    return _Time(sec=parts[0], nanosec=parts[1])


def to_seconds(time_msg: Any) -> float:
    return time_msg.sec + time_msg.nanosec * 1e-9


def header(t_s: float, frame_id: str = "") -> Any:
    """std_msgs/Header stamped at ``t_s``."""
    parts = _stamp_parts.get(t_s)  # stamp(), inlined: every published message has a header
    if parts is None:
        parts = _time_parts(t_s)
    return _Header(stamp=_Time(sec=parts[0], nanosec=parts[1]), frame_id=frame_id)


# ---------------------------------------------------------------- package namespaces

class _PackageModule(types.ModuleType):
    """``carma.msgs.<package>``: message classes and services by short name, made on demand."""

    def __init__(self, package: str) -> None:
        super().__init__(f"{__name__}.{package}")
        self._package = package

    def __getattr__(self, short: str) -> Any:
        if short.startswith("__"):
            raise AttributeError(short)
        service = _services.get(f"{self._package}/srv/{short}")
        if service is not None:
            setattr(self, short, service)
            return service
        try:
            cls = get_type(f"{self._package}/msg/{short}")
        except MessageError:
            raise AttributeError(f"{self.__name__} has no message or service {short!r}") from None
        setattr(self, short, cls)
        return cls

    def __dir__(self) -> list[str]:
        prefix = f"{self._package}/"
        names = {n.split("/")[-1] for n in _store.fielddefs if n.startswith(prefix) and "/srv/" not in n}
        names |= {n.split("/")[-1] for n in _services if n.startswith(prefix)}
        return sorted(names)


def _install_packages() -> None:
    packages = {name.split("/")[0] for name in _store.fielddefs}
    module = sys.modules[__name__]
    for package in packages:
        mod = _PackageModule(package)
        sys.modules[mod.__name__] = mod
        setattr(module, package, mod)


def all_types(package: str | None = None) -> list[str]:
    """Fully qualified names of the message types defined in this repository's packages."""
    root = resources.files(__name__)
    ours = {p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith(("_", "."))}
    return sorted(
        n for n in _store.fielddefs
        if n.split("/")[0] in ours and (package is None or n.startswith(package + "/"))
    )


def all_services() -> list[ServiceType]:
    return [_services[k] for k in sorted(_services)]


_load_definitions()
_Time = get_type("builtin_interfaces/msg/Time")
_Header = get_type("std_msgs/msg/Header")
_install_packages()
carma_msgs: Any
std_msgs: Any
geometry_msgs: Any
builtin_interfaces: Any
