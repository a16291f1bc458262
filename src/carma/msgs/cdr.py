"""Compiled ROS 2 CDR codecs for the message classes (little endian, XCDR1 plain).

For each message type a pair of Python functions is generated from rosbags' parsed field
definitions and compiled once, the first time the type is serialised or deserialised:

- nested messages are inlined, so a message is one flat list of primitive operations;
- runs of fixed-size primitives are packed / unpacked with one precompiled
  :class:`struct.Struct` each, with CDR alignment padding folded into the format (as
  ``x`` bytes) wherever the position modulo the alignment is known when the code is
  generated, and computed at run time only after variable-length data;
- strings are ``uint32`` length (including the NUL) + UTF-8 bytes + NUL; sequences are a
  ``uint32`` count then the elements; numeric arrays go through ``numpy.frombuffer`` and
  ``ndarray.tobytes``.

Alignment is relative to the first byte after the 4-byte encapsulation header, as in
rosbags.  rosbags stays the reference: the output is byte-identical to
``Typestore.serialize_cdr`` and the decoded messages equal ``Typestore.deserialize_cdr``
(see ``tests/msgs/test_cdr.py``).  Big-endian payloads and types this generator does
not support (``wstring``, ``float128``, field names that are not identifiers) are left to
rosbags by the caller: :func:`compile_codec` raises :class:`UnsupportedType` for them.

This module knows nothing about the class registry: it is given the field definitions
and a function that returns the class of a type name.
"""

from __future__ import annotations

import keyword
import struct
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from carma.errors import CarmaError

__all__ = ["CdrError", "UnsupportedType", "Codec", "compile_codec", "generated_source"]

# Node types in rosbags' field descriptions.
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4

# struct format and size per primitive, exactly as rosbags.serde.primitives packs them
# (note: rosbags packs ``byte`` as a signed 8-bit integer and ``char`` as unsigned).
_FORMATS = {
    "bool": ("?", 1), "byte": ("b", 1), "char": ("B", 1), "int8": ("b", 1), "uint8": ("B", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4),
    "int64": ("q", 8), "uint64": ("Q", 8), "float32": ("f", 4), "float64": ("d", 8),
}
# numpy dtypes for numeric arrays, as the message classes hold them.
_DTYPES = {
    "bool": np.dtype(np.bool_), "byte": np.dtype(np.uint8), "char": np.dtype(np.uint8),
    "int8": np.dtype(np.int8), "uint8": np.dtype(np.uint8), "int16": np.dtype("<i2"),
    "uint16": np.dtype("<u2"), "int32": np.dtype("<i4"), "uint32": np.dtype("<u4"),
    "int64": np.dtype("<i8"), "uint64": np.dtype("<u8"), "float32": np.dtype("<f4"),
    "float64": np.dtype("<f8"),
}
_PADDING = tuple(b"\x00" * n for n in range(8))


class CdrError(CarmaError):
    """A CDR payload does not fit its type (truncated, bad string, bad count)."""


class UnsupportedType(CarmaError):
    """The generator does not handle this type; the caller uses rosbags instead."""


@dataclass(frozen=True)
class Codec:
    """The compiled pair for one type.  ``decode`` takes the whole payload (header included)
    and returns the message; it calls ``fallback`` for big-endian payloads."""

    typename: str
    encode: Callable[[Any], bytes]
    decode: Callable[[bytes | bytearray | memoryview], Any]
    source: str


# ---------------------------------------------------------------- static alignment knowledge
#
# A state (k, r) says: the position relative to the start of the CDR body is congruent to
# r modulo k (k in 1, 2, 4, 8).  (1, 0) knows nothing.

def _advance(state: tuple[int, int], nbytes: int) -> tuple[int, int]:
    k, r = state
    return k, (r + nbytes) % k


def _merge(a: tuple[int, int], b: tuple[int, int]) -> tuple[int, int]:
    """The strongest statement true of both states."""
    k = min(a[0], b[0])
    while k > 1 and a[1] % k != b[1] % k:
        k //= 2
    return k, a[1] % k


class _Gen(ABC):
    """Emits the body of one encoder or decoder function."""

    def __init__(self, fielddefs: dict[str, Any], get_class: Callable[[str], type],
                 names: dict[str, Any], counter: list[int]) -> None:
        self.fielddefs = fielddefs
        self.get_class = get_class
        self.names = names          # globals of the generated module
        self.counter = counter      # shared so forks never reuse a name
        self.lines: list[str] = []
        self.indent = 1
        self.state = (8, 0)         # the body starts aligned
        self.run: list[tuple[str, str | None]] = []

    def fork(self, state: tuple[int, int]) -> "_Gen":
        twin = type(self)(self.fielddefs, self.get_class, self.names, self.counter)
        twin.state = state
        twin.indent = self.indent
        return twin

    def fresh(self, stem: str) -> str:
        self.counter[0] += 1
        return f"{stem}{self.counter[0]}"

    def const(self, stem: str, value: Any) -> str:
        for name, existing in self.names.items():
            if name.startswith(stem) and existing is value:
                return name
        name = self.fresh(stem)
        self.names[name] = value
        return name

    def struct(self, fmt: str) -> str:
        key = f"<{fmt}"
        for name, existing in self.names.items():
            if isinstance(existing, struct.Struct) and existing.format == key:
                return name
        name = self.fresh("S")
        self.names[name] = struct.Struct(key)
        return name

    def emit(self, line: str) -> None:
        self.lines.append("    " * self.indent + line)

    def fields(self, typename: str) -> list[tuple[str, Any]]:
        try:
            _consts, fields = self.fielddefs[typename]
        except KeyError:
            raise UnsupportedType(f"unknown type {typename!r}") from None
        for name, _desc in fields:
            if not name.isidentifier() or keyword.iskeyword(name):
                raise UnsupportedType(f"{typename}: field name {name!r}")
        return fields

    # ---------------------------------------------------------- alignment
    def place(self, align: int) -> None:
        """Pad so the next item starts aligned to ``align`` (statically when known)."""
        if align == 1:
            return
        k, r = self.state
        if align <= k:
            pad = (-r) % align
            if pad:
                self.run.append(("x" * pad, None))
                self.state = _advance(self.state, pad)
            return
        self.flush()
        self.dynamic_align(align)
        self.state = (align, 0)

    @abstractmethod
    def dynamic_align(self, align: int) -> None:
        """Emit code that aligns the running position at run time."""

    @abstractmethod
    def flush(self) -> None:
        """Emit the pending run of fixed-size items."""

    def loop(self, header: str, body: Callable[["_Gen"], None]) -> None:
        """``for ...:`` around ``body``, starting from a state true on every iteration."""
        self.flush()
        start = self.state
        while True:
            trial = self.fork(start)
            trial.indent += 1
            body(trial)
            trial.flush()
            merged = _merge(start, trial.state)
            if merged == start:
                break
            start = merged
        self.emit(header)
        self.lines.extend(trial.lines)
        self.state = start


def _primitive(typename: str, basename: str) -> tuple[str, int]:
    try:
        return _FORMATS[basename]
    except KeyError:
        raise UnsupportedType(f"{typename}: primitive {basename!r}") from None


# ---------------------------------------------------------------- encoder

class _Encoder(_Gen):
    """Appends to a bytearray ``out`` that starts with the 4-byte header."""

    def flush(self) -> None:
        if not self.run:
            return
        fmt = "".join(f for f, _ in self.run)
        values = [v for _, v in self.run if v is not None]
        self.run = []
        name = self.struct(fmt)
        self.emit(f"out += {name}.pack({', '.join(values)})" if values else f"out += {name}.pack()")

    def dynamic_align(self, align: int) -> None:
        # relative position = len(out) - 4, and 4 is a multiple of every align <= 4
        self.emit(f"out += PAD[(4 - len(out)) & {align - 1}]")

    def primitive(self, fmt: str, size: int, expr: str) -> None:
        self.place(size)
        self.run.append((fmt, expr))
        self.state = _advance(self.state, size)

    def string(self, expr: str) -> None:
        data = self.fresh("b")
        self.emit(f"{data} = {expr}.encode()")
        self.primitive("I", 4, f"len({data}) + 1")
        self.flush()
        self.emit(f"out += {data}")
        self.emit("out += NUL")
        self.state = (1, 0)

    def array_value(self, expr: str, basename: str) -> str:
        """A local holding ``expr`` as a contiguous numpy array of the field's dtype."""
        var = self.fresh("a")
        dtype = self.const("D", _DTYPES[basename])
        self.emit(f"{var} = {expr}")
        self.emit(f"if type({var}) is not ndarray or {var}.dtype != {dtype}:")
        self.emit(f"    {var} = as_array({var}, {dtype})")
        return var

    def message(self, typename: str, expr: str, path: str) -> None:
        fields = self.fields(typename)
        if len(fields) > 1 and not expr.isidentifier():
            var = self.fresh("m")
            self.emit(f"{var} = {expr}")
            expr = var
        for name, desc in fields:
            self.field(typename, desc, f"{expr}.{name}", f"{path}.{name}")

    def field(self, typename: str, desc: Any, expr: str, path: str) -> None:
        node, info = desc
        if node == _BASE:
            if info[0] == "string":
                self.string(expr)
            else:
                fmt, size = _primitive(typename, info[0])
                self.primitive(fmt, size, expr)
        elif node == _NAME:
            self.message(info, expr, path)
        elif node in (_ARRAY, _SEQUENCE):
            (subnode, subinfo), length = info
            if node == _ARRAY:
                self.fixed_array(typename, subnode, subinfo, length, expr, path)
            else:
                self.sequence(typename, subnode, subinfo, expr, path)
        else:
            raise UnsupportedType(f"{typename}: field node {node!r}")

    def fixed_array(self, typename, subnode, subinfo, length, expr, path) -> None:
        err = self.const("E", CdrError)
        if subnode == _BASE and subinfo[0] != "string":
            _fmt, size = _primitive(typename, subinfo[0])
            var = self.array_value(expr, subinfo[0])
            self.emit(f"if {var}.shape != ({length},):")
            self.emit(f"    raise {err}({path!r} + ': expected {length} elements, got ' + str({var}.shape))")
            self.place(size)
            self.flush()
            self.emit(f"out += {var}.tobytes()")
            self.state = _advance(self.state, size * length)
            return
        var = self.fresh("l")
        self.emit(f"{var} = {expr}")
        self.emit(f"if len({var}) != {length}:")
        self.emit(f"    raise {err}({path!r} + ': expected {length} elements, got ' + str(len({var})))")
        self.items(typename, subnode, subinfo, var, path)

    def sequence(self, typename, subnode, subinfo, expr, path) -> None:
        if subnode == _BASE and subinfo[0] != "string":
            _fmt, size = _primitive(typename, subinfo[0])
            var = self.array_value(expr, subinfo[0])
            err = self.const("E", CdrError)
            self.emit(f"if {var}.ndim != 1:")
            self.emit(f"    raise {err}({path!r} + ': expected a 1-D sequence')")
            self.primitive("I", 4, f"len({var})")
            if size > 4:  # elements start aligned to 8 only when there are any
                self.flush()
                k, r = self.state
                pad = (-r) % size
                if k >= size and pad:
                    self.emit(f"if len({var}):")
                    self.emit(f"    out += PAD[{pad}]")
                elif k < size:
                    self.emit(f"if len({var}):")
                    self.emit(f"    out += PAD[(4 - len(out)) & {size - 1}]")
            self.flush()
            self.emit(f"out += {var}.tobytes()")
            self.state = (min(size, 4), 0)
            return
        var = self.fresh("l")
        self.emit(f"{var} = {expr}")
        self.primitive("I", 4, f"len({var})")
        self.items(typename, subnode, subinfo, var, path)

    def items(self, typename, subnode, subinfo, var, path) -> None:
        item = self.fresh("i")
        if subnode == _BASE:  # strings
            self.loop(f"for {item} in {var}:", lambda g: g.string(item))
        elif subnode == _NAME:
            self.loop(f"for {item} in {var}:", lambda g: g.message(subinfo, item, f"{path}[]"))
        else:
            raise UnsupportedType(f"{typename}: nested arrays")


# ---------------------------------------------------------------- decoder

class _Decoder(_Gen):
    """Reads ``data`` (bytes, header included) from absolute offset ``p``; ``n`` is its length."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.builds: list[str] = []   # constructor lines waiting for their fields

    def flush(self) -> None:
        if self.run:
            fmt = "".join(f for f, _ in self.run)
            targets = [v for _, v in self.run if v is not None]
            self.run = []
            size = struct.calcsize("<" + fmt)
            if targets:
                name = self.struct(fmt)
                self.emit(f"{', '.join(targets)}, = {name}.unpack_from(data, p)")
            self.emit(f"p += {size}")
        for line in self.builds:
            self.emit(line)
        self.builds = []

    def dynamic_align(self, align: int) -> None:
        if align == 8:  # absolute offset = relative + 4
            self.emit("p = ((p + 3) & -8) + 4")
        else:
            self.emit(f"p = (p + {align - 1}) & -{align}")

    def primitive(self, fmt: str, size: int) -> str:
        self.place(size)
        var = self.fresh("v")
        self.run.append((fmt, var))
        self.state = _advance(self.state, size)
        return var

    def string(self) -> str:
        length = self.primitive("I", 4)
        self.flush()
        var, end = self.fresh("s"), self.fresh("e")
        bad = self.const("bad_string", _bad_string)
        self.emit(f"{end} = p + {length}")
        self.emit(f"if {length} < 1 or {end} > n or data[{end} - 1]:")
        self.emit(f"    {bad}(data, p, {length})")
        self.emit(f"{var} = data[p:{end} - 1].decode()")
        self.emit(f"p = {end}")
        self.state = (1, 0)
        return var

    def message(self, typename: str) -> str:
        fields = self.fields(typename)
        values = [self.field(typename, desc) for _name, desc in fields]
        cls = self.const("C", self.get_class(typename))
        var = self.fresh("o")
        self.builds.append(f"{var} = {cls}({', '.join(values)})")
        return var

    def field(self, typename: str, desc: Any) -> str:
        node, info = desc
        if node == _BASE:
            if info[0] == "string":
                return self.string()
            fmt, size = _primitive(typename, info[0])
            return self.primitive(fmt, size)
        if node == _NAME:
            return self.message(info)
        if node in (_ARRAY, _SEQUENCE):
            (subnode, subinfo), length = info
            if node == _ARRAY:
                return self.fixed_array(typename, subnode, subinfo, length)
            return self.sequence(typename, subnode, subinfo)
        raise UnsupportedType(f"{typename}: field node {node!r}")

    def fixed_array(self, typename, subnode, subinfo, length) -> str:
        if subnode == _BASE and subinfo[0] != "string":
            _fmt, size = _primitive(typename, subinfo[0])
            self.place(size)
            self.flush()
            var = self.fresh("a")
            dtype = self.const("D", _DTYPES[subinfo[0]])
            self.emit(f"{var} = frombuffer(data, {dtype}, {length}, p)")
            self.emit(f"p += {size * length}")
            self.state = _advance(self.state, size * length)
            return var
        return self.items(typename, subnode, subinfo, str(length), None)

    def sequence(self, typename, subnode, subinfo) -> str:
        count = self.primitive("I", 4)
        self.flush()
        bad = self.const("bad_count", _bad_count)
        if subnode == _BASE and subinfo[0] != "string":
            _fmt, size = _primitive(typename, subinfo[0])
            self.emit(f"if p + {count} * {size} > n:")
            self.emit(f"    {bad}(data, p, {count})")
            if size > 4:
                k, r = self.state
                pad = (-r) % size
                if k >= size and pad:
                    self.emit(f"if {count}:")
                    self.emit(f"    p += {pad}")
                elif k < size:
                    self.emit(f"if {count}:")
                    self.emit("    p = ((p + 3) & -8) + 4")
            var = self.fresh("a")
            dtype = self.const("D", _DTYPES[subinfo[0]])
            self.emit(f"{var} = frombuffer(data, {dtype}, {count}, p)")
            self.emit(f"p += {count} * {size}")
            self.state = (min(size, 4), 0)
            return var
        minimum = 5 if subnode == _BASE else 1   # as rosbags' check_sequence
        self.emit(f"if p + {count} * {minimum} > n:")
        self.emit(f"    {bad}(data, p, {count})")
        return self.items(typename, subnode, subinfo, count, None)

    def items(self, typename, subnode, subinfo, count: str, _unused) -> str:
        var = self.fresh("l")
        self.emit(f"{var} = []")
        if subnode == _BASE:
            def body(g: _Decoder) -> None:
                value = g.string()
                g.emit(f"{var}.append({value})")
        elif subnode == _NAME:
            def body(g: _Decoder) -> None:
                value = g.message(subinfo)
                g.flush()
                g.emit(f"{var}.append({value})")
        else:
            raise UnsupportedType(f"{typename}: nested arrays")
        self.loop(f"for _ in range({count}):", body)
        return var


def _as_array(value: Any, dtype: np.dtype) -> np.ndarray:
    """A numeric array field set to something else after construction (list, bytes ...)."""
    if isinstance(value, (bytes, bytearray, memoryview)):
        return np.frombuffer(bytes(value), dtype=dtype)
    return np.asarray(value, dtype=dtype)


def _bad_string(data: bytes, pos: int, length: int) -> None:
    end = pos + length
    if length < 1 or end > len(data):
        raise CdrError(f"string of {length} bytes at byte {pos - 4} runs past the end ({len(data)} bytes)")
    raise CdrError(f"string at byte {pos - 4} has no NUL terminator")


def _bad_count(data: bytes, pos: int, count: int) -> None:
    raise CdrError(f"sequence of {count} elements at byte {pos - 8} does not fit in {len(data)} bytes")


def _trailing(typename: str, pos: int, size: int) -> None:
    raise CdrError(f"{size - pos} bytes left over after a complete {typename}")


def generated_source(typename: str, fielddefs: dict[str, Any], get_class: Callable[[str], type],
                     fallback: Callable[[Any], Any]) -> tuple[str, dict[str, Any]]:
    """Python source of ``encode(msg)`` and ``decode(data)`` for ``typename`` and the globals
    it needs.  Raises :class:`UnsupportedType`."""
    names: dict[str, Any] = {
        "PAD": _PADDING, "NUL": b"\x00", "ndarray": np.ndarray, "as_array": _as_array,
        "frombuffer": np.frombuffer, "fallback": fallback, "trailing": _trailing,
        "TYPENAME": typename,
    }
    counter = [0]
    enc = _Encoder(fielddefs, get_class, names, counter)
    enc.emit("out = bytearray(HEADER)")
    enc.message(typename, "msg", "")
    enc.flush()
    enc.emit("return bytes(out)")
    names["HEADER"] = b"\x00\x01\x00\x00"

    dec = _Decoder(fielddefs, get_class, names, counter)
    dec.emit("if type(data) is not bytes:")
    dec.emit("    data = bytes(data)")
    dec.emit("n = len(data)")
    dec.emit("if n < 4 or data[0] or data[1] != 1:")
    dec.emit("    return fallback(data)  # big endian or not CDR: rosbags decides")
    dec.emit("p = 4")
    result = dec.message(typename)
    dec.flush()
    dec.emit("if p + 3 < n:")
    dec.emit("    trailing(TYPENAME, p, n)")
    dec.emit(f"return {result}")

    source = "\n".join(["def encode(msg):", *enc.lines, "", "def decode(data):", *dec.lines, ""])
    return source, names


def compile_codec(typename: str, fielddefs: dict[str, Any], get_class: Callable[[str], type],
                  fallback: Callable[[Any], Any]) -> Codec:
    """Generate and compile the codec for ``typename``.  Raises :class:`UnsupportedType`.

    ``fielddefs`` maps type names to rosbags' ``(constants, fields)``; ``get_class`` gives
    the message class for a type name; ``fallback(data)`` decodes what the generated
    decoder does not (big-endian payloads)."""
    source, names = generated_source(typename, fielddefs, get_class, fallback)
    code = compile(source, f"<cdr {typename}>", "exec")
    exec(code, names)  # noqa: S102 - our own generated code
    return Codec(typename, names["encode"], names["decode"], source)
