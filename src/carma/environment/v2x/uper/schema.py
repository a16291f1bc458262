"""UPER schema types: :class:`TypeNode` trees resolved from the asn1tools parse tree.

Part of :mod:`carma.environment.v2x.uper`: every ASN.1 type becomes one node carrying the
constraints PER needs; :mod:`.compiler` attaches the encode/decode closures.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from carma.environment.v2x.errors import SchemaError
from carma.environment.v2x.uper.bits import Decoder, Encoder

#: Open-type tables: table name -> {id: type name}.  ``region:<Owner>`` tables are keyed
#: by the type that holds the regional extension.
OpenTables = dict[str, dict[int, str]]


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
