"""Strictness: every constraint is checked on encode; failures name the path and bit offset."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from carma.environment.v2x import DecodeError, EncodeError, J2735Codec, get_path
from carma.environment.v2x.errors import V2xError

BSM_HEX = "001425067C0EB5842562E66E8A2B9EA6C96408B97FFFFFFF900027D9637D07D0007FFF8000640FA0"


@pytest.fixture()
def bsm(codec: J2735Codec) -> dict[str, Any]:
    return codec.decode(bytes.fromhex(BSM_HEX))


def _set(frame: dict[str, Any], path: list[Any], value: Any) -> dict[str, Any]:
    out = copy.deepcopy(frame)
    node = out
    for step in path[:-1]:
        node = node[step]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return out


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "expected_path", "reason"),
    [
        (["value", "coreData", "speed"], 8192, "value.coreData.speed", "8192 is outside 0..8191"),
        (["value", "coreData", "lat"], -900000001, "value.coreData.lat", "outside"),
        (["value", "coreData", "msgCnt"], 128, "value.coreData.msgCnt", "outside 0..127"),
        (["value", "coreData", "id"], "F03AD6", "value.coreData.id", "SIZE(4)"),
        (["value", "coreData", "id"], "XYZ", "value.coreData.id", "hex"),
        (["value", "coreData", "transmission"], "flying", "value.coreData.transmission", "not one of"),
        (["value", "coreData", "speed"], 1.5, "value.coreData.speed", "expected an integer"),
        (["value", "coreData", "speed"], True, "value.coreData.speed", "expected an integer"),
        (["value", "coreData", "secMark"], _DELETE, "value.coreData.secMark", "missing mandatory field"),
        (["value", "coreData", "bogus"], 1, "value.coreData", "unknown field 'bogus'"),
        (["value", "coreData", "brakes", "wheelBrakes"], {"value": "80", "length": 4}, "value.coreData.brakes.wheelBrakes", "SIZE(5)"),
        (["value", "coreData", "brakes", "wheelBrakes"], {"value": "84", "length": 5}, "value.coreData.brakes.wheelBrakes", "beyond its length"),
        (["messageId"], 32768, "messageId", "outside 0..32767"),
    ],
)
def test_encode_rejects_constraint_violations(
    codec: J2735Codec, bsm: dict[str, Any], path: list[Any], value: Any, expected_path: str, reason: str
) -> None:
    with pytest.raises(EncodeError) as info:
        codec.encode(_set(bsm, path, value))
    assert info.value.path_text() == expected_path
    assert reason in info.value.reason
    assert info.value.exit_code == 2


def test_ia5_string_rejects_non_ascii(codec: J2735Codec) -> None:
    frame = codec.decode(bytes.fromhex(
        "00f14f4d5a7127d45ad1ab160c26ad3893ea2d68d58396ac5841850e2458cc58b162c58b162b593264c96b366cd9ad83060c15ac58b162c58b162c58b162e593266cdbb260cdb386ad1bb76ae1837c329c64"
    ))
    frame["value"]["header"]["hostStaticId"] = "USDOT-4510é"
    with pytest.raises(EncodeError, match="not IA5") as info:
        codec.encode(frame)
    assert info.value.path_text() == "value.header.hostStaticId"


def test_named_bits_list_encodes_like_the_hex_form(codec: J2735Codec, bsm: dict[str, Any]) -> None:
    named = _set(bsm, ["value", "coreData", "brakes", "wheelBrakes"], ["unavailable"])
    assert codec.encode(named) == bytes.fromhex(BSM_HEX)


def test_truncated_frame_names_field_and_bit_offset(codec: J2735Codec) -> None:
    data = bytes.fromhex(BSM_HEX)
    with pytest.raises(DecodeError) as info:
        codec.decode(data[:3] + data[3:20])
    assert info.value.path_text().startswith("value")
    assert info.value.bit_offset > 0
    assert "at bit" in str(info.value)


def test_truncated_content_inside_correct_length_names_the_field(codec: J2735Codec) -> None:
    data = bytearray(bytes.fromhex(BSM_HEX))
    data[2] = 10  # claims 10 octets of BSM: the core data runs out inside
    with pytest.raises(DecodeError) as info:
        codec.decode(bytes(data[:13]))
    assert info.value.path_text().startswith("value.coreData.")
    assert 24 <= info.value.bit_offset <= 13 * 8


def test_trailing_garbage_is_rejected(codec: J2735Codec) -> None:
    with pytest.raises(DecodeError, match="after the end of the frame"):
        codec.decode(bytes.fromhex(BSM_HEX) + b"\x01")


def test_trailing_zero_octets_are_kept_for_exact_re_encoding(codec: J2735Codec) -> None:
    data = bytes.fromhex(BSM_HEX) + b"\x00\x00"
    frame = codec.decode(data)
    assert frame["trailingOctets"] == "0000"
    assert codec.encode(frame) == data


def test_unknown_message_id_keeps_the_content_as_hex(codec: J2735Codec) -> None:
    frame = {"messageId": 32, "value": "0102A0"}
    data = codec.encode(frame)
    assert data == bytes.fromhex("0020030102A0")
    assert codec.decode(data) == frame


def test_empty_input_is_a_decode_error(codec: J2735Codec) -> None:
    with pytest.raises(DecodeError, match="empty"):
        codec.decode(b"")


def test_errors_derive_from_carma_error_with_exit_code_2() -> None:
    from carma.core.errors import CarmaError

    assert issubclass(DecodeError, V2xError) and issubclass(V2xError, CarmaError)
    assert DecodeError("x").exit_code == 2


def test_extensible_bit_string_sent_as_extension_with_zero_bits_round_trips(codec: J2735Codec) -> None:
    value = {"vehicle": {"value": "", "length": 0}}
    data = codec.encode_type("LaneTypeAttributes", value)
    assert codec.decode_type("LaneTypeAttributes", data) == value
    # CHOICE ext bit 0, index 000, BIT STRING ext bit 1, length 00000000
    assert data == bytes.fromhex("0800")


def test_part_ii_path_steps_over_the_open_type(codec: J2735Codec, bsm: dict[str, Any]) -> None:
    frame = copy.deepcopy(bsm)
    frame["value"]["partII"] = [{"partII-Id": 0, "partII-Value": {"pathPrediction": {"radiusOfCurve": 32767, "confidence": 200}}}]
    decoded = codec.decode(codec.encode(frame))
    assert get_path(decoded, "has_partII") is True
    assert get_path(decoded, "partII[0].pathPrediction.confidence") == 200
