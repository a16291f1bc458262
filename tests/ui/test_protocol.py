"""Parsing and validation of rosbridge operations, and the encoders."""

from __future__ import annotations

import json

import pytest

from carma.ui import protocol as P


def test_decode_frame_refuses_what_is_not_one_json_object():
    with pytest.raises(P.ProtocolError, match="binary frame"):
        P.decode_frame(b"\x00\x01", 100)
    with pytest.raises(P.ProtocolError, match="limit is 100 bytes"):
        P.decode_frame('{"op": "publish", "msg": "' + "x" * 200 + '"}', 100)
    with pytest.raises(P.ProtocolError, match="limit is 100 bytes"):
        P.decode_frame('{"op":"' + "\u00e9" * 60 + '"}', 100)  # 60 characters, 120 bytes
    with pytest.raises(P.ProtocolError, match="not JSON"):
        P.decode_frame('{"op": "subscribe",', 100)
    with pytest.raises(P.ProtocolError, match="JSON list, not an object"):
        P.decode_frame("[1, 2]", 100)
    assert P.decode_frame('{"op": "x"}', 100) == {"op": "x"}


def test_parse_every_operation():
    assert P.parse_op({"op": "subscribe", "topic": "a/b", "id": "s", "throttle_rate": 100, "queue_length": 2,
                       "fragment_size": 1000, "compression": "none"}) == P.Subscribe("s", "/a/b", "", 100, 2)
    assert P.parse_op({"op": "unsubscribe", "topic": "/a"}) == P.Unsubscribe(None, "/a")
    assert P.parse_op({"op": "advertise", "topic": "/a", "type": "std_msgs/String", "latch": True,
                       "queue_size": 10}) == P.Advertise(None, "/a", "std_msgs/String")
    assert P.parse_op({"op": "unadvertise", "topic": "/a", "id": 3}) == P.Unadvertise(3, "/a")
    assert P.parse_op({"op": "publish", "topic": "/a", "msg": {"data": "x"}}) == P.Publish(None, "/a", {"data": "x"})
    assert P.parse_op({"op": "call_service", "service": "/s", "args": [1], "timeout": 2}) == \
        P.CallService(None, "/s", [1], "", 2.0)
    assert P.parse_op({"op": "call_service", "service": "/s", "args": None}).args == {}
    assert P.parse_op({"op": "service_response", "service": "/s", "values": {}, "result": False}).result is False
    auth = P.parse_op({"op": "auth", "mac": "m", "client": "c", "dest": "d", "rand": "r", "t": 5, "level": "admin",
                       "end": 9})
    assert auth == P.Auth(None, "m", "c", "d", "r", 5.0, "admin", 9.0)
    assert P.parse_op({"op": "set_level", "level": "warning"}) == P.SetLevel(None, "warning")
    assert isinstance(P.parse_op({"op": "advertise_service", "service": "/s", "type": "x"}), P.Unsupported)


@pytest.mark.parametrize("frame, words", [
    ({"op": 3}, "no 'op'"),
    ({"op": "subscribe"}, "subscribe: 'topic' is required"),
    ({"op": "subscribe", "topic": 5}, "subscribe: 'topic' must be a non-empty string, got 5"),
    ({"op": "subscribe", "topic": "/a", "throttle_rate": 1.5}, "'throttle_rate' must be a non-negative integer"),
    ({"op": "subscribe", "topic": "/a", "queue_length": True}, "'queue_length' must be a non-negative integer"),
    ({"op": "subscribe", "topic": "/a", "compression": "png"}, "'compression' 'png' is not supported"),
    ({"op": "publish", "topic": "/a", "msg": [1]}, "publish: 'msg' must be an object"),
    ({"op": "call_service", "service": "/s", "args": "x"}, "'args' must be an object or a list"),
    ({"op": "call_service", "service": "/s", "timeout": 0}, "'timeout' must be > 0 s"),
    ({"op": "auth", "mac": 1}, "auth: 'mac' must be a string"),
    ({"op": "auth", "mac": "m", "client": "", "dest": "", "rand": "", "level": "", "t": "now"}, "'t' must be a number"),
    ({"op": "set_level", "level": "loud"}, "'level' must be one of none, error, warning, info"),
    ({"op": "subscribe", "topic": "/a", "id": [1]}, "'id' must be a string or a number"),
    ({"op": "dance", "id": 4}, "unknown op 'dance'"),
])
def test_errors_name_the_op_and_the_field(frame, words):
    with pytest.raises(P.ProtocolError) as info:
        P.parse_op(frame)
    assert words in str(info.value)
    if "id" in frame and not isinstance(frame["id"], list):
        assert info.value.op_id == frame["id"]


def test_encoders():
    assert json.loads(P.status_frame("error", "bad", 4)) == {"op": "status", "level": "error", "msg": "bad", "id": 4}
    assert "id" not in json.loads(P.status_frame("info", "hello"))
    assert json.loads(P.publish_frame("/a", {"x": None})) == {"op": "publish", "topic": "/a", "msg": {"x": None}}
    assert json.loads(P.service_response_frame("/s", "c", "no", False)) == {
        "op": "service_response", "service": "/s", "values": "no", "result": False, "id": "c"}
