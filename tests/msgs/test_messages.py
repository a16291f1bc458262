"""Every defined message and service part round-trips through CDR and the JSON form."""

import json

import numpy as np
import pytest

from carma import msgs
from carma.msgs import MessageError, carma_msgs

# Node types in rosbags' field descriptions.
BASE, NAME, ARRAY, SEQUENCE = 1, 2, 3, 4

SAMPLE = {
    "bool": True, "byte": 7, "char": 65, "int8": -5, "uint8": 200, "int16": -300, "uint16": 60000,
    "int32": -70000, "uint32": 4_000_000_000, "int64": -(2**40), "uint64": 2**50,
    "float32": 1.5, "float64": -2.25, "string": "carma é", "wstring": "w",
}


def sample_value(desc):
    node, info = desc
    if node == BASE:
        return SAMPLE[info[0]]
    if node == NAME:
        return sample_message(info)
    (subnode, subinfo), size = info
    count = size if node == ARRAY else 2
    return [sample_value((subnode, subinfo)) for _ in range(count)]


def sample_message(typename):
    cls = msgs.get_type(typename)
    _consts, fields = msgs._store.fielddefs[cls.__msgtype__]
    return cls(**{name: sample_value(desc) for name, desc in fields})


ALL = msgs.all_types()


def test_the_package_defines_messages():
    assert "carma_msgs/msg/DriverStatus" in ALL and "carma_msgs/srv/GetStatus_Request" in ALL


@pytest.mark.parametrize("typename", ALL)
def test_cdr_round_trip(typename):
    msg = sample_message(typename)
    data = msgs.serialize(msg)
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation
    back = msgs.deserialize(data, typename)
    assert type(back) is type(msg)
    assert back == msg


@pytest.mark.parametrize("typename", ALL)
def test_json_round_trip(typename):
    msg = sample_message(typename)
    text = json.dumps(msgs.to_dict(msg))
    assert msgs.from_dict(typename, json.loads(text)) == msg


@pytest.mark.parametrize("typename", ALL)
def test_defaults_construct_and_serialise(typename):
    cls = msgs.get_type(typename)
    assert msgs.deserialize(msgs.serialize(cls()), typename) == cls()


def test_numeric_arrays_are_numpy_and_accept_lists_and_bytes():
    frame = carma_msgs.SimRadioFrame(payload=b"\x01\x02")
    assert isinstance(frame.payload, np.ndarray) and frame.payload.dtype == np.uint8
    assert frame.payload.tobytes() == b"\x01\x02"
    assert msgs.to_dict(frame)["payload"] == "AQI="


def test_constants_are_class_attributes():
    assert carma_msgs.DriverStatus.FAULT == 3
    assert carma_msgs.SystemAlert.DRIVERS_READY == 5


def test_stamp_helpers():
    t = msgs.stamp(12.25)
    assert (t.sec, t.nanosec) == (12, 250_000_000)
    assert msgs.to_seconds(t) == 12.25


@pytest.mark.parametrize("data, message", [
    ({"nope": 1}, "unknown field 'nope'"),
    ({"status": "x"}, "status: expected an integer"),
    ({"status": 300}, "status: 300 out of range for uint8"),
    ({"capabilities": "gnss"}, "capabilities: expected an array"),
    ({"header": {"stamp": {"sec": "now"}}}, r"header.stamp.sec: expected an integer"),
])
def test_from_dict_rejections_name_the_field(data, message):
    with pytest.raises(MessageError, match=message):
        msgs.from_dict(carma_msgs.DriverStatus, data)


def test_unknown_type():
    with pytest.raises(MessageError, match="unknown message type"):
        msgs.get_type("carma_msgs/msg/DoesNotExist")


def test_truncated_cdr_is_a_message_error():
    data = msgs.serialize(carma_msgs.DriverStatus(name="abc", capabilities=["x"]))
    with pytest.raises(MessageError, match="cannot deserialise"):
        msgs.deserialize(data[:10], carma_msgs.DriverStatus)


def test_definition_text_for_mcap_schemas():
    text = msgs.definition_text(carma_msgs.SimObjectList)
    assert "carma_msgs/SimObject[] objects" in text and "MSG: carma_msgs/SimObject" in text


def test_stamps_of_one_time_are_equal_but_never_shared() -> None:
    a, b = msgs.stamp(7.1), msgs.stamp(7.1)
    assert (a.sec, a.nanosec) == (b.sec, b.nanosec) == (7, 100_000_000) and a is not b
    h1, h2 = msgs.header(7.1), msgs.header(7.1, "map")
    assert h1.stamp is not h2.stamp and (h2.stamp.sec, h2.stamp.nanosec, h2.frame_id) == (7, 100_000_000, "map")
    b.sec = 99  # a receiver editing its own copy changes no other message
    assert msgs.stamp(7.1).sec == 7 and h1.stamp.sec == 7


def test_stamp_table_gives_what_the_conversion_gives_for_many_times() -> None:
    import math as _math

    def direct(t):
        sec = _math.floor(t)
        nanosec = int(round((t - sec) * 1e9))
        if nanosec >= 1_000_000_000:
            sec, nanosec = sec + 1, nanosec - 1_000_000_000
        return int(sec), nanosec

    times = [k * 0.1 for k in range(1000)] + [2.9999999999, -1.25, 1e9 + 0.123456789, 5, np.float64(3.3)]
    for t in times + times:  # the second pass reads the table (which is emptied when full)
        s = msgs.stamp(t)
        assert (s.sec, s.nanosec) == direct(t) and type(s.sec) is int and type(s.nanosec) is int
    with pytest.raises(ValueError):
        msgs.stamp(float("nan"))


def test_array_fields_are_converted_unless_already_of_their_dtype() -> None:
    cov = np.arange(9, dtype=np.float64)
    msg = carma_msgs.HostState(position_covariance=cov)
    assert msg.position_covariance is cov  # the right array is kept, not copied
    msg = carma_msgs.HostState(position_covariance=list(range(9)))
    assert msg.position_covariance.dtype == np.float64
    msg = carma_msgs.HostState(position_covariance=np.arange(9, dtype=">f8"))
    assert msg.position_covariance.dtype == np.float64 and msg.position_covariance.dtype.isnative
    assert carma_msgs.V2xFrame(payload=b"\x01\x02").payload.tolist() == [1, 2]
