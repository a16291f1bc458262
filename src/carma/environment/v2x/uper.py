"""A compact, strict UPER (ITU-T X.691 unaligned PER) codec compiled from an ASN.1 schema.

The schema is parsed by :func:`asn1tools.parse_files` (its public parse tree); this
module turns each type into a :class:`TypeNode` and then into a pair of closures
(encoder, decoder) that work on Python integers, which is several times faster than a
generic interpreter of the type tree.

Values use the project's JSON form (see ``docs`` in :mod:`carma.environment.v2x`):
SEQUENCE -> dict (absent optionals left out), SEQUENCE OF -> list, CHOICE -> dict with
one key, OCTET STRING -> uppercase hex, BIT STRING -> ``{"value": HEX, "length": N}``,
ENUMERATED -> name, INTEGER -> int, BOOLEAN -> bool, NULL -> None, IA5String -> str.
An open type whose id is in the id table is decoded into its content; otherwise it stays
an uppercase hex string.

Supported: INTEGER (constrained, semi-constrained, unconstrained, extensible),
BOOLEAN, NULL, ENUMERATED, BIT STRING, OCTET STRING, IA5String, SEQUENCE (OPTIONAL,
DEFAULT treated as OPTIONAL, extension additions), SEQUENCE OF, CHOICE (extension
alternatives) and open types (class field ``&Type``). Fragmented lengths (>= 16384
items) are rejected with a clear error.
"""

from __future__ import annotations

import binascii
import reprlib
from dataclasses import dataclass, field
from typing import Any, Callable

from carma.environment.v2x.errors import DecodeError, EncodeError, SchemaError

Encoder = Callable[["BitWriter", Any], None]
Decoder = Callable[["BitReader"], Any]

#: Open-type tables: table name -> {id: type name}.  ``region:<Owner>`` tables are keyed
#: by the type that holds the regional extension.
OpenTables = dict[str, dict[int, str]]


class BitWriter:
    """Accumulates bits MSB first in one Python integer."""

    __slots__ = ("acc", "nbits")

    def __init__(self) -> None:
        self.acc = 0
        self.nbits = 0

    def write(self, value: int, nbits: int) -> None:
        """Append the low ``nbits`` bits of ``value`` (caller guarantees the range)."""
        self.acc = (self.acc << nbits) | value
        self.nbits += nbits

    def write_bytes(self, data: bytes) -> None:
        """Append whole octets (not aligned: UPER never aligns)."""
        if data:
            n = len(data) * 8
            self.acc = (self.acc << n) | int.from_bytes(data, "big")
            self.nbits += n

    def to_bytes(self) -> bytes:
        """The bits padded with zeros to a whole number of octets (at least one)."""
        pad = (-self.nbits) % 8
        total = self.nbits + pad
        if total == 0:
            return b"\x00"
        return (self.acc << pad).to_bytes(total // 8, "big")


class BitReader:
    """Reads bits MSB first from ``data``; ``base`` is the offset of ``data`` in the frame."""

    __slots__ = ("big", "total", "pos", "base")

    def __init__(self, data: bytes, base: int = 0) -> None:
        self.big = int.from_bytes(data, "big")
        self.total = len(data) * 8
        self.pos = 0
        self.base = base

    def read(self, nbits: int) -> int:
        """Read ``nbits`` bits as an unsigned integer."""
        end = self.pos + nbits
        if end > self.total:
            raise DecodeError(
                f"frame ends after {self.total} bits, {nbits} more needed", self.base + self.pos
            )
        self.pos = end
        return (self.big >> (self.total - end)) & ((1 << nbits) - 1)

    def read_bytes(self, count: int) -> bytes:
        """Read ``count`` whole octets."""
        if count == 0:
            return b""
        return self.read(count * 8).to_bytes(count, "big")

    def offset(self) -> int:
        """The current absolute bit offset in the frame."""
        return self.base + self.pos


# ------------------------------------------------------------------ primitive helpers


def _bits_for(span: int) -> int:
    """Bits needed for a constrained whole number with ``span`` = ub - lb."""
    return span.bit_length()


def write_length(w: BitWriter, n: int) -> None:
    """Unconstrained length determinant (X.691 11.9.3.5..8, no fragmentation)."""
    if n < 128:
        w.write(n, 8)
    elif n < 16384:
        w.write(0x8000 | n, 16)
    else:
        raise EncodeError(f"length {n} needs fragmentation, which is not supported")


def read_length(r: BitReader) -> int:
    """Read an unconstrained length determinant."""
    first = r.read(8)
    if first < 128:
        return first
    if first < 192:
        return ((first & 0x3F) << 8) | r.read(8)
    raise DecodeError("fragmented length determinant is not supported", r.offset() - 8)


def write_small(w: BitWriter, n: int) -> None:
    """Normally small non-negative whole number (X.691 11.6)."""
    if n < 64:
        w.write(n, 7)
    else:
        w.write(1, 1)
        octets = max(1, (n.bit_length() + 7) // 8)
        write_length(w, octets)
        w.write(n, octets * 8)


def read_small(r: BitReader) -> int:
    """Read a normally small non-negative whole number."""
    if r.read(1) == 0:
        return r.read(6)
    octets = read_length(r)
    return r.read(octets * 8)


def _write_unconstrained_int(w: BitWriter, value: int) -> None:
    octets = max(1, (value.bit_length() + 8) // 8) if value >= 0 else max(1, ((~value).bit_length() + 8) // 8)
    write_length(w, octets)
    w.write(value & ((1 << (octets * 8)) - 1), octets * 8)


def _read_unconstrained_int(r: BitReader) -> int:
    octets = read_length(r)
    if octets == 0:
        raise DecodeError("integer with zero octets", r.offset())
    raw = r.read(octets * 8)
    if raw >> (octets * 8 - 1):
        raw -= 1 << (octets * 8)
    return raw


def _write_semi_int(w: BitWriter, offset_value: int) -> None:
    octets = max(1, (offset_value.bit_length() + 7) // 8)
    write_length(w, octets)
    w.write(offset_value, octets * 8)


def _read_semi_int(r: BitReader) -> int:
    octets = read_length(r)
    if octets == 0:
        raise DecodeError("integer with zero octets", r.offset())
    return r.read(octets * 8)


# ------------------------------------------------------------------ type nodes


@dataclass
class Member:
    """A SEQUENCE member or CHOICE alternative."""

    name: str
    node: "TypeNode"
    optional: bool = False


@dataclass
class TypeNode:
    """One resolved ASN.1 type with the constraints that PER encoding needs.

    ``kind`` is one of: integer, boolean, null, enumerated, bit_string, octet_string,
    ia5_string, sequence, sequence_of, choice, open.
    """

    kind: str
    name: str = ""
    lo: int | None = None  # value range (integer) or size range (strings, lists)
    hi: int | None = None
    ext: bool = False  # the constraint or the type is extensible
    names: list[str] = field(default_factory=list)  # enumerated root (sorted by value)
    ext_names: list[str] = field(default_factory=list)  # enumerated additions
    named_bits: dict[str, int] = field(default_factory=dict)
    members: list[Member] = field(default_factory=list)  # sequence root / choice root
    additions: list[Member] = field(default_factory=list)  # extension additions
    element: "TypeNode | None" = None  # sequence_of element
    table: str = ""  # open type: table name ("message", "partII", "region:<Owner>")
    id_member: str = ""  # open type: the sibling member whose value selects the type
    encode: Encoder | None = None
    decode: Decoder | None = None


class _Resolver:
    """Resolves names in the asn1tools parse tree into :class:`TypeNode` trees."""

    def __init__(self, parsed: dict[str, Any]) -> None:
        self.parsed = parsed
        self.types: dict[str, tuple[str, dict[str, Any]]] = {}
        self.classes: dict[str, dict[str, Any]] = {}
        for module_name, module in parsed.items():
            for type_name, spec in module.get("types", {}).items():
                self.types.setdefault(type_name, (module_name, spec))
            for class_name, spec in module.get("object-classes", {}).items():
                self.classes.setdefault(class_name, spec)
        self.cache: dict[tuple[str, str], TypeNode] = {}

    def lookup(self, name: str) -> dict[str, Any]:
        if "." in name and "&" not in name:
            name = name.split(".")[-1]
        if name not in self.types:
            raise SchemaError(f"type {name!r} is not defined in the schema")
        return self.types[name][1]

    def named(self, name: str, owner: str = "") -> TypeNode:
        """The node for a top-level type; regional holders get a node per owner."""
        regional = name in ("RegionalExtension", "RegionalList")
        key = (name, owner if regional else "")
        if key in self.cache:
            return self.cache[key]
        spec = self.lookup(name)
        node = TypeNode(kind="pending", name=name)
        self.cache[key] = node
        built = self.build(spec, owner if regional else name, name)
        node.__dict__.update(built.__dict__)
        node.name = name
        return node

    def build(self, spec: dict[str, Any], owner: str, name: str = "") -> TypeNode:
        """Build a node from an inline spec; ``owner`` names the enclosing top-level type."""
        kind = spec["type"]
        if "&" in kind:
            return self._class_field(kind, owner)
        builder = _BUILDERS.get(kind)
        if builder is None:
            if kind in self.types or "." in kind:
                base = self.named(kind.split(".")[-1], owner)
                return _restrict(base, spec)
            raise SchemaError(f"ASN.1 type {kind!r} ({name or owner}) is not supported by the UPER compiler")
        return builder(self, spec, owner, name)

    def _class_field(self, kind: str, owner: str) -> TypeNode:
        class_name, field_name = kind.split(".&", 1)
        class_name = class_name.split(".")[-1]
        cls = self.classes.get(class_name)
        if cls is None:
            raise SchemaError(f"object class {class_name!r} is not defined")
        for member in cls["members"]:
            if member["name"] == "&" + field_name:
                if member["type"] == "OpenType":
                    return TypeNode(kind="open", name=kind)
                return self.build({"type": member["type"]}, owner)
        raise SchemaError(f"object class {class_name!r} has no field &{field_name}")


def _restrict(base: TypeNode, spec: dict[str, Any]) -> TypeNode:
    """Apply a member-level constraint (value range or SIZE) to a referenced type."""
    rng = spec.get("restricted-to")
    size = spec.get("size")
    if not rng and not size:
        return base
    node = TypeNode(**{k: v for k, v in base.__dict__.items() if k not in ("encode", "decode")})
    if rng and node.kind == "integer":
        node.lo, node.hi, node.ext = _range(rng)
    if size and node.kind in ("bit_string", "octet_string", "ia5_string", "sequence_of"):
        node.lo, node.hi, node.ext = _size(size)
    return node


def _range(rng: list[Any] | None) -> tuple[int | None, int | None, bool]:
    if not rng:
        return None, None, False
    ext = None in rng
    items = [r for r in rng if r is not None]
    if len(items) != 1:
        raise SchemaError(f"integer constraint {rng!r} is not supported")
    item = items[0]
    if isinstance(item, tuple):
        lo, hi = item
    else:
        lo = hi = item
    lo = None if lo == "MIN" else lo
    hi = None if hi == "MAX" else hi
    if (lo is not None and not isinstance(lo, int)) or (hi is not None and not isinstance(hi, int)):
        raise SchemaError(f"integer constraint {rng!r} uses a value reference; not supported")
    return lo, hi, ext


def _size(size: list[Any] | None) -> tuple[int | None, int | None, bool]:
    if not size:
        return None, None, False
    ext = None in size
    items = [s for s in size if s is not None]
    if len(items) != 1:
        raise SchemaError(f"SIZE constraint {size!r} is not supported")
    item = items[0]
    lo, hi = item if isinstance(item, tuple) else (item, item)
    hi = None if hi == "MAX" else hi
    if not isinstance(lo, int) or (hi is not None and not isinstance(hi, int)):
        raise SchemaError(f"SIZE constraint {size!r} uses a value reference; not supported")
    return lo, hi, ext


def _b_integer(res: _Resolver, spec: dict[str, Any], owner: str, name: str) -> TypeNode:
    lo, hi, ext = _range(spec.get("restricted-to"))
    return TypeNode(kind="integer", lo=lo, hi=hi, ext=ext)


def _b_boolean(res: _Resolver, spec: dict[str, Any], owner: str, name: str) -> TypeNode:
    return TypeNode(kind="boolean")


def _b_null(res: _Resolver, spec: dict[str, Any], owner: str, name: str) -> TypeNode:
    return TypeNode(kind="null")


def _b_enumerated(res: _Resolver, spec: dict[str, Any], owner: str, name: str) -> TypeNode:
    values = spec["values"]
    ext = None in values
    cut = values.index(None) if ext else len(values)
    root = values[:cut]
    # Items without an explicit number take the smallest free numbers in order.
    used = {v for _, v in root if v is not None}
    numbered: list[tuple[str, int]] = []
    nxt = 0
    for item_name, number in root:
        if number is None:
            while nxt in used:
                nxt += 1
            number = nxt
            used.add(number)
        numbered.append((item_name, number))
    numbered.sort(key=lambda item: item[1])
    additions = [v[0] for v in values[cut + 1:] if v is not None]
    return TypeNode(kind="enumerated", names=[n for n, _ in numbered], ext=ext, ext_names=additions)


def _b_bit_string(res: _Resolver, spec: dict[str, Any], owner: str, name: str) -> TypeNode:
    lo, hi, ext = _size(spec.get("size"))
    named = {bit_name: int(pos) for bit_name, pos in spec.get("named-bits", [])}
    return TypeNode(kind="bit_string", lo=lo, hi=hi, ext=ext, named_bits=named)


def _b_octet_string(res: _Resolver, spec: dict[str, Any], owner: str, name: str) -> TypeNode:
    lo, hi, ext = _size(spec.get("size"))
    return TypeNode(kind="octet_string", lo=lo, hi=hi, ext=ext)


def _b_ia5(res: _Resolver, spec: dict[str, Any], owner: str, name: str) -> TypeNode:
    if spec.get("from"):
        raise SchemaError("IA5String with a permitted-alphabet constraint is not supported")
    lo, hi, ext = _size(spec.get("size"))
    return TypeNode(kind="ia5_string", lo=lo, hi=hi, ext=ext)


def _member_node(res: _Resolver, spec: dict[str, Any], owner: str) -> TypeNode:
    return res.build(spec, owner)


def _b_sequence(res: _Resolver, spec: dict[str, Any], owner: str, name: str) -> TypeNode:
    node = TypeNode(kind="sequence")
    target = node.members
    previous = ""
    for member in spec["members"]:
        if member is None:
            node.ext = True
            target = node.additions
            continue
        if member.get("type") == "EXTENSION_GROUP" or "members" in member and member.get("name") is None:
            raise SchemaError(f"extension addition groups in {name or owner} are not supported")
        child = _member_node(res, member, owner)
        if child.kind == "open":
            child = TypeNode(**{k: v for k, v in child.__dict__.items()})
            child.id_member = previous
            child.table = _open_table(member["name"], owner)
        optional = bool(member.get("optional")) or "default" in member
        target.append(Member(member["name"], child, optional))
        previous = member["name"]
    return node


def _open_table(member_name: str, owner: str) -> str:
    if member_name == "regExtValue":
        return f"region:{owner}"
    if member_name == "partII-Value":
        return "partII"
    if member_name == "value":
        return "message"
    return f"open:{member_name}"


def _b_sequence_of(res: _Resolver, spec: dict[str, Any], owner: str, name: str) -> TypeNode:
    lo, hi, ext = _size(spec.get("size"))
    element = _member_node(res, spec["element"], owner)
    return TypeNode(kind="sequence_of", lo=lo, hi=hi, ext=ext, element=element)


def _b_choice(res: _Resolver, spec: dict[str, Any], owner: str, name: str) -> TypeNode:
    node = TypeNode(kind="choice")
    target = node.members
    for member in spec["members"]:
        if member is None:
            node.ext = True
            target = node.additions
            continue
        target.append(Member(member["name"], _member_node(res, member, owner)))
    return node


_BUILDERS: dict[str, Callable[[_Resolver, dict[str, Any], str, str], TypeNode]] = {
    "INTEGER": _b_integer,
    "BOOLEAN": _b_boolean,
    "NULL": _b_null,
    "ENUMERATED": _b_enumerated,
    "BIT STRING": _b_bit_string,
    "OCTET STRING": _b_octet_string,
    "IA5String": _b_ia5,
    "SEQUENCE": _b_sequence,
    "SEQUENCE OF": _b_sequence_of,
    "CHOICE": _b_choice,
}


# ------------------------------------------------------------------ code generation


class _Compiler:
    """Attaches encode/decode closures to every node of a tree (memoised per node)."""

    def __init__(self, tables: OpenTables, named: Callable[[str], TypeNode]) -> None:
        self.tables = tables
        self.named = named
        self.done: set[int] = set()

    def compile(self, node: TypeNode) -> TypeNode:
        if id(node) in self.done:
            return node
        self.done.add(id(node))
        getattr(self, "_c_" + node.kind)(node)
        return node

    # -- scalars

    def _c_integer(self, node: TypeNode) -> None:
        lo, hi, ext = node.lo, node.hi, node.ext
        if lo is not None and hi is not None:
            nbits = _bits_for(hi - lo)

            def enc_root(w: BitWriter, v: Any) -> None:
                w.acc = (w.acc << nbits) | (v - lo)
                w.nbits += nbits

            exact = (1 << nbits) - 1 == hi - lo

            def dec_root(r: BitReader) -> int:
                v = r.read(nbits) + lo
                if not exact and v > hi:
                    raise DecodeError(f"{v} is outside {lo}..{hi}", r.offset() - nbits)
                return v

            if not ext:

                def enc(w: BitWriter, v: Any) -> None:
                    if type(v) is not int:
                        _bad_type(v, "an integer")
                    if v < lo or v > hi:
                        raise EncodeError(f"{v} is outside {lo}..{hi}")
                    w.acc = (w.acc << nbits) | (v - lo)
                    w.nbits += nbits

                node.encode, node.decode = enc, dec_root
                return

            def enc_ext(w: BitWriter, v: Any) -> None:
                if type(v) is not int:
                    _bad_type(v, "an integer")
                if lo <= v <= hi:
                    w.write(0, 1)
                    enc_root(w, v)
                else:
                    w.write(1, 1)
                    _write_unconstrained_int(w, v)

            def dec_ext(r: BitReader) -> int:
                if r.read(1):
                    return _read_unconstrained_int(r)
                return dec_root(r)

            node.encode, node.decode = enc_ext, dec_ext
            return
        if lo is not None:

            def enc_semi(w: BitWriter, v: Any) -> None:
                if type(v) is not int:
                    _bad_type(v, "an integer")
                if v < lo:
                    raise EncodeError(f"{v} is below the minimum {lo}")
                if ext:
                    w.write(0, 1)
                _write_semi_int(w, v - lo)

            def dec_semi(r: BitReader) -> int:
                if ext and r.read(1):
                    return _read_unconstrained_int(r)
                return _read_semi_int(r) + lo

            node.encode, node.decode = enc_semi, dec_semi
            return

        def enc_unc(w: BitWriter, v: Any) -> None:
            if type(v) is not int:
                _bad_type(v, "an integer")
            if ext:
                w.write(0, 1)
            _write_unconstrained_int(w, v)

        def dec_unc(r: BitReader) -> int:
            if ext:
                r.read(1)
            return _read_unconstrained_int(r)

        node.encode, node.decode = enc_unc, dec_unc

    def _c_boolean(self, node: TypeNode) -> None:
        def enc(w: BitWriter, v: Any) -> None:
            if type(v) is not bool:
                _bad_type(v, "true or false")
            w.acc = (w.acc << 1) | v
            w.nbits += 1

        def dec(r: BitReader) -> bool:
            return r.read(1) == 1

        node.encode, node.decode = enc, dec

    def _c_null(self, node: TypeNode) -> None:
        def enc(w: BitWriter, v: Any) -> None:
            if v is not None:
                _bad_type(v, "null")

        def dec(r: BitReader) -> None:
            return None

        node.encode, node.decode = enc, dec

    def _c_enumerated(self, node: TypeNode) -> None:
        names = node.names
        index = {n: i for i, n in enumerate(names)}
        ext_index = {n: i for i, n in enumerate(node.ext_names)}
        ext_names = node.ext_names
        nbits = _bits_for(len(names) - 1) if names else 0
        count = len(names)
        ext = node.ext

        def enc(w: BitWriter, v: Any) -> None:
            i = index.get(v) if type(v) is str else None
            if i is not None:
                if ext:
                    w.write(0, 1)
                w.acc = (w.acc << nbits) | i
                w.nbits += nbits
                return
            j = ext_index.get(v) if type(v) is str else None
            if j is None and ext:
                j = unknown_index(v)
            if j is None:
                more = ", or '...N' for the N-th unknown extension value" if ext else ""
                raise EncodeError(f"{short_repr(v)} is not one of {', '.join(names + ext_names)}{more}")
            w.write(1, 1)
            write_small(w, j)

        def dec(r: BitReader) -> str:
            if ext and r.read(1):
                j = read_small(r)
                if j >= len(ext_names):
                    return f"...{j}"  # a value added by a newer edition: kept so it re-encodes
                return ext_names[j]
            at = r.offset()
            i = r.read(nbits)
            if i >= count:
                raise DecodeError(f"enumeration index {i} is out of range 0..{count - 1}", at)
            return names[i]

        node.encode, node.decode = enc, dec

    # -- strings

    def _size_codec(self, node: TypeNode, what: str) -> tuple[Callable[[BitWriter, int], None], Callable[[BitReader], int]]:
        """Encoder/decoder of the length of a sized type (string or list)."""
        lo = node.lo if node.lo is not None else 0
        hi = node.hi
        ext = node.ext
        if hi is not None and hi < 65536:
            nbits = _bits_for(hi - lo)

            def enc_len(w: BitWriter, n: int) -> None:
                if lo <= n <= hi:
                    if ext:
                        w.write(0, 1)
                    if nbits:
                        w.acc = (w.acc << nbits) | (n - lo)
                        w.nbits += nbits
                    return
                if not ext:
                    bound = f"{lo}" if lo == hi else f"{lo}..{hi}"
                    raise EncodeError(f"{what} {n} is outside SIZE({bound})")
                w.write(1, 1)
                write_length(w, n)

            exact_len = (1 << nbits) - 1 == hi - lo

            def dec_len(r: BitReader) -> int:
                if ext and r.read(1):
                    return read_length(r)
                if not nbits:
                    return lo
                n = r.read(nbits) + lo
                if not exact_len and n > hi:
                    raise DecodeError(f"{what} {n} is outside SIZE({lo}..{hi})", r.offset() - nbits)
                return n

            return enc_len, dec_len

        def enc_len_u(w: BitWriter, n: int) -> None:
            if n < lo:
                raise EncodeError(f"{what} {n} is below the minimum {lo}")
            if ext:
                w.write(0, 1)
            write_length(w, n)

        def dec_len_u(r: BitReader) -> int:
            if ext:
                r.read(1)
            return read_length(r)

        return enc_len_u, dec_len_u

    def _c_octet_string(self, node: TypeNode) -> None:
        enc_len, dec_len = self._size_codec(node, "length")

        def enc(w: BitWriter, v: Any) -> None:
            data = _hex_bytes(v)
            enc_len(w, len(data))
            w.write_bytes(data)

        def dec(r: BitReader) -> str:
            n = dec_len(r)
            return r.read_bytes(n).hex().upper()

        node.encode, node.decode = enc, dec

    def _c_ia5_string(self, node: TypeNode) -> None:
        enc_len, dec_len = self._size_codec(node, "length")

        def enc(w: BitWriter, v: Any) -> None:
            if type(v) is not str:
                _bad_type(v, "a string")
            enc_len(w, len(v))
            acc = w.acc
            for ch in v:
                code = ord(ch)
                if code > 127:
                    raise EncodeError(f"character {ch!r} is not IA5 (7-bit ASCII)")
                acc = (acc << 7) | code
            w.acc = acc
            w.nbits += 7 * len(v)

        def dec(r: BitReader) -> str:
            n = dec_len(r)
            if n == 0:
                return ""
            raw = r.read(7 * n)
            return "".join(chr((raw >> (7 * (n - 1 - i))) & 0x7F) for i in range(n))

        node.encode, node.decode = enc, dec

    def _c_bit_string(self, node: TypeNode) -> None:
        enc_len, dec_len = self._size_codec(node, "bit length")
        named = node.named_bits
        fixed = node.lo if (node.lo is not None and node.lo == node.hi) else None
        root_lo = node.lo if node.lo is not None else 0
        root_hi = node.hi
        ext = node.ext

        def enc(w: BitWriter, v: Any) -> None:
            value, length, extended = _bit_value(v, named, fixed, root_lo)
            if extended and ext and (root_hi is None or root_lo <= length <= root_hi):
                w.write(1, 1)
                write_length(w, length)
            else:
                enc_len(w, length)
            w.write(value, length)

        def dec(r: BitReader) -> dict[str, Any]:
            extended = False
            if ext:
                extended = r.read(1) == 1
                length = read_length(r) if extended else (dec_len_root(r))
            else:
                length = dec_len(r)
            value = r.read(length)
            nbytes = (length + 7) // 8
            text = (value << (nbytes * 8 - length)).to_bytes(nbytes, "big").hex().upper() if nbytes else ""
            out: dict[str, Any] = {"value": text, "length": length}
            if extended and root_hi is not None and root_lo <= length <= root_hi:
                out["extended"] = True
            return out

        if ext:
            root_only = TypeNode(kind="bit_string", lo=node.lo, hi=node.hi, ext=False)
            _, dec_len_root = self._size_codec(root_only, "bit length")
        node.encode, node.decode = enc, dec

    # -- constructed

    def _c_sequence(self, node: TypeNode) -> None:
        # Compile children first; a recursive reference is reached through a thunk so
        # that its closures exist by the time it is called.
        members = [(m.name, self.compile(m.node), m.optional) for m in node.members]
        additions = [(m.name, self.compile(m.node)) for m in node.additions]
        names = frozenset(m.name for m in node.members) | frozenset(m.name for m in node.additions)
        add_names = [name for name, _ in additions]
        ext = node.ext
        optional_names = [name for name, _, opt in members if opt]
        n_opt = len(optional_names)
        env: dict[str, Any] = {
            "DecodeError": DecodeError,
            "EncodeError": EncodeError,
            "_bad_type": _bad_type,
            "_short": _short,
            "_range_dec": _range_dec,
            "_range_enc": _range_enc,
            "_enum_enc": _enum_enc,
            "_enum_dec": _enum_dec,
            "_unknown_field": _unknown_field,
            "_extra_additions": _extra_additions,
            "NAMES": names,
            "N_ADD": len(node.additions),
        }

        n_add = len(additions)

        def enc_additions(w: BitWriter, v: dict[str, Any], extra: dict[int, bytes] | None) -> None:
            count = _last_present(add_names, v) + 1
            if extra:
                count = max(count, max(extra) + 1)
            write_small(w, count - 1)
            for i in range(count):
                w.write(1 if (i < n_add and add_names[i] in v) or (extra and i in extra) else 0, 1)
            for i in range(count):
                if i < n_add and add_names[i] in v:
                    name, child = additions[i]
                    inner = BitWriter()
                    try:
                        child.encode(inner, v[name])  # type: ignore[misc]
                    except EncodeError as exc:
                        exc.path.insert(0, name)
                        raise
                    data = inner.to_bytes()
                elif extra and i in extra:
                    data = extra[i]  # an addition this schema does not know, as received
                else:
                    continue
                write_length(w, len(data))
                w.write_bytes(data)

        def dec_additions(r: BitReader, out: dict[str, Any]) -> None:
            count = read_small(r) + 1
            present = r.read(count)
            for i in range(count):
                if not (present >> (count - 1 - i)) & 1:
                    continue
                length = read_length(r)
                start = r.offset()
                data = r.read_bytes(length)
                if i < n_add:
                    name, child = additions[i]
                    try:
                        out[name] = child.decode(BitReader(data, start))  # type: ignore[misc]
                    except DecodeError as exc:
                        exc.path.insert(0, name)
                        raise
                else:  # added by a newer edition: keep its octets so re-encoding preserves it
                    out[f"...{i}"] = data.hex().upper()

        env["_enc_additions"] = enc_additions
        env["_dec_additions"] = dec_additions
        env["ADD_NAMES"] = tuple(add_names)

        enc_lines = [
            "def enc(w, v):",
            "    if type(v) is not dict:",
            "        _bad_type(v, 'an object')",
            "    xa = None",
            "    if not NAMES.issuperset(v):",
            "        xa = _extra_additions(v, NAMES, N_ADD)" if ext else "        _unknown_field(v, NAMES)",
            "    m = None",
            "    try:",
            "        acc = w.acc",
            "        nb = w.nbits",
        ]
        dec_lines = [
            "def dec(r):",
            "    big = r.big",
            "    total = r.total",
            "    pos = r.pos",
            "    m = None",
            "    out = {}",
            "    try:",
        ]
        if ext:
            if add_names:
                enc_lines.append("        pa = bool(xa) or any(k in v for k in ADD_NAMES)")
            else:
                enc_lines.append("        pa = bool(xa)")
            enc_lines += ["        acc = (acc << 1) | pa", "        nb += 1"]
            dec_lines += [
                "        e = pos + 1",
                "        if e > total: _short(r, pos, 1)",
                "        xb = (big >> (total - e)) & 1",
                "        pos = e",
            ]
        if n_opt:
            terms = " | ".join(f"(({name!r} in v) << {n_opt - 1 - k})" for k, name in enumerate(optional_names))
            enc_lines += [f"        acc = (acc << {n_opt}) | {terms}", f"        nb += {n_opt}"]
            dec_lines += [
                f"        e = pos + {n_opt}",
                f"        if e > total: _short(r, pos, {n_opt})",
                f"        bm = (big >> (total - e)) & {(1 << n_opt) - 1}",
                "        pos = e",
            ]
        opt_k = 0
        for i, (name, child, opt) in enumerate(members):
            key = repr(name)
            ind = "        "
            if opt:
                bit = 1 << (n_opt - 1 - opt_k)
                opt_k += 1
                enc_lines += [f"{ind}if {key} in v:", f"{ind}    m = {key}", f"{ind}    x = v[{key}]"]
                dec_lines += [f"{ind}if bm & {bit}:", f"{ind}    m = {key}"]
                ind += "    "
            else:
                enc_lines += [
                    f"{ind}m = {key}",
                    f"{ind}if {key} not in v: raise EncodeError('missing mandatory field')",
                    f"{ind}x = v[{key}]",
                ]
                dec_lines += [f"{ind}m = {key}"]
            self._emit_member(i, child, env, enc_lines, dec_lines, ind, key)
        enc_lines += ["        w.acc = acc", "        w.nbits = nb"]
        if ext:
            enc_lines += ["        if pa:", "            m = None", "            _enc_additions(w, v, xa)"]
        enc_lines += [
            "    except EncodeError as exc:",
            "        if m is not None: exc.path.insert(0, m)",
            "        raise",
        ]
        dec_lines.append("        r.pos = pos")
        if ext:
            dec_lines += ["        if xb:", "            m = None", "            _dec_additions(r, out)"]
        dec_lines += [
            "    except DecodeError as exc:",
            "        if m is not None: exc.path.insert(0, m)",
            "        raise",
            "    return out",
        ]
        exec(compile("\n".join(enc_lines) + "\n" + "\n".join(dec_lines) + "\n", f"<uper {node.name or 'SEQUENCE'}>", "exec"), env)  # noqa: S102 - generated from the schema tree, no external input
        node.encode, node.decode = env["enc"], env["dec"]

    def _emit_member(
        self, i: int, child: TypeNode, env: dict[str, Any], enc: list[str], dec: list[str], ind: str, key: str
    ) -> None:
        """Append the encode/decode statements of one member (inline for small scalars)."""
        kind = child.kind
        if kind == "integer" and not child.ext and child.lo is not None and child.hi is not None:
            lo, hi = child.lo, child.hi
            n = _bits_for(hi - lo)
            enc += [
                f"{ind}if type(x) is not int: _bad_type(x, 'an integer')",
                f"{ind}if x < {lo} or x > {hi}: _range_enc(x, {lo}, {hi})",
            ]
            if n:
                enc += [f"{ind}acc = (acc << {n}) | (x - {lo})", f"{ind}nb += {n}"]
                dec += [
                    f"{ind}e = pos + {n}",
                    f"{ind}if e > total: _short(r, pos, {n})",
                    f"{ind}x = ((big >> (total - e)) & {(1 << n) - 1}) + {lo}",
                ]
                if (1 << n) - 1 != hi - lo:
                    dec.append(f"{ind}if x > {hi}: _range_dec(r, pos, x, {lo}, {hi})")
                dec += [f"{ind}pos = e", f"{ind}out[{key}] = x"]
            else:
                dec.append(f"{ind}out[{key}] = {lo}")
            return
        if kind == "boolean":
            enc += [
                f"{ind}if type(x) is not bool: _bad_type(x, 'true or false')",
                f"{ind}acc = (acc << 1) | x",
                f"{ind}nb += 1",
            ]
            dec += [
                f"{ind}e = pos + 1",
                f"{ind}if e > total: _short(r, pos, 1)",
                f"{ind}out[{key}] = ((big >> (total - e)) & 1) == 1",
                f"{ind}pos = e",
            ]
            return
        if kind == "enumerated" and not child.ext and child.names:
            n = _bits_for(len(child.names) - 1)
            env[f"IDX{i}"] = {name: k for k, name in enumerate(child.names)}
            env[f"ENUM{i}"] = tuple(child.names)
            enc += [
                f"{ind}k = IDX{i}.get(x) if type(x) is str else None",
                f"{ind}if k is None: _enum_enc(x, ENUM{i})",
                f"{ind}acc = (acc << {n}) | k",
                f"{ind}nb += {n}",
            ]
            dec += [
                f"{ind}e = pos + {n}",
                f"{ind}if e > total: _short(r, pos, {n})",
                f"{ind}k = (big >> (total - e)) & {(1 << n) - 1}",
            ]
            if (1 << n) != len(child.names):
                dec.append(f"{ind}if k >= {len(child.names)}: _enum_dec(r, pos, k, {len(child.names)})")
            dec += [f"{ind}pos = e", f"{ind}out[{key}] = ENUM{i}[k]"]
            return
        env[f"E{i}"] = (lambda c: lambda w, x: c.encode(w, x))(child) if child.encode is None else child.encode
        env[f"D{i}"] = (lambda c: lambda r: c.decode(r))(child) if child.decode is None else child.decode
        if kind == "open":
            env[f"E{i}"] = self._open_encoder(child)
            env[f"D{i}"] = self._open_decoder(child)
            enc += [f"{ind}w.acc = acc", f"{ind}w.nbits = nb", f"{ind}E{i}(w, x, v)", f"{ind}acc = w.acc", f"{ind}nb = w.nbits"]
            dec += [f"{ind}r.pos = pos", f"{ind}out[{key}] = D{i}(r, out)", f"{ind}pos = r.pos"]
            return
        enc += [f"{ind}w.acc = acc", f"{ind}w.nbits = nb", f"{ind}E{i}(w, x)", f"{ind}acc = w.acc", f"{ind}nb = w.nbits"]
        dec += [f"{ind}r.pos = pos", f"{ind}out[{key}] = D{i}(r)", f"{ind}pos = r.pos"]

    def _c_sequence_of(self, node: TypeNode) -> None:
        element = self.compile(node.element)  # type: ignore[arg-type]
        enc_len, dec_len = self._size_codec(node, "number of elements")
        enc_el, dec_el = element.encode, element.decode

        def enc(w: BitWriter, v: Any) -> None:
            if type(v) is not list and type(v) is not tuple:
                _bad_type(v, "a list")
            enc_len(w, len(v))
            for i, item in enumerate(v):
                try:
                    enc_el(w, item)
                except EncodeError as exc:
                    exc.path.insert(0, f"[{i}]")
                    raise

        def dec(r: BitReader) -> list[Any]:
            n = dec_len(r)
            out = []
            for i in range(n):
                try:
                    out.append(dec_el(r))
                except DecodeError as exc:
                    exc.path.insert(0, f"[{i}]")
                    raise
            return out

        node.encode, node.decode = enc, dec

    def _c_choice(self, node: TypeNode) -> None:
        root = [(m.name, self.compile(m.node)) for m in node.members]
        adds = [(m.name, self.compile(m.node)) for m in node.additions]
        index = {name: (i, child) for i, (name, child) in enumerate(root)}
        add_index = {name: (i, child) for i, (name, child) in enumerate(adds)}
        nbits = _bits_for(len(root) - 1) if root else 0
        ext = node.ext
        alternatives = ", ".join(name for name, _ in root + adds)

        head_bits = nbits + 1 if ext else nbits

        def enc(w: BitWriter, v: Any) -> None:
            if type(v) is not dict or len(v) != 1:
                raise EncodeError(f"a CHOICE needs an object with exactly one of: {alternatives}")
            for name, value in v.items():
                pass
            hit = index.get(name)
            if hit is not None:
                w.acc = (w.acc << head_bits) | hit[0]
                w.nbits += head_bits
                try:
                    hit[1].encode(w, value)
                except EncodeError as exc:
                    exc.path.insert(0, name)
                    raise
                return
            if not ext:
                raise EncodeError(f"{name!r} is not one of: {alternatives}")
            add = add_index.get(name)
            if add is not None:
                j, child = add
                inner = BitWriter()
                try:
                    child.encode(inner, value)
                except EncodeError as exc:
                    exc.path.insert(0, name)
                    raise
                data = inner.to_bytes()
            elif name.startswith("...") and name[3:].isdigit():
                j = int(name[3:])
                data = _hex_bytes(value)
            else:
                raise EncodeError(f"{name!r} is not one of: {alternatives}")
            w.write(1, 1)
            write_small(w, j)
            write_length(w, len(data))
            w.write_bytes(data)

        mask = (1 << nbits) - 1
        count = len(root)

        def dec(r: BitReader) -> dict[str, Any]:
            if ext and r.read(1):
                j = read_small(r)
                length = read_length(r)
                start = r.offset()
                data = r.read_bytes(length)
                if j < len(adds):
                    name, child = adds[j]
                    try:
                        return {name: child.decode(BitReader(data, start))}
                    except DecodeError as exc:
                        exc.path.insert(0, name)
                        raise
                return {f"...{j}": data.hex().upper()}
            pos = r.pos
            end = pos + nbits
            if end > r.total:
                _short(r, pos, nbits)
            r.pos = end
            i = (r.big >> (r.total - end)) & mask
            if i >= count:
                raise DecodeError(f"CHOICE index {i} is out of range 0..{count - 1}", r.base + pos)
            name, child = root[i]
            try:
                return {name: child.decode(r)}
            except DecodeError as exc:
                exc.path.insert(0, name)
                raise

        node.encode, node.decode = enc, dec

    def _c_open(self, node: TypeNode) -> None:
        # Open types are handled by the enclosing SEQUENCE (they need the id member);
        # alone they carry raw octets as hex.
        def enc(w: BitWriter, v: Any) -> None:
            data = _hex_bytes(v)
            write_length(w, len(data))
            w.write_bytes(data)

        def dec(r: BitReader) -> str:
            return r.read_bytes(read_length(r)).hex().upper()

        node.encode, node.decode = enc, dec

    def _table_node(self, table: str, key: Any) -> TypeNode | None:
        type_name = self.tables.get(table, {}).get(key) if type(key) is int else None
        if type_name is None:
            return None
        return self.compile(self.named(type_name))

    def _open_encoder(self, node: TypeNode) -> Callable[[BitWriter, Any, dict[str, Any]], None]:
        table, id_member = node.table, node.id_member
        cache: dict[int, TypeNode | None] = {}

        def enc(w: BitWriter, v: Any, siblings: dict[str, Any]) -> None:
            key = siblings.get(id_member)
            if key not in cache:
                cache[key] = self._table_node(table, key)
            child = cache[key]
            if type(v) is str or isinstance(v, (bytes, bytearray)):
                data = _hex_bytes(v)
                if child is not None:  # raw content of a known type: it must be one
                    _check_content(child, data, id_member, key)
            else:
                if child is None:
                    raise EncodeError(
                        f"no type is known for {id_member} {key!r}; give the content as a hex string"
                    )
                inner = BitWriter()
                child.encode(inner, v)
                data = inner.to_bytes()
            write_length(w, len(data))
            w.write_bytes(data)

        return enc

    def _open_decoder(self, node: TypeNode) -> Callable[[BitReader, dict[str, Any]], Any]:
        table, id_member = node.table, node.id_member
        cache: dict[int, TypeNode | None] = {}

        def dec(r: BitReader, siblings: dict[str, Any]) -> Any:
            length = read_length(r)
            start = r.offset()
            data = r.read_bytes(length)
            key = siblings.get(id_member)
            if key not in cache:
                cache[key] = self._table_node(table, key)
            child = cache[key]
            if child is None:
                return data.hex().upper()
            inner = BitReader(data, start)
            value = child.decode(inner)
            if inner.total - inner.pos >= 8:
                raise DecodeError(
                    f"{(inner.total - inner.pos) // 8} unused octets after the content", start + inner.pos
                )
            return value

        return dec


def _check_content(child: TypeNode, data: bytes, id_member: str, key: Any) -> None:
    """Raise EncodeError unless ``data`` is exactly one encoded value of ``child``'s type."""
    reader = BitReader(data)
    try:
        child.decode(reader)  # type: ignore[misc]
    except DecodeError as exc:
        raise EncodeError(f"hex content is not a valid {child.name or 'value'} for {id_member} {key}: "
                          f"{exc.path_text()}: {exc.reason} (at bit {exc.bit_offset})") from exc
    except (ValueError, IndexError, KeyError, TypeError, OverflowError) as exc:
        raise EncodeError(f"hex content is not a valid {child.name or 'value'} for {id_member} {key}") from exc
    if reader.total - reader.pos >= 8:
        raise EncodeError(f"hex content of {id_member} {key} has {(reader.total - reader.pos) // 8} octets "
                          f"after the end of the {child.name or 'value'}")


def _short(r: BitReader, pos: int, nbits: int) -> None:
    raise DecodeError(f"frame ends after {r.total} bits, {nbits} more needed", r.base + pos)


def _range_dec(r: BitReader, pos: int, v: int, lo: int, hi: int) -> None:
    raise DecodeError(f"{v} is outside {lo}..{hi}", r.base + pos)


def _range_enc(v: int, lo: int, hi: int) -> None:
    raise EncodeError(f"{v} is outside {lo}..{hi}")


def _enum_enc(v: Any, names: tuple[str, ...]) -> None:
    raise EncodeError(f"{short_repr(v)} is not one of {', '.join(names)}")


def _enum_dec(r: BitReader, pos: int, k: int, count: int) -> None:
    raise DecodeError(f"enumeration index {k} is out of range 0..{count - 1}", r.base + pos)


def _unknown_field(v: dict[str, Any], names: frozenset[str]) -> None:
    unknown = sorted(k for k in v if k not in names)
    raise EncodeError(f"unknown field {unknown[0]!r}" if len(unknown) == 1 else f"unknown fields {unknown}")


def _last_present(names: list[str], v: dict[str, Any]) -> int:
    last = -1
    for i, name in enumerate(names):
        if name in v:
            last = i
    return last


_SHORT = reprlib.Repr()
_SHORT.maxlevel = 3
_SHORT.maxstring = 40
_SHORT.maxother = 40


def short_repr(v: Any) -> str:
    """A bounded repr for error messages (never recurses into deep values)."""
    return _SHORT.repr(v)[:60]


def unknown_index(key: Any) -> int | None:
    """N for the name ``"...N"`` of an unknown extension (addition, alternative or value)."""
    if type(key) is str and key.startswith("...") and key[3:].isdigit() and len(key) < 12:
        return int(key[3:])
    return None


def _extra_additions(v: dict[str, Any], names: frozenset[str], known: int) -> dict[int, bytes]:
    """The unknown extension additions (``"...N": HEX``) of a SEQUENCE value, by index."""
    extra: dict[int, bytes] = {}
    for key in v:
        if key in names:
            continue
        n = unknown_index(key)
        if n is None:
            _unknown_field(v, names | {k for k in v if unknown_index(k) is not None})
        if n < known:
            raise EncodeError(f"{key!r} is a known extension addition; give it by its field name")
        try:
            extra[n] = _hex_bytes(v[key])
        except EncodeError as exc:
            exc.path.insert(0, key)
            raise
    return extra


def _bad_type(v: Any, wanted: str) -> None:
    raise EncodeError(f"expected {wanted}, got {type(v).__name__} {short_repr(v)}")


def _hex_bytes(v: Any) -> bytes:
    if isinstance(v, (bytes, bytearray)):
        return bytes(v)
    if type(v) is not str:
        _bad_type(v, "a hex string")
    try:
        return binascii.unhexlify(v)
    except (binascii.Error, ValueError) as exc:
        raise EncodeError(f"{short_repr(v)} is not an even-length hex string") from exc


def _bit_value(v: Any, named: dict[str, int], fixed: int | None, root_lo: int) -> tuple[int, int, bool]:
    """(bits as int, length, extended flag) from the JSON forms of a BIT STRING."""
    if type(v) is dict and len(v) == 2 and type(v.get("length")) is int and type(v.get("value")) is str:
        length = v["length"]
        text = v["value"]
        if length >= 0 and len(text) == 2 * ((length + 7) // 8):
            try:
                data = binascii.unhexlify(text)
            except (binascii.Error, ValueError) as exc:
                raise EncodeError(f"{short_repr(text)} is not an even-length hex string") from exc
            raw = int.from_bytes(data, "big") if data else 0
            pad = len(data) * 8 - length
            if raw & ((1 << pad) - 1):
                raise EncodeError("BIT STRING has set bits beyond its length")
            return raw >> pad, length, False
    if type(v) is dict:
        unknown = set(v) - {"value", "length", "extended"}
        if unknown:
            raise EncodeError(f"a BIT STRING object has keys value, length (got {sorted(unknown)})")
        if "value" not in v or "length" not in v:
            raise EncodeError("a BIT STRING object needs both 'value' (hex) and 'length' (bits)")
        length = v["length"]
        if type(length) is not int or length < 0:
            raise EncodeError(f"BIT STRING length must be a non-negative integer, got {length!r}")
        data = _hex_bytes(v["value"])
        if len(data) != (length + 7) // 8:
            raise EncodeError(f"BIT STRING of {length} bits needs {(length + 7) // 8} hex octets, got {len(data)}")
        raw = int.from_bytes(data, "big") if data else 0
        pad = len(data) * 8 - length
        if raw & ((1 << pad) - 1):
            raise EncodeError("BIT STRING has set bits beyond its length")
        return raw >> pad, length, bool(v.get("extended", False))
    if type(v) is str:
        if fixed is None:
            raise EncodeError("a variable-size BIT STRING needs {'value': HEX, 'length': N}")
        return _bit_value({"value": v, "length": fixed}, named, fixed, root_lo)
    if type(v) is list:
        length = fixed if fixed is not None else max([root_lo] + [named.get(b, -1) + 1 for b in v if type(b) is str])
        raw = 0
        for bit in v:
            pos = named.get(bit) if type(bit) is str else None
            if pos is None:
                raise EncodeError(f"{bit!r} is not a named bit ({', '.join(named)})")
            if pos >= length:
                raise EncodeError(f"named bit {bit!r} is beyond the length {length}")
            raw |= 1 << (length - 1 - pos)
        return raw, length, False
    _bad_type(v, "a BIT STRING ({'value': HEX, 'length': N} or a list of named bits)")
    raise AssertionError("unreachable")  # pragma: no cover


class CompiledSchema:
    """Every type of a parsed schema, compiled lazily to UPER encoders and decoders."""

    def __init__(self, parsed: dict[str, Any], tables: OpenTables) -> None:
        self._resolver = _Resolver(parsed)
        self._compiler = _Compiler(tables, self._resolver.named)
        self.tables = tables

    def has_type(self, name: str) -> bool:
        """True if the schema defines ``name``."""
        return name in self._resolver.types

    def node(self, name: str) -> TypeNode:
        """The compiled node of a top-level type (raises SchemaError if unknown or unsupported)."""
        return self._compiler.compile(self._resolver.named(name))

    def encode(self, name: str, value: Any) -> bytes:
        """UPER-encode ``value`` as type ``name``."""
        node = self.node(name)
        w = BitWriter()
        node.encode(w, value)  # type: ignore[misc]
        return w.to_bytes()

    def decode(self, name: str, data: bytes) -> Any:
        """Decode ``data`` as type ``name``; trailing whole octets are an error."""
        node = self.node(name)
        r = BitReader(data)
        value = node.decode(r)  # type: ignore[misc]
        if r.total - r.pos >= 8:
            raise DecodeError(f"{(r.total - r.pos) // 8} unused octets after the {name}", r.pos)
        return value
