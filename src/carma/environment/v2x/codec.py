"""The J2735 MessageFrame codec: UPER bytes <-> the JSON form.

    codec = J2735Codec()                      # bundled subset schema
    frame = codec.decode(bytes.fromhex("0014..."))
    frame["messageId"], frame["value"]["coreData"]["speed"]
    codec.encode(frame) == original_bytes

A frame is ``{"messageId": N, "value": {...}}``.  The bundled schema covers BSM (with
part II), SPAT, MAP, TIM and CARMA's mobility messages (240-243).  A user who owns SAE's
ASN.1 file(s) can pass them as ``sae_asn`` (or set ``CARMA_J2735_ASN``, several paths
separated by ``os.pathsep``) and every other message type is handled by asn1tools on that
file.  If the frame is followed by zero octets (some encoders pad their buffers), they are
kept as ``"trailingOctets": "00..."`` so that re-encoding gives the same bytes.
"""

from __future__ import annotations

import binascii
import functools
import os
import re
from collections.abc import Mapping, Sequence
from importlib import resources
from typing import Any

import asn1tools

from carma.environment.v2x.errors import (
    CodecError,
    DecodeError,
    EncodeError,
    SchemaError,
)
from carma.environment.v2x.schema_cache import cached_parse
from carma.environment.v2x.tables import MESSAGE_TYPES, open_tables
from carma.environment.v2x.uper import BitReader, BitWriter, CompiledSchema

ENV_ASN = "CARMA_J2735_ASN"
_FRAME_KEYS = {"messageId", "value", "trailingOctets"}


def bundled_schema_path() -> str:
    """Filesystem path of the bundled subset schema."""
    return str(resources.files("carma.environment.v2x").joinpath("asn/carma_j2735_subset.asn"))


@functools.lru_cache(maxsize=4)
def _parse(paths: tuple[str, ...]) -> dict[str, Any]:
    try:
        if paths == (bundled_schema_path(),):  # the user's SAE files are never cached
            return cached_parse(paths[0], lambda path: asn1tools.parse_files([path]))
        return asn1tools.parse_files(list(paths))
    except (asn1tools.ParseError, OSError) as exc:
        raise SchemaError(f"cannot parse ASN.1 schema {', '.join(paths)}: {exc}") from exc


class J2735Codec:
    """Encoder and decoder of J2735 MessageFrames in UPER.

    ``sae_asn``: optional path(s) to the user's licensed SAE J2735 ASN.1 files; message
    types that the bundled schema lacks are then encoded and decoded by asn1tools.
    """

    def __init__(self, sae_asn: str | Sequence[str] | None = None) -> None:
        self.schema = CompiledSchema(_parse((bundled_schema_path(),)), open_tables())
        self.frame_node = self.schema.node("MessageFrame")
        self._sae_paths: tuple[str, ...] = ()
        if sae_asn:
            paths = (sae_asn,) if isinstance(sae_asn, str) else tuple(sae_asn)
            for path in paths:
                if not os.path.isfile(path):
                    raise SchemaError(f"{ENV_ASN}: no ASN.1 file at {path}")
            self._sae_paths = paths
        self._sae: Any = None
        self._sae_types: dict[int, str] = {}

    @classmethod
    def from_environment(cls, environ: Mapping[str, str]) -> "J2735Codec":
        """A codec that also uses the SAE file(s) named by ``CARMA_J2735_ASN`` in ``environ``."""
        value = environ.get(ENV_ASN, "").strip()
        return cls([p for p in value.split(os.pathsep) if p] if value else None)

    # ------------------------------------------------------------------ frames

    def decode(self, data: bytes) -> dict[str, Any]:
        """Decode one UPER MessageFrame into ``{"messageId": .., "value": ..}``.

        Raises :class:`DecodeError` naming the field path and bit offset.
        """
        if not isinstance(data, (bytes, bytearray)):
            raise DecodeError(f"expected bytes, got {type(data).__name__}")
        data = bytes(data)
        if not data:
            raise DecodeError("empty frame")
        reader = BitReader(data)
        try:
            frame = self.frame_node.decode(reader)  # type: ignore[misc]
        except DecodeError:
            raise
        except (ValueError, IndexError, KeyError, TypeError, OverflowError) as exc:
            raise DecodeError(f"malformed frame ({type(exc).__name__}: {exc})", reader.offset()) from exc
        used = (reader.pos + 7) // 8
        rest = data[used:]
        if rest:
            if rest.count(0) != len(rest):
                raise DecodeError(f"{len(rest)} octets after the end of the frame", used * 8)
            frame["trailingOctets"] = rest.hex().upper()
        if isinstance(frame.get("value"), str) and self._sae_paths:
            frame["value"] = self._sae_decode(frame["messageId"], binascii.unhexlify(frame["value"]))
        return frame

    def encode(self, frame: Mapping[str, Any]) -> bytes:
        """Encode ``{"messageId": .., "value": ..}`` as a UPER MessageFrame.

        Every constraint is checked; :class:`EncodeError` names the failing field path.
        """
        if not isinstance(frame, Mapping):
            raise EncodeError(f"a frame is an object with messageId and value, got {type(frame).__name__}")
        unknown = set(frame) - _FRAME_KEYS
        if unknown:
            raise EncodeError(f"unknown frame keys {sorted(unknown)}")
        message_id = frame.get("messageId")
        value = frame.get("value")
        body = dict(frame)
        body.pop("trailingOctets", None)
        if (
            type(message_id) is int
            and message_id not in MESSAGE_TYPES
            and self._sae_paths
            and not isinstance(value, str)
        ):
            body["value"] = self._sae_encode(message_id, value).hex()
        writer = BitWriter()
        try:
            self.frame_node.encode(writer, body)  # type: ignore[misc]
        except RecursionError:
            raise EncodeError("the value is nested too deeply to be a J2735 message") from None
        out = writer.to_bytes()
        trailing = frame.get("trailingOctets")
        if trailing:
            pad = _hex(trailing, "trailingOctets")
            if pad.count(0) != len(pad):
                raise EncodeError("trailingOctets may only hold zero octets", ["trailingOctets"])
            out += pad
        return out

    def decode_hex(self, text: str) -> dict[str, Any]:
        """Decode a frame given as hex text (whitespace ignored)."""
        cleaned = "".join(text.split())
        try:
            data = binascii.unhexlify(cleaned)
        except (binascii.Error, ValueError) as exc:
            raise DecodeError(f"input is not an even-length hex string: {cleaned[:40]!r}") from exc
        return self.decode(data)

    def encode_hex(self, frame: Mapping[str, Any]) -> str:
        """Encode a frame and return it as uppercase hex."""
        return self.encode(frame).hex().upper()

    # ------------------------------------------------------------------ single types

    def encode_type(self, type_name: str, value: Any) -> bytes:
        """UPER-encode ``value`` as one type of the bundled schema (e.g. ``"BSMcoreData"``)."""
        return self.schema.encode(type_name, value)

    def decode_type(self, type_name: str, data: bytes) -> Any:
        """Decode ``data`` as one type of the bundled schema."""
        return self.schema.decode(type_name, data)

    # ------------------------------------------------------------------ SAE fallback

    def _sae_codec(self) -> Any:
        if self._sae is None:
            try:
                self._sae = asn1tools.compile_files(list(self._sae_paths), "uper")
            except (asn1tools.ParseError, asn1tools.CompileError, OSError) as exc:
                raise SchemaError(f"cannot compile {', '.join(self._sae_paths)}: {exc}") from exc
            self._sae_types = _sae_message_types(_parse(self._sae_paths), self._sae_paths)
        return self._sae

    def _sae_type(self, message_id: int) -> str | None:
        self._sae_codec()
        return self._sae_types.get(message_id)

    def _sae_decode(self, message_id: int, content: bytes) -> Any:
        type_name = self._sae_type(message_id)
        if type_name is None:
            return content.hex().upper()
        try:
            return _from_asn1tools(self._sae.decode(type_name, content))
        except (asn1tools.Error, ValueError, IndexError, KeyError, TypeError) as exc:
            raise DecodeError(f"{type_name}: {exc}", path=["value"]) from exc

    def _sae_encode(self, message_id: int, value: Any) -> bytes:
        type_name = self._sae_type(message_id)
        if type_name is None:
            raise EncodeError(f"no message type is known for messageId {message_id}", ["value"])
        try:
            python_value = _to_asn1tools(self._sae.types[type_name], value)
            return self._sae.encode(type_name, python_value, check_constraints=True)
        except asn1tools.Error as exc:
            raise EncodeError(f"{type_name}: {exc}", ["value"]) from exc
        except CodecError as exc:
            exc.path.insert(0, "value")
            raise


def _hex(text: Any, what: str) -> bytes:
    try:
        return binascii.unhexlify(text)
    except (binascii.Error, ValueError, TypeError) as exc:
        raise EncodeError(f"{what} must be a hex string", [what]) from exc


_OBJECT = re.compile(r"\{\s*([A-Za-z][\w-]*)\s+IDENTIFIED\s+BY\s+([A-Za-z][\w.-]*)\s*\}")


def _sae_message_types(parsed: dict[str, Any], paths: Sequence[str]) -> dict[int, str]:
    """messageId -> type name, from the ``MessageTypes`` object set and the DSRCmsgID values.

    asn1tools' parse tree drops the members of object sets written with ``WITH SYNTAX``,
    so the set's text is read directly.
    """
    ids: dict[str, int] = {}
    for module in parsed.values():
        for name, value in module.get("values", {}).items():
            if isinstance(value.get("value"), int):
                ids[name] = value["value"]
    out: dict[int, str] = {}
    for path in paths:
        with open(path, encoding="utf-8", errors="replace") as handle:
            text = handle.read()
        start = re.search(r"MessageTypes\s+[\w.-]+\s*::=\s*\{", text)
        if start is None:
            continue
        depth, end = 0, start.end() - 1
        for end in range(start.end() - 1, len(text)):
            depth += {"{": 1, "}": -1}.get(text[end], 0)
            if depth == 0:
                break
        for type_name, id_name in _OBJECT.findall(text[start.end() - 1:end + 1]):
            key = id_name.split(".")[-1]
            if key in ids:
                out[ids[key]] = type_name.split(".")[-1]
    return out


def _from_asn1tools(value: Any) -> Any:
    """asn1tools' Python values -> the JSON form (no schema needed)."""
    if isinstance(value, dict):
        return {k: _from_asn1tools(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_from_asn1tools(v) for v in value]
    if isinstance(value, tuple) and len(value) == 2:
        first, second = value
        if isinstance(first, (bytes, bytearray)) and isinstance(second, int):
            return {"value": bytes(first).hex().upper(), "length": second}
        if isinstance(first, str):
            return {first: _from_asn1tools(second)}
    if isinstance(value, (bytes, bytearray)):
        return bytes(value).hex().upper()
    return value


def _to_asn1tools(type_obj: Any, value: Any) -> Any:
    """The JSON form -> asn1tools' Python values, guided by asn1tools' compiled type."""
    inner = getattr(type_obj, "type", type_obj)
    kind = type(inner).__name__
    if kind in ("Sequence", "Set") and isinstance(value, dict):
        members = {m.name: m for m in getattr(inner, "root_members", [])}
        members.update({m.name: m for m in _flat_additions(getattr(inner, "additions", None))})
        return {k: _to_asn1tools(members[k], v) if k in members else v for k, v in value.items()}
    if kind in ("SequenceOf", "SetOf") and isinstance(value, list):
        return [_to_asn1tools(inner.element_type, v) for v in value]
    if kind == "Choice" and isinstance(value, dict) and len(value) == 1:
        (name, content), = value.items()
        members = {m.name: m for m in _listed(getattr(inner, "root_index_to_member", None))}
        members.update({m.name: m for m in _listed(getattr(inner, "additions_index_to_member", None))})
        return (name, _to_asn1tools(members[name], content) if name in members else content)
    if kind == "BitString":
        if isinstance(value, dict):
            return (binascii.unhexlify(value["value"]), value["length"])
        if isinstance(value, str):
            return (binascii.unhexlify(value), inner.minimum)
    if kind in ("OctetString", "OpenType", "Any") and isinstance(value, str):
        return binascii.unhexlify(value)
    if kind == "Recursive" and getattr(inner, "_inner", None) is not None:
        return _to_asn1tools(inner._inner, value)
    return value


def _listed(items: Any) -> list[Any]:
    if isinstance(items, dict):
        return list(items.values())
    return list(items or [])


def _flat_additions(additions: Any) -> list[Any]:
    out: list[Any] = []
    for item in additions or []:
        if hasattr(item, "root_members"):
            out.extend(item.root_members)
        else:
            out.append(item)
    return out


@functools.lru_cache(maxsize=1)
def default_codec() -> J2735Codec:
    """A shared codec on the bundled schema only (no SAE file)."""
    return J2735Codec()
