"""The inbound parser decodes each distinct payload once per process and gives every
receiver messages of its own, equal to decoding the bytes itself."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from carma.core import Context, Node
from carma.environment.v2x import DecodeError, J2735Codec, convert, inbound, tables
from carma.environment.v2x.inbound import CONVERTERS, InboundParser, Recipe
from carma.environment.v2x.node import BsmConfig, BsmGenerator, MessageNode
from carma.msgs import carma_msgs, is_message

from .conftest import load_vectors

START_S = 1_700_000_000.0
VECTORS = {v["type"]: bytes.fromhex(v["hex"]) for v in load_vectors()}


def _host(t: float) -> Any:
    host = carma_msgs.HostState(latitude_deg=38.95 + 2e-6 * t, longitude_deg=-77.15, altitude_m=80.0,
                                heading_deg=0.0, speed_mps=25.0, accel_mps2=0.5, yaw_rate_rps=0.01,
                                position_valid=True, speed_valid=True)
    host.position_covariance[0] = 0.25
    host.position_covariance[4] = 0.09
    return host


def _bsm_with_history() -> bytes:
    """A host BSM after 20 s of driving: part II with path prediction and 15 crumbs."""
    gen = BsmGenerator(BsmConfig(), np.random.default_rng(1))
    payload = b""
    for k in range(200):
        payload = gen.encode(_host(0.1 * k), START_S + 0.1 * k)
    return payload


def _path(recipient: str = "") -> bytes:
    """A MobilityPath frame with a 30-point trajectory."""
    msg = carma_msgs.MobilityPath()
    h = msg.m_header
    h.sender_id, h.recipient_id, h.sender_bsm_id = "veh9", recipient, "0A0B0C0D"
    h.plan_id, h.timestamp_ms = "00000000-0000-0000-0000-000000000000", 1_700_000_000_000
    msg.location = carma_msgs.MobilityLocation(ecef_x_m=1.1e6, ecef_y_m=-4.8e6, ecef_z_m=4.0e6, known=True,
                                               timestamp_ms=1_700_000_000_000)
    msg.trajectory = [carma_msgs.MobilityLocation(ecef_x_m=1.1e6 + 2.5 * i, ecef_y_m=-4.8e6 + i, ecef_z_m=4.0e6,
                                                  known=True, timestamp_ms=1_700_000_000_000 + 100 * i)
                      for i in range(1, 31)]
    return J2735Codec().encode({"messageId": tables.MOBILITY_PATH, "value": convert.path_to_raw(msg)})


PAYLOADS = {**VECTORS, "BSM+history": _bsm_with_history(), "MobilityPath+30": _path()}


def _direct(codec: J2735Codec, payload: bytes, now_s: float) -> tuple[str, list[Any]] | None:
    """What the parser did before it had a cache: decode, then convert at ``now_s``."""
    frame = codec.decode(payload)
    if frame["messageId"] == tables.TRAVELER_INFORMATION:
        return "tim", convert.tim_to_overrides(frame["value"], now_s)
    kind, fn = CONVERTERS[frame["messageId"]]
    return kind, [fn(frame["value"], now_s)]


def _mutable_parts(msg: Any, out: list[Any]) -> list[Any]:
    """Every message, list and array object reachable from ``msg``."""
    out.append(msg)
    for name in type(msg).__dataclass_fields__:
        value = getattr(msg, name)
        if is_message(value):
            _mutable_parts(value, out)
        elif isinstance(value, list):
            out.append(value)
            for item in value:
                if is_message(item):
                    _mutable_parts(item, out)
        elif isinstance(value, np.ndarray):
            out.append(value)
    return out


@pytest.mark.parametrize("name", sorted(PAYLOADS))
def test_every_receiver_gets_what_decoding_the_bytes_gives(codec: J2735Codec, name: str) -> None:
    parsers = [InboundParser(codec) for _ in range(3)]
    for i, now_s in enumerate((START_S + 0.0021, START_S + 0.0029, START_S + 7.5)):
        parsed = parsers[i].parse(PAYLOADS[name], now_s)
        assert parsed is not None
        assert (parsed.kind, parsed.messages) == _direct(codec, PAYLOADS[name], now_s)


@pytest.mark.parametrize("name", sorted(PAYLOADS))
def test_receivers_share_no_mutable_object(codec: J2735Codec, name: str) -> None:
    a = InboundParser(codec).parse(PAYLOADS[name], START_S)
    b = InboundParser(codec).parse(PAYLOADS[name], START_S)
    assert a is not None and b is not None
    parts_a = [p for m in a.messages for p in _mutable_parts(m, [])]
    parts_b = {id(p) for m in b.messages for p in _mutable_parts(m, [])}
    assert parts_a and not any(id(p) in parts_b for p in parts_a)


def _scribble(msg: Any) -> None:
    """Change every field a careless consumer could change, in place."""
    for part in _mutable_parts(msg, []):
        if isinstance(part, list):
            part.append(part[0] if part else "x")
        elif isinstance(part, np.ndarray):
            part[...] = 0
        elif hasattr(part, "sec"):  # builtin_interfaces/Time
            part.sec += 1000
        else:
            for name in type(part).__dataclass_fields__:
                value = getattr(part, name)
                if isinstance(value, bool):
                    setattr(part, name, not value)
                elif isinstance(value, (int, float)):
                    setattr(part, name, value + 1)
                elif isinstance(value, str):
                    setattr(part, name, value + "!")


@pytest.mark.parametrize("name", sorted(PAYLOADS))
def test_one_receiver_editing_its_messages_changes_nothing_for_another(codec: J2735Codec, name: str) -> None:
    first = InboundParser(codec).parse(PAYLOADS[name], START_S)
    assert first is not None
    for msg in first.messages:
        _scribble(msg)
    second = InboundParser(codec).parse(PAYLOADS[name], START_S)
    assert second is not None and second.messages == _direct(codec, PAYLOADS[name], START_S)[1]
    assert second.messages != first.messages


class CountingCodec(J2735Codec):
    def __init__(self) -> None:
        super().__init__()
        self.decodes = 0

    def decode(self, data: bytes) -> dict[str, Any]:
        self.decodes += 1
        return super().decode(data)


def test_a_payload_is_decoded_once_for_all_receivers_of_one_codec() -> None:
    codec = CountingCodec()
    payload = PAYLOADS["BSM+history"]
    for k in range(19):
        InboundParser(codec).parse(payload, START_S + 0.001 * k)
    assert codec.decodes == 1
    stats = inbound.cache_stats(codec)
    assert (stats["misses"], stats["entries"]) == (1, 1)
    InboundParser(CountingCodec()).parse(payload, START_S)  # another codec: its own cache
    assert codec.decodes == 1


def test_the_cache_is_bounded_oldest_entry_out_first(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(inbound, "CACHE_ENTRIES", 3)
    codec = CountingCodec()
    parser = InboundParser(codec)
    gen = BsmGenerator(BsmConfig(), np.random.default_rng(2))
    payloads = [gen.encode(_host(0.1 * k), START_S + 0.1 * k) for k in range(5)]
    for p in payloads[:4]:  # the fourth evicts the first
        parser.parse(p, START_S)
    assert inbound.cache_stats(codec)["entries"] == 3 and codec.decodes == 4
    for p in payloads[1:4]:
        parser.parse(p, START_S)
    assert codec.decodes == 4
    parser.parse(payloads[0], START_S)  # decoded again, evicting payloads[1]
    parser.parse(payloads[1], START_S)
    assert codec.decodes == 6 and inbound.cache_stats(codec)["entries"] == 3


def test_a_bad_payload_fails_the_same_way_for_every_receiver() -> None:
    codec = CountingCodec()
    errors = []
    for _ in range(3):
        with pytest.raises(DecodeError) as info:
            InboundParser(codec).parse(b"\x00\x14\x25\x06", START_S)
        errors.append(info.value)
    assert codec.decodes == 1
    assert len({str(e) for e in errors}) == 1 and len({id(e) for e in errors}) == 3
    assert errors[0].bit_offset == errors[1].bit_offset and errors[0].path == errors[1].path


def test_a_tim_expires_counting_from_each_reception(codec: J2735Codec) -> None:
    if "TIM" not in VECTORS:
        pytest.skip("shared vectors not present")
    early = InboundParser(codec).parse(VECTORS["TIM"], START_S)
    late = InboundParser(codec).parse(VECTORS["TIM"], START_S + 30.0)
    assert early is not None and late is not None
    assert [o.expiry_s + 30.0 for o in early.messages] == [o.expiry_s for o in late.messages]


def test_a_recipe_refuses_a_value_it_could_not_share() -> None:
    msg = carma_msgs.MobilityOperation()
    msg.strategy = {"not": "immutable"}  # type: ignore[assignment]
    with pytest.raises(TypeError, match="MobilityOperation.strategy: cannot share a dict"):
        Recipe(msg)


class Listener(Node):
    """Subscribes one vehicle's decoded BSMs and mobility paths."""

    def on_configure(self) -> None:
        self.bsms: list[Any] = []
        self.paths: list[Any] = []
        env = f"/{self.name}/environment"
        self.create_subscription(carma_msgs.BSM, f"{env}/bsm_inbound", self.bsms.append)
        self.create_subscription(carma_msgs.MobilityPath, f"{env}/mobility_path_inbound", self.paths.append)
        self.radio = self.create_publisher(carma_msgs.V2xFrame, f"/{self.name}/drivers/comms/inbound")

    def receive(self, payload: bytes) -> None:
        self.radio.publish(carma_msgs.V2xFrame(psid=0x20, channel="dsrc", peer_id="veh9",
                                               payload=np.frombuffer(payload, dtype=np.uint8)))


def test_two_vehicles_hearing_one_frame_get_their_own_messages() -> None:
    ctx = Context.simulated(seed=7, start_s=START_S)
    nodes = {v: ctx.add_node(MessageNode, "message", namespace=f"/{v}/environment") for v in ("veh1", "veh2")}
    listeners = {v: ctx.add_node(Listener, v, namespace="/test") for v in ("veh1", "veh2")}
    payload = PAYLOADS["BSM+history"]
    listeners["veh1"].receive(payload)
    ctx.spin_for(0.01)
    listeners["veh2"].receive(payload)
    ctx.spin_for(0.01)
    (one,), (two,) = listeners["veh1"].bsms, listeners["veh2"].bsms
    assert one is not two and one.header.stamp != two.header.stamp
    _scribble(one)
    expected = _direct(J2735Codec(), payload, START_S + 0.01)[1][0]
    assert two == expected
    assert all(n.counts["decode_errors"] == 0 for n in nodes.values())


def test_a_mobility_message_for_another_vehicle_is_dropped_unbuilt() -> None:
    ctx = Context.simulated(seed=7, start_s=START_S)
    nodes = {v: ctx.add_node(MessageNode, "message", namespace=f"/{v}/environment") for v in ("veh1", "veh2")}
    listeners = {v: ctx.add_node(Listener, v, namespace="/test") for v in ("veh1", "veh2")}
    for listener in listeners.values():
        listener.receive(_path(recipient="veh2"))
    ctx.spin_for(0.01)
    assert listeners["veh1"].paths == [] and nodes["veh1"].counts["ignored"] == 1
    (got,) = listeners["veh2"].paths
    assert got.m_header.recipient_id == "veh2" and len(got.trajectory) == 30
    assert nodes["veh2"].counts["ignored"] == 0
