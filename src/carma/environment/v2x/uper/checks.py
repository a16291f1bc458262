"""Value checks and error raisers shared by the compiled UPER encoders and decoders.

Part of :mod:`carma.environment.v2x.uper`; the generated SEQUENCE code calls these by name.
"""

from __future__ import annotations

import binascii
import reprlib
from typing import Any

from carma.environment.v2x.errors import DecodeError, EncodeError
from carma.environment.v2x.uper.bits import BitReader
from carma.environment.v2x.uper.schema import TypeNode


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
