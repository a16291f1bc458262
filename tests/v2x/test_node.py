"""The Message node: host BSM at 10 Hz, inbound parsing and routing, outgoing mobility."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from carma.core import Context, Node
from carma.environment.v2x import J2735Codec, tables
from carma.environment.v2x.node import BsmConfig, BsmGenerator, MessageNode
from carma.msgs import carma_msgs

from .conftest import load_vectors

START_S = 1_700_000_000.0
VECTORS = {v["type"]: bytes.fromhex(v["hex"]) for v in load_vectors()}


def host_state(t: float) -> Any:
    host = carma_msgs.HostState(
        latitude_deg=38.95 + 1e-6 * t, longitude_deg=-77.15, altitude_m=80.0, heading_deg=0.0,
        speed_mps=10.0, accel_mps2=0.5, yaw_rate_rps=0.0, position_valid=True, speed_valid=True,
    )
    host.position_covariance[0] = 0.25
    host.position_covariance[4] = 0.09
    return host


class Harness(Node):
    """Feeds host state and radio frames, records what the Message node publishes."""

    def on_configure(self) -> None:
        self.sent: list[Any] = []
        self.got: dict[str, list[Any]] = {}
        self.create_subscription(carma_msgs.V2xFrame, "/veh1/drivers/comms/outbound", self.sent.append)
        self.host_pub = self.create_publisher(carma_msgs.HostState, "/veh1/environment/host_state")
        self.radio = self.create_publisher(carma_msgs.V2xFrame, "/veh1/drivers/comms/inbound")
        self.request_out = self.create_publisher(carma_msgs.MobilityRequest, "/veh1/environment/mobility_request_outbound")
        for topic, msg_type in [
            ("bsm_inbound", carma_msgs.BSM), ("spat_inbound", carma_msgs.Spat), ("map_inbound", carma_msgs.Map),
            ("route_overrides", carma_msgs.RouteOverride),
            ("mobility_request_inbound", carma_msgs.MobilityRequest),
            ("mobility_response_inbound", carma_msgs.MobilityResponse),
            ("mobility_path_inbound", carma_msgs.MobilityPath),
            ("mobility_operation_inbound", carma_msgs.MobilityOperation),
        ]:
            self.got[topic] = []
            self.create_subscription(msg_type, f"/veh1/environment/{topic}", self.got[topic].append)
        self.feed_host = True
        self.create_timer(0.05, self.tick)

    def tick(self) -> None:
        if self.feed_host:
            self.host_pub.publish(host_state(self.now() - START_S))

    def receive(self, payload: bytes) -> None:
        frame = carma_msgs.V2xFrame(psid=0x20, channel="dsrc", peer_id="other")
        frame.payload = np.frombuffer(payload, dtype=np.uint8).copy()
        self.radio.publish(frame)


@pytest.fixture()
def setup() -> tuple[Context, MessageNode, Harness]:
    ctx = Context.simulated(seed=7, start_s=START_S)
    node = ctx.add_node(MessageNode, "message", namespace="/veh1/environment", params={"bsm_id_rotation_s": 60.0})
    harness = ctx.add_node(Harness, "harness", namespace="/test")
    return ctx, node, harness


def _bsms(codec: J2735Codec, frames: list[Any]) -> list[dict[str, Any]]:
    out = []
    for frame in frames:
        decoded = codec.decode(bytes(frame.payload))
        if decoded["messageId"] == tables.BASIC_SAFETY_MESSAGE:
            out.append(decoded["value"])
    return out


def test_host_bsm_is_sent_at_10_hz(setup: Any, codec: J2735Codec) -> None:
    ctx, node, harness = setup
    ctx.spin_for(5.0)
    assert 49 <= len(_bsms(codec, harness.sent)) <= 51
    assert all(f.psid == tables.PSID_BSM and f.channel == "dsrc" for f in harness.sent)


def test_bsm_follows_j2945_conventions(setup: Any, codec: J2735Codec) -> None:
    ctx, node, harness = setup
    ctx.spin_for(2.0)
    bsms = _bsms(codec, harness.sent)
    counts = [b["coreData"]["msgCnt"] for b in bsms]
    assert all((b - a) % 128 == 1 for a, b in zip(counts, counts[1:]))
    last = bsms[-1]["coreData"]
    sent_at = harness.sent[-1].header.stamp
    assert last["secMark"] == round(((sent_at.sec + sent_at.nanosec * 1e-9) % 60) * 1000) % 60000
    assert last["speed"] == 500 and last["heading"] == 0
    assert last["accuracy"] == {"semiMajor": 10, "semiMinor": 6, "orientation": 16384}
    assert last["size"] == {"width": 190, "length": 490}
    assert bsms[-1]["partII"][0]["partII-Id"] == 0


def test_msg_count_rolls_over_at_127() -> None:
    gen = BsmGenerator(BsmConfig(), np.random.default_rng(3))
    counts = [gen.bsm_msg(host_state(0.0), 100.0 + 0.1 * i).msg_count for i in range(200)]
    assert max(counts) == 127 and min(counts) == 0
    assert all((b - a) % 128 == 1 for a, b in zip(counts, counts[1:]))


def test_temporary_id_rotates_and_is_the_mobility_host_bsm_id(setup: Any, codec: J2735Codec) -> None:
    ctx, node, harness = setup
    ctx.spin_for(1.0)
    first = _bsms(codec, harness.sent)[-1]["coreData"]["id"]
    request = carma_msgs.MobilityRequest(strategy="Carma/Platooning", urgency=10, strategy_params="a=1")
    request.m_header.recipient_id = ""
    request.location = carma_msgs.MobilityLocation(ecef_x_m=1.0e6, ecef_y_m=-4.8e6, ecef_z_m=4.0e6, known=True)
    harness.request_out.publish(request)
    ctx.spin_for(0.05)
    mobility = [codec.decode(bytes(f.payload)) for f in harness.sent if f.psid == tables.PSID_MOBILITY]
    assert mobility[-1]["value"]["header"]["hostBSMId"] == first
    header = mobility[-1]["value"]["header"]
    assert header["hostStaticId"] == "veh1" and header["targetStaticId"] == "UNSET"
    assert len(header["planId"]) == 36 and len(header["timestamp"]) == 19
    ctx.spin_for(61.0)
    assert _bsms(codec, harness.sent)[-1]["coreData"]["id"] != first


def test_no_bsm_without_fresh_host_state(setup: Any, codec: J2735Codec) -> None:
    ctx, node, harness = setup
    harness.feed_host = False
    ctx.spin_for(2.0)
    assert harness.sent == []


@pytest.mark.parametrize(
    ("vector", "topic"),
    [
        ("BSM", "bsm_inbound"),
        ("SPAT", "spat_inbound"),
        ("MAP", "map_inbound"),
        ("TIM", "route_overrides"),
        ("MobilityResponse", None),
        ("MobilityPath", None),
        ("MobilityOperation", None),
    ],
)
def test_inbound_frames_are_routed(setup: Any, vector: str, topic: str | None) -> None:
    if vector not in VECTORS:
        pytest.skip("shared vectors not present")
    ctx, node, harness = setup
    harness.receive(VECTORS[vector])
    ctx.spin_for(0.05)
    if topic is None:
        # Addressed to USDOT-45095, not to veh1 and not broadcast: dropped by the recipient rule.
        assert node.counts["ignored"] == 1
        assert all(not v for k, v in harness.got.items() if k.startswith("mobility"))
    else:
        assert len(harness.got[topic]) == 1


def test_mobility_for_our_static_id_is_delivered(codec: J2735Codec) -> None:
    if "MobilityOperation" not in VECTORS:
        pytest.skip("shared vectors not present")
    ctx = Context.simulated(seed=7, start_s=START_S)
    node = ctx.add_node(MessageNode, "message", namespace="/veh1/environment", params={"static_id": "USDOT-45095"})
    harness = ctx.add_node(Harness, "harness", namespace="/test")
    harness.receive(VECTORS["MobilityOperation"])
    ctx.spin_for(0.05)
    got = harness.got["mobility_operation_inbound"]
    assert len(got) == 1 and got[0].strategy == "Carma/Platooning"
    assert node.counts["decode_errors"] == 0


def test_bad_frames_are_counted_logged_and_do_not_stop_traffic(setup: Any) -> None:
    if "BSM" not in VECTORS:
        pytest.skip("shared vectors not present")
    ctx, node, harness = setup
    for _ in range(20):
        harness.receive(b"\x00\x14\x25\x06")
    harness.receive(VECTORS["BSM"])
    ctx.spin_for(0.05)
    assert node.counts["decode_errors"] == 20
    assert len(harness.got["bsm_inbound"]) == 1
    assert node._suppressed == 19  # one warning logged, the rest rate-limited


class OutboundWatcher(Node):
    """A second subscriber of the outbound mobility topic (the metrics node is one in a session)."""

    def on_configure(self) -> None:
        self.seen: list[tuple[Any, tuple[str, str, str, int]]] = []
        self.create_subscription(carma_msgs.MobilityRequest, "/veh1/environment/mobility_request_outbound",
                                 self.on_request)

    def on_request(self, msg: Any) -> None:
        h = msg.m_header
        self.seen.append((msg, (h.sender_id, h.sender_bsm_id, h.plan_id, h.timestamp_ms)))


@pytest.mark.parametrize("watcher_first", [True, False])
def test_outbound_mobility_is_never_mutated(codec: J2735Codec, watcher_first: bool) -> None:
    """The Message node fills the sender, BSM id, time and plan id on its own copy: every
    subscriber of the outbound topic, before or after it, sees the message as published."""
    ctx = Context.simulated(seed=7, start_s=START_S)
    before = ctx.add_node(OutboundWatcher, "before", namespace="/test") if watcher_first else None
    ctx.add_node(MessageNode, "message", namespace="/veh1/environment")
    harness = ctx.add_node(Harness, "harness", namespace="/test")
    after = ctx.add_node(OutboundWatcher, "after", namespace="/test")
    ctx.spin_for(0.5)  # a BSM id exists
    request = carma_msgs.MobilityRequest(strategy="Carma/Platooning", urgency=10, strategy_params="a=1")
    request.location = carma_msgs.MobilityLocation(ecef_x_m=1.0e6, ecef_y_m=-4.8e6, ecef_z_m=4.0e6, known=True)
    assert request.m_header.sender_id == "" and request.m_header.plan_id == "" and request.m_header.timestamp_ms == 0
    harness.request_out.publish(request)
    ctx.spin_for(0.05)
    sent = [codec.decode(bytes(f.payload)) for f in harness.sent if f.psid == tables.PSID_MOBILITY]
    header = sent[-1]["value"]["header"]
    assert header["hostStaticId"] == "veh1" and len(header["planId"]) == 36 and header["hostBSMId"] != "00000000"
    for watcher in [w for w in (before, after) if w is not None]:
        [(msg, fields)] = watcher.seen
        assert msg is request and fields == ("", "", "", 0)
    h = request.m_header
    assert (h.sender_id, h.sender_bsm_id, h.plan_id, h.timestamp_ms) == ("", "", "", 0)


def test_bsm_sec_mark_is_the_time_of_the_state_it_describes() -> None:
    """A host state one step older than the send time is dated by its own stamp: a receiver
    that dated it by the send time would place the sender speed x 0.1 s behind."""
    from carma.msgs import stamp

    gen = BsmGenerator(BsmConfig(), np.random.default_rng(3))
    host = host_state(0.0)
    host.header.stamp = stamp(125.4)
    assert gen.bsm_msg(host, 125.5).sec_mark_ms == 5400
    host.header.stamp = stamp(0.0)  # no stamp: the send time
    assert gen.bsm_msg(host, 125.5).sec_mark_ms == 5500
    host.header.stamp = stamp(126.0)  # a stamp after the send time is not believed
    assert gen.bsm_msg(host, 125.5).sec_mark_ms == 5500
