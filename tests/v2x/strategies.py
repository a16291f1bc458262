"""Hypothesis strategies for valid values of any compiled schema type."""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

from carma.environment.v2x.uper import CompiledSchema, TypeNode

MAX_ITEMS = 3


def _sized(node: TypeNode, cap: int = MAX_ITEMS) -> st.SearchStrategy[int]:
    lo = node.lo if node.lo is not None else 0
    hi = node.hi if node.hi is not None else lo + cap
    return st.integers(lo, min(hi, lo + cap))


def value_strategy(schema: CompiledSchema, node: TypeNode, depth: int = 0) -> st.SearchStrategy[Any]:
    """Valid JSON-form values of ``node`` (sizes capped to keep examples small)."""
    kind = node.kind
    if kind == "integer":
        lo = node.lo if node.lo is not None else -(2**40)
        hi = node.hi if node.hi is not None else 2**40
        return st.integers(lo, hi)
    if kind == "boolean":
        return st.booleans()
    if kind == "null":
        return st.none()
    if kind == "enumerated":
        return st.sampled_from(node.names + node.ext_names)
    if kind == "octet_string":
        return _sized(node, 6).flatmap(lambda n: st.binary(min_size=n, max_size=n)).map(lambda b: b.hex().upper())
    if kind == "ia5_string":
        alphabet = st.characters(min_codepoint=0, max_codepoint=127)
        return _sized(node, 8).flatmap(lambda n: st.text(alphabet, min_size=n, max_size=n))
    if kind == "bit_string":
        def bits(n: int) -> st.SearchStrategy[dict[str, Any]]:
            nbytes = (n + 7) // 8
            return st.integers(0, (1 << n) - 1).map(
                lambda v: {"value": (v << (nbytes * 8 - n)).to_bytes(nbytes, "big").hex().upper() if nbytes else "", "length": n}
            )
        return _sized(node, 20).flatmap(bits)
    if kind == "sequence_of":
        cap = 1 if depth > 4 else MAX_ITEMS
        return _sized(node, cap).flatmap(
            lambda n: st.lists(value_strategy(schema, node.element, depth + 1), min_size=n, max_size=n)
        )
    if kind == "choice":
        options = [(m.name, m.node) for m in node.members + node.additions]
        return st.one_of([
            value_strategy(schema, child, depth + 1).map(lambda v, name=name: {name: v}) for name, child in options
        ])
    if kind == "sequence":
        return _sequence(schema, node, depth)
    if kind == "open":
        return st.binary(min_size=1, max_size=4).map(lambda b: b.hex().upper())
    raise AssertionError(f"no strategy for {kind}")


def _sequence(schema: CompiledSchema, node: TypeNode, depth: int) -> st.SearchStrategy[dict[str, Any]]:
    members = node.members + node.additions
    open_member = next((m for m in members if m.node.kind == "open"), None)
    if open_member is not None:
        id_name = open_member.node.id_member
        table = schema.tables.get(open_member.node.table, {})
        if not table:
            return st.fixed_dictionaries({
                id_name: st.integers(0, 255),
                open_member.name: value_strategy(schema, open_member.node),
            })
        return st.sampled_from(sorted(table)).flatmap(
            lambda key: value_strategy(schema, schema.node(table[key]), depth + 1).map(
                lambda v, key=key: {id_name: key, open_member.name: v}
            )
        )
    required = {m.name: value_strategy(schema, m.node, depth + 1) for m in node.members if not m.optional}
    optional = {} if depth > 6 else {
        m.name: value_strategy(schema, m.node, depth + 1) for m in node.members if m.optional
    }
    optional.update({m.name: value_strategy(schema, m.node, depth + 1) for m in node.additions})
    return st.fixed_dictionaries(required, optional=optional)
