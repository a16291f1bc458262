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

The implementation is split by concern: :mod:`.bits` (bit writer and reader, length
determinants), :mod:`.schema` (type nodes resolved from the parse tree), :mod:`.compiler`
and :mod:`.sequence` (codec compilation), :mod:`.checks` (value checks and errors).
"""

from carma.environment.v2x.uper.bits import (
    BitReader,
    BitWriter,
    Decoder,
    Encoder,
    read_length,
    read_small,
    write_length,
    write_small,
)
from carma.environment.v2x.uper.checks import short_repr, unknown_index
from carma.environment.v2x.uper.compiler import CompiledSchema
from carma.environment.v2x.uper.schema import Member, OpenTables, TypeNode

__all__ = [
    "BitReader",
    "BitWriter",
    "CompiledSchema",
    "Decoder",
    "Encoder",
    "Member",
    "OpenTables",
    "TypeNode",
    "read_length",
    "read_small",
    "short_repr",
    "unknown_index",
    "write_length",
    "write_small",
]
