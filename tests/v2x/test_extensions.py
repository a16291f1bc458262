"""Extensibility: what a newer or regional sender adds survives decode and re-encode.

The "newer sender" is the bundled schema with values, fields or alternatives appended
after the extension markers, compiled by the same UPER compiler: its frames are what a
J2735 edition newer than ours puts on the air.
"""

from __future__ import annotations

import contextlib
import io
from argparse import Namespace
from pathlib import Path
from typing import Any

import asn1tools
import pytest

from carma.environment.v2x import EncodeError, J2735Codec, bundled_schema_path
from carma.environment.v2x.tables import open_tables
from carma.environment.v2x.uper import CompiledSchema

CARMA_BSM_HEX = ("00143d604043030280ffdbfba868b3584ec40824646400320032000c888fc834e37fff0aaa960fa0040d082408801148"
                 "d693a431ad275c7c6b49d9e8d693b60e")
BSM_HEX = "001425067C0EB5842562E66E8A2B9EA6C96408B97FFFFFFF900027D9637D07D0007FFF8000640FA0"
MAP_HEX = ("00124a38073000204bda1d4cdcf87b3d4dc4e8118602dc02480228000800018f5372de666e7be818f537562266e7b3c02c0a0000"
           "804400888001000031ea6de88ccdcfade31ea6d95fccdcfe01")


def _newer_schema(*edits: tuple[str, str]) -> CompiledSchema:
    text = Path(bundled_schema_path()).read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    return CompiledSchema(asn1tools.parse_string(text), open_tables())


NEWER = _newer_schema(
    ("   parkingAreaData, sharedLaneData, ...\n",
     "   parkingAreaData, sharedLaneData, ..., futureLayerA, futureLayerB\n"),
    ("TestMessage03 ::= SEQUENCE { header MobilityHeader, body MobilityOperation, ... }",
     "TestMessage03 ::= SEQUENCE { header MobilityHeader, body MobilityOperation, ..., "
     "note IA5String (SIZE(1..20)), level INTEGER (0..7) }"),
    ("BasicSafetyMessage-addGrpCarma ::= SEQUENCE {\n"
     "   routeDestinationPoints  SEQUENCE (SIZE(1..8)) OF Position3D-addGrpCarma OPTIONAL,\n   ...\n}",
     "BasicSafetyMessage-addGrpCarma ::= SEQUENCE {\n"
     "   routeDestinationPoints  SEQUENCE (SIZE(1..8)) OF Position3D-addGrpCarma OPTIONAL,\n   ...,\n"
     "   routeName IA5String (SIZE(1..20))\n}"),
)


def _operation() -> dict[str, Any]:
    header = {"hostStaticId": "HOST-1", "targetStaticId": "UNSET", "hostBSMId": "0A0B0C0D",
              "planId": "00000000-0000-4000-8000-000000000000", "timestamp": "0000001700000000000"}
    return {"messageId": 243, "value": {"header": header, "body": {"strategy": "Carma/Test", "operationParams": "x:1"}}}


# ------------------------------------------------------------------ CARMA's regional BSM extension


def test_carma_bsm_regional_extension_decodes_into_route_destination_points(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(CARMA_BSM_HEX))
    (region,) = frame["value"]["regional"]
    assert region == {"regionId": 128, "regExtValue": {"routeDestinationPoints": [
        {"lat": 12, "long": 1312}, {"lat": 1012, "long": 2312}]}}
    assert codec.encode(frame) == bytes.fromhex(CARMA_BSM_HEX)


def test_carma_bsm_regional_extension_encodes_from_json(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(BSM_HEX))
    frame["value"]["regional"] = [{"regionId": 128, "regExtValue": {"routeDestinationPoints": [
        {"lat": 389549610, "long": -771493030, "elevation": 720}]}}]
    again = codec.decode(codec.encode(frame))
    assert again["value"]["regional"] == frame["value"]["regional"]


def test_carma_bsm_regional_extension_is_checked_on_encode(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(CARMA_BSM_HEX))
    frame["value"]["regional"][0]["regExtValue"]["routeDestinationPoints"][1]["lat"] = 900000002
    with pytest.raises(EncodeError, match=r"routeDestinationPoints\[1\]\.lat: 900000002 is outside"):
        codec.encode(frame)


def test_unknown_region_stays_hex_and_round_trips(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(CARMA_BSM_HEX))
    frame["value"]["regional"][0]["regionId"] = 77
    frame["value"]["regional"][0]["regExtValue"] = "ABCD"
    data = codec.encode(frame)
    assert codec.decode(data)["value"]["regional"][0]["regExtValue"] == "ABCD"


# ------------------------------------------------------------------ unknown ENUMERATED values


def test_unknown_enumerated_extension_value_is_kept_and_re_encoded(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(MAP_HEX))
    frame["value"]["layerType"] = "futureLayerB"
    data = NEWER.encode("MessageFrame", frame)
    ours = codec.decode(data)
    assert ours["value"]["layerType"] == "...1"  # the second value added after the marker
    assert ours["value"]["intersections"] == frame["value"]["intersections"]
    assert codec.encode(ours) == data


def test_known_values_of_an_extensible_enumeration_are_unchanged(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(MAP_HEX))
    frame["value"]["layerType"] = "sharedLaneData"
    data = codec.encode(frame)
    assert data == NEWER.encode("MessageFrame", frame)
    assert codec.decode(data)["value"]["layerType"] == "sharedLaneData"


@pytest.mark.parametrize("value", ["...x", "futureLayerB", "...", 3])
def test_malformed_enumerated_values_are_rejected(codec: J2735Codec, value: Any) -> None:
    frame = codec.decode(bytes.fromhex(MAP_HEX))
    frame["value"]["layerType"] = value
    with pytest.raises(EncodeError, match=r"value\.layerType: .* is not one of none, mixedContent"):
        codec.encode(frame)


def test_unknown_value_of_a_closed_enumeration_is_rejected(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(BSM_HEX))
    frame["value"]["coreData"]["transmission"] = "...0"
    with pytest.raises(EncodeError, match="value.coreData.transmission"):
        codec.encode(frame)


# ------------------------------------------------------------------ unknown SEQUENCE additions


def test_unknown_sequence_additions_are_kept_and_re_encoded(codec: J2735Codec) -> None:
    frame = _operation()
    frame["value"]["note"] = "hello"
    frame["value"]["level"] = 5
    data = NEWER.encode("MessageFrame", frame)
    ours = codec.decode(data)
    assert set(ours["value"]) == {"header", "body", "...0", "...1"}
    assert ours["value"]["body"] == frame["value"]["body"]
    assert codec.encode(ours) == data
    assert NEWER.decode("MessageFrame", codec.encode(ours))["value"]["level"] == 5


def test_a_later_unknown_addition_alone_keeps_its_position(codec: J2735Codec) -> None:
    frame = _operation()
    frame["value"]["level"] = 7
    data = NEWER.encode("MessageFrame", frame)
    ours = codec.decode(data)
    assert "...1" in ours["value"] and "...0" not in ours["value"]
    assert codec.encode(ours) == data


def test_unknown_addition_inside_a_regional_extension_is_kept(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(CARMA_BSM_HEX))
    frame["value"]["regional"][0]["regExtValue"]["routeName"] = "to station 4"
    data = NEWER.encode("MessageFrame", frame)
    ours = codec.decode(data)
    ext = ours["value"]["regional"][0]["regExtValue"]
    assert len(ext["routeDestinationPoints"]) == 2 and "...0" in ext
    assert codec.encode(ours) == data


@pytest.mark.parametrize(("key", "value", "message"), [
    ("...z", "00", r"unknown field '\.\.\.z'"),
    ("colour", "00", "unknown field 'colour'"),
    ("...0", "XYZ", r"value\.\.\.\.0: 'XYZ' is not an even-length hex string"),
])
def test_malformed_unknown_additions_are_rejected(codec: J2735Codec, key: str, value: Any, message: str) -> None:
    frame = _operation()
    frame["value"][key] = value
    with pytest.raises(EncodeError, match=message):
        codec.encode(frame)


def test_sequence_without_extension_marker_takes_no_unknown_additions(codec: J2735Codec) -> None:
    frame = _operation()
    frame["value"]["body"]["...0"] = "00"
    with pytest.raises(EncodeError, match=r"value\.body: unknown field"):
        codec.encode(frame)


# ------------------------------------------------------------------ raw hex content of known ids


def test_raw_hex_value_of_a_known_message_is_validated(codec: J2735Codec) -> None:
    with pytest.raises(EncodeError, match=r"^value: hex content is not a valid BasicSafetyMessage for messageId 20"):
        codec.encode({"messageId": 20, "value": "DEADBEEF"})


def test_raw_hex_value_with_trailing_octets_is_rejected(codec: J2735Codec) -> None:
    content = codec.encode_type("BasicSafetyMessage", codec.decode(bytes.fromhex(BSM_HEX))["value"])
    with pytest.raises(EncodeError, match="1 octets after the end of the BasicSafetyMessage"):
        codec.encode({"messageId": 20, "value": (content + b"\x00").hex()})


def test_valid_raw_hex_value_of_a_known_message_encodes_as_the_decoded_one(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(BSM_HEX))
    content = codec.encode_type("BasicSafetyMessage", frame["value"])
    assert codec.encode({"messageId": 20, "value": content.hex()}) == bytes.fromhex(BSM_HEX)


def test_raw_hex_of_a_known_part_ii_id_is_validated(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(CARMA_BSM_HEX))
    frame["value"]["partII"][0]["partII-Value"] = "FFFFFFFF"
    with pytest.raises(EncodeError, match=r"value\.partII\[0\]\.partII-Value: hex content is not a valid"):
        codec.encode(frame)


def test_raw_hex_of_an_unknown_message_id_is_passed_through(codec: J2735Codec) -> None:
    assert codec.encode({"messageId": 99, "value": "DEADBEEF"}).hex().upper() == "006304DEADBEEF"


# ------------------------------------------------------------------ deep JSON


def _encode_cli(text: str) -> tuple[int, str, str]:
    from carma.cli import v2x

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err):
        code = v2x.run_encode(Namespace(source="-", asn=None), stdin=io.StringIO(text), stdout=out)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("depth", [70, 100_000])
def test_deeply_nested_json_is_a_one_line_error(depth: int) -> None:
    text = '{"messageId": 20, "value": ' + "[" * depth + "]" * depth + "}"
    code, out, err = _encode_cli(text)
    assert code == 2 and out == ""
    assert err.strip().splitlines() == ["error: <top>: JSON is nested more than 64 levels deep"]


def test_deeply_nested_json_lines_fail_alone() -> None:
    deep = '{"messageId": 20, "value": ' + "[" * 5000 + "]" * 5000 + "}"
    good = '{"messageId": 99, "value": "AB"}'
    code, out, err = _encode_cli(deep + "\n" + good + "\n")
    assert code == 2
    assert out.split() == ["006301AB"]
    assert err.startswith("error: line 1: ") and len(err.strip().splitlines()) == 1


def test_deeply_nested_value_in_the_library_is_an_encode_error(codec: J2735Codec) -> None:
    value: Any = []
    for _ in range(50_000):
        value = [value]
    frame = _operation()
    frame["value"]["body"]["strategy"] = value
    with pytest.raises(EncodeError, match="expected a string"):
        codec.encode(frame)
