"""V2X messages: SAE J2735 (2016) UPER codec, JSON form, SI conversions, Message node.

Public API::

    from carma.environment.v2x import J2735Codec, DecodeError, EncodeError
    codec = J2735Codec()
    frame = codec.decode(data)            # {"messageId": 20, "value": {...}}
    data = codec.encode(frame)

JSON form of values (ASN.1 field names throughout): SEQUENCE -> object (absent
OPTIONAL fields left out), SEQUENCE OF -> array, CHOICE -> object whose single key is the
chosen alternative, OCTET STRING -> uppercase hex, BIT STRING -> ``{"value": HEX,
"length": N}`` with the bits left-aligned in the hex (on encode a list of named bits, or a
plain hex string for a fixed-size BIT STRING, is accepted too), ENUMERATED -> name,
INTEGER -> raw J2735 units, IA5String -> string, BOOLEAN -> true/false.  Open types
(frame value, ``partII-Value``, ``regExtValue``) hold their decoded content when the id is
known, else the content's octets as uppercase hex (hex given for a known id must decode as
that type).  What a newer edition adds survives a decode/encode round trip: an unknown
value of an extensible ENUMERATED reads ``"...N"`` (the N-th value after the marker), an
unknown SEQUENCE extension addition is kept as ``"...N": HEX`` and an unknown CHOICE
alternative as ``{"...N": HEX}``.  CARMA's BSM regional extension (regionId 128,
addGrpCarma: route destination points) is decoded.
"""

from carma.environment.v2x.codec import ENV_ASN, J2735Codec, bundled_schema_path, default_codec
from carma.environment.v2x.errors import (
    CodecError,
    ConversionError,
    DecodeError,
    EncodeError,
    SchemaError,
    V2xError,
)
from carma.environment.v2x.paths import get_path, split_path
from carma.environment.v2x.tables import MESSAGE_NAMES, MESSAGE_TYPES

__all__ = [
    "ENV_ASN",
    "MESSAGE_NAMES",
    "MESSAGE_TYPES",
    "CodecError",
    "ConversionError",
    "DecodeError",
    "EncodeError",
    "J2735Codec",
    "SchemaError",
    "V2xError",
    "bundled_schema_path",
    "default_codec",
    "get_path",
    "split_path",
]
