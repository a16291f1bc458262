"""The compiled CDR codecs agree with rosbags, the reference, byte for byte.

For every message type of the repository (and every standard type rosbags ships), values
drawn by hypothesis serialise to the same bytes through both, and both decoders build
the same message from those bytes.  Corrupted payloads are rejected by both or by neither.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from carma import msgs
from carma.msgs import MessageError, carma_msgs, cdr

BASE, NAME, ARRAY, SEQUENCE = 1, 2, 3, 4
STORE = msgs._store

INT_RANGES = {
    # rosbags packs ``byte`` as signed 8 bit, ``char`` as unsigned
    "byte": (-128, 127), "char": (0, 255), "int8": (-128, 127), "uint8": (0, 255),
    "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1), "int32": (-2**31, 2**31 - 1),
    "uint32": (0, 2**32 - 1), "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
}
DTYPES = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8, "uint8": np.uint8,
          "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
          "int64": np.int64, "uint64": np.uint64, "float32": np.float32, "float64": np.float64}
TEXT = st.text(st.characters(blacklist_categories=("Cs",)), max_size=12)


def scalar(base):
    if base == "bool":
        return st.booleans()
    if base == "float64":
        return st.floats()
    if base == "float32":
        return st.floats(width=32)
    if base == "string":
        return TEXT
    low, high = INT_RANGES[base]
    return st.integers(low, high)


def value(desc):
    node, info = desc
    if node == BASE:
        return scalar(info[0])
    if node == NAME:
        return message(info)
    (subnode, subinfo), size = info
    if subnode == BASE and subinfo[0] != "string":
        shape = size if node == ARRAY else st.integers(0, 4)
        return hnp.arrays(DTYPES[subinfo[0]], shape)
    item = scalar("string") if subnode == BASE else message(subinfo)
    if node == ARRAY:
        return st.lists(item, min_size=size, max_size=size)
    return st.lists(item, max_size=3)


def message(typename):
    cls = msgs.get_type(typename)
    _consts, fields = STORE.fielddefs[cls.__msgtype__]
    return st.builds(cls, **{name: value(desc) for name, desc in fields})


def same(a, b):
    """Equal messages, with NaN equal to NaN and arrays of the same dtype."""
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if msgs.is_message(a):
        _consts, fields = STORE.fielddefs[a.__msgtype__]
        return all(same(getattr(a, f), getattr(b, f)) for f, _ in fields)
    return a == b


def reference_bytes(msg):
    return bytes(STORE.serialize_cdr(msg, msgs.typename_of(msg)))


OURS = msgs.all_types()
STANDARD = sorted(n for n in STORE.fielddefs if n not in set(OURS))
FAST = settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))


def test_every_type_has_a_compiled_codec():
    assert [t for t in OURS + STANDARD if msgs.codec(t) is None] == []


@pytest.mark.parametrize("typename", OURS)
@FAST
@given(data=st.data())
def test_our_types_serialise_like_rosbags(typename, data):
    msg = data.draw(message(typename))
    assert msgs.serialize(msg) == reference_bytes(msg)


@pytest.mark.parametrize("typename", OURS)
@FAST
@given(data=st.data())
def test_our_types_deserialise_like_rosbags(typename, data):
    raw = reference_bytes(data.draw(message(typename)))
    ours = msgs.deserialize(raw, typename)
    assert type(ours) is msgs.get_type(typename)
    assert same(ours, STORE.deserialize_cdr(raw, typename))


@pytest.mark.parametrize("typename", STANDARD)
@settings(max_examples=4, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_standard_types_round_trip_like_rosbags(typename, data):
    msg = data.draw(message(typename))
    raw = msgs.serialize(msg)
    assert raw == reference_bytes(msg)
    assert same(msgs.deserialize(raw, typename), STORE.deserialize_cdr(raw, typename))


def outcome(decode, raw):
    try:
        return "ok", decode(raw)
    except Exception:  # both sides raise their own errors; only whether they raise matters
        return "error", None


@pytest.mark.parametrize("typename", OURS)
@settings(max_examples=20, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_corrupt_payloads_are_rejected_like_rosbags(typename, data):
    raw = bytearray(reference_bytes(data.draw(message(typename))))
    if data.draw(st.booleans(), label="truncate"):
        raw = raw[: data.draw(st.integers(0, len(raw)), label="length")]
    else:
        raw += bytes(data.draw(st.integers(0, 6), label="extra"))
        for _ in range(data.draw(st.integers(1, 3), label="flips")):
            if len(raw) > 4:
                raw[data.draw(st.integers(4, len(raw) - 1))] = data.draw(st.integers(0, 255))
    raw = bytes(raw)
    ours_kind, ours = outcome(lambda b: msgs.deserialize(b, typename), raw)
    ref_kind, ref = outcome(lambda b: STORE.deserialize_cdr(b, typename), raw)
    assert ours_kind == ref_kind
    if ours_kind == "ok":
        assert same(ours, ref)


def test_big_endian_payloads_decode_through_rosbags():
    msg = carma_msgs.SimVehicleTruth(vehicle_id="veh1", speed_mps=12.5, lane_index=-1)
    raw = bytes(STORE.serialize_cdr(msg, msg.__msgtype__, little_endian=False))
    assert raw[:2] == b"\x00\x00"
    back = msgs.deserialize(raw, carma_msgs.SimVehicleTruth)
    assert type(back) is carma_msgs.SimVehicleTruth and back == msg


@pytest.mark.parametrize("data", [b"", b"\x00", b"\x01\x01\x00\x00", b"\x00\x01\x00\x00"])
def test_payloads_that_are_not_cdr_are_message_errors(data):
    with pytest.raises(MessageError, match=r"cannot deserialise carma_msgs/msg/DriverStatus"):
        msgs.deserialize(data, carma_msgs.DriverStatus)


def test_trailing_bytes_beyond_padding_are_rejected():
    raw = msgs.serialize(carma_msgs.DriverStatus(name="gnss")) + bytes(4)
    with pytest.raises(MessageError, match="left over"):
        msgs.deserialize(raw, carma_msgs.DriverStatus)


def test_string_without_terminator_is_rejected_with_its_offset():
    raw = bytearray(msgs.serialize(carma_msgs.DriverStatus(name="gnss")))
    raw[raw.index(b"gnss") + 4] = ord("!")
    with pytest.raises(MessageError, match=r"string at byte \d+ has no NUL terminator"):
        msgs.deserialize(bytes(raw), carma_msgs.DriverStatus)


def test_memoryview_and_bytearray_payloads_decode():
    msg = carma_msgs.SimRadioFrame(payload=b"\x01\x02\x03")
    raw = msgs.serialize(msg)
    assert msgs.deserialize(memoryview(raw), carma_msgs.SimRadioFrame) == msg
    assert msgs.deserialize(bytearray(raw), carma_msgs.SimRadioFrame) == msg


@pytest.mark.parametrize("field, value, message", [
    ("lane_index", 300, r"cannot serialise carma_msgs/msg/SimVehicleTruth"),
    ("vehicle_id", 5, r"cannot serialise carma_msgs/msg/SimVehicleTruth"),
    ("speed_mps", "fast", r"cannot serialise carma_msgs/msg/SimVehicleTruth"),
])
def test_values_that_do_not_fit_are_message_errors(field, value, message):
    msg = carma_msgs.SimVehicleTruth()
    setattr(msg, field, value)
    with pytest.raises(MessageError, match=message):
        msgs.serialize(msg)


def test_fixed_array_of_wrong_length_is_a_message_error():
    cov = msgs.get_type("geometry_msgs/msg/PoseWithCovariance")()
    cov.covariance = np.zeros(35)
    with pytest.raises(MessageError, match=r"covariance: expected 36 elements"):
        msgs.serialize(cov)


@pytest.mark.parametrize("payload", [[1, 2, 3], b"\x01\x02\x03", bytearray(b"\x01\x02\x03"),
                                     np.array([1, 2, 3], dtype=np.int64)])
def test_other_values_assigned_to_numeric_array_fields_are_converted(payload):
    frame = carma_msgs.SimRadioFrame()
    frame.payload = payload
    assert msgs.serialize(frame) == msgs.serialize(carma_msgs.SimRadioFrame(payload=b"\x01\x02\x03"))


def test_primitive_runs_are_packed_with_one_struct_each():
    source = msgs.codec(carma_msgs.SimVehicleTruth).source
    encode = source.split("def decode")[0]
    # header stamp + frame_id length; vehicle_id length; the 15 fields after the strings
    assert encode.count(".pack(") == 3


def test_unsupported_primitives_are_reported_for_the_rosbags_fallback():
    fielddefs = {"x_msgs/msg/Wide": ([], [("text", (BASE, ("wstring", 0)))])}
    with pytest.raises(cdr.UnsupportedType, match="wstring"):
        cdr.compile_codec("x_msgs/msg/Wide", fielddefs, msgs.get_type, lambda data: None)


def test_types_without_a_codec_go_through_rosbags(monkeypatch):
    cls = carma_msgs.DriverStatus
    monkeypatch.setitem(msgs._codecs, cls.__msgtype__, None)
    monkeypatch.delitem(msgs._encoders, cls, raising=False)
    monkeypatch.delitem(msgs._decoders, cls, raising=False)
    msg = cls(name="/veh1/drivers/gnss", capabilities=["position"])
    raw = msgs.serialize(msg)
    assert msgs._encoders[cls] is not msgs.codec(cls)
    assert raw == reference_bytes(msg) and msgs.deserialize(raw, cls) == msg


@pytest.mark.parametrize("a, b, merged", [
    ((8, 0), (8, 0), (8, 0)), ((8, 4), (8, 0), (4, 0)), ((8, 6), (4, 2), (4, 2)),
    ((8, 1), (8, 2), (1, 0)), ((2, 0), (8, 4), (2, 0)),
])
def test_alignment_knowledge_merges_to_what_both_states_guarantee(a, b, merged):
    assert cdr._merge(a, b) == merged
