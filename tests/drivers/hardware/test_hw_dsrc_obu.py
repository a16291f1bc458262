"""The DSRC OBU driver against a fake OBU on 127.0.0.1 UDP (immediate-forward envelopes, raw frames)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.hardware.dsrc_obu import ObuFormatError, decode_datagram, encode_envelope, message_id_of
from carma.msgs import carma_msgs, header
from driver_contract import CONTRACT_CHECKS, DriverHarness
from hw_devices import UdpDevice, free_udp_port

VECTORS = json.loads((Path(__file__).resolve().parents[2] / "v2x" / "data" / "extra_vectors.json").read_text())
BSM = bytes.fromhex(next(v["hex"] for v in VECTORS if v["type"] == "BSM"))
#: A CARMA MobilityOperation-shaped frame (messageId 243); the driver never looks past the id.
MOBILITY = bytes([0x00, 0xF3, 0x10]) + b"\x42" * 40


def test_message_ids() -> None:
    assert message_id_of(BSM) == 20 and message_id_of(MOBILITY) == 243
    with pytest.raises(ObuFormatError):
        message_id_of(b"\x00")


def test_envelope_round_trip() -> None:
    from carma.drivers.hardware.dsrc_obu import DEFAULT_OBU_MESSAGES

    text = encode_envelope("BSM", DEFAULT_OBU_MESSAGES["BSM"], BSM)
    lines = text.decode().splitlines()
    assert lines[:4] == ["Version=0.7", "Type=BSM", "PSID=0x20", "Priority=7"]
    assert "TxChannel=172" in lines and lines[-1] == f"Payload={BSM.hex()}"
    assert decode_datagram(text, "auto") == (BSM, 0x20)
    assert decode_datagram(BSM, "auto") == (BSM, None)
    for bad in (b"Version=0.7\nType=BSM\n", b"Payload=zz\n", b""):
        with pytest.raises(ObuFormatError):
            decode_datagram(bad, "auto")


# ----------------------------------------------------------------------- fake OBU

DRIVER_PORT = free_udp_port()
OBU_PORT = free_udp_port()


def _forwarded(now: float) -> list[bytes]:
    """The OBU forwards what it hears: a neighbour's BSM (raw) and a mobility message (enveloped)."""
    from carma.drivers.hardware.dsrc_obu import DEFAULT_OBU_MESSAGES

    return [BSM, encode_envelope("MobilityOperation", DEFAULT_OBU_MESSAGES["MobilityOperation"], MOBILITY)]


def start_fake_obu(ctx: Context, vehicle: str, port: int = DRIVER_PORT, listen_port: int = OBU_PORT) -> UdpDevice:
    return ctx.add_node(UdpDevice, "obu", "/test", {"port": port, "listen_port": listen_port,
                                                    "datagrams": _forwarded, "period_s": 0.1})


OBU_PARAMS = {"obu_host": "127.0.0.1", "obu_port": OBU_PORT, "listen_port": DRIVER_PORT, "rx_rate_hz": 5.0}
HARNESS = DriverHarness("hw_dsrc_obu", "hw_dsrc_obu", "dsrc", frozenset({"comms", "dsrc"}), start_fake_obu,
                        OBU_PARAMS)


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
def test_hw_dsrc_contract(check) -> None:
    check(HARNESS)


class _Radio(Node):
    def on_configure(self) -> None:
        self.inbound: list[Any] = []
        self.out = self.create_publisher(carma_msgs.V2xFrame, "/veh1/drivers/comms/outbound")
        self.create_subscription(carma_msgs.V2xFrame, "/veh1/drivers/comms/inbound", self.inbound.append)

    def send(self, payload: bytes, psid: int, channel: str = "dsrc") -> None:
        self.out.publish(carma_msgs.V2xFrame(header=header(self.now()), psid=psid, channel=channel,
                                             payload=np.frombuffer(payload, dtype=np.uint8)))


def _rig(**params: Any) -> tuple[Context, UdpDevice, Any, _Radio]:
    from carma.drivers.registry import load_driver

    driver_port, obu_port = free_udp_port(), free_udp_port()
    ctx = Context.simulated(seed=2)
    obu = start_fake_obu(ctx, "veh1", driver_port, obu_port)
    driver = ctx.add_node(load_driver("hw_dsrc_obu"), "dsrc", "/veh1/drivers",
                          {**OBU_PARAMS, "obu_port": obu_port, "listen_port": driver_port, "post_timeout_s": 1.0,
                           **params})
    radio = ctx.add_node(_Radio, "radio", "/test")
    return ctx, obu, driver, radio


def test_transmit_in_the_envelope_with_the_message_settings() -> None:
    ctx, obu, driver, radio = _rig()
    try:
        ctx.spin_for(0.5)
        radio.send(BSM, 0x20)
        radio.send(MOBILITY, 0xBFEE)
        radio.send(BSM, 0x20, channel="cellular")  # not this radio's
        ctx.spin_for(0.1)
        assert len(obu.received) == 2 and driver.tx_frames == 2
        bsm, mobility = (dict(line.split("=", 1) for line in d.decode().splitlines()) for d in obu.received)
        assert (bsm["Type"], bsm["PSID"], bsm["TxChannel"], bsm["Payload"]) == ("BSM", "0x20", "172", BSM.hex())
        assert (mobility["Type"], mobility["PSID"]) == ("MobilityOperation", "0xBFEE")
    finally:
        ctx.shutdown()


def test_per_message_settings_and_raw_transmit() -> None:
    ctx, obu, _driver, radio = _rig(messages={"SPAT": {"message_id": 19, "psid": 0x8002, "priority": 5,
                                                       "channel": 183}})
    try:
        ctx.spin_for(0.5)
        radio.send(bytes([0x00, 0x13, 0x01, 0x02]), 0x8002)
        radio.send(BSM, 0x20)  # no longer in the table: the frame's PSID, default settings
        ctx.spin_for(0.1)
        spat, bsm = (dict(line.split("=", 1) for line in d.decode().splitlines()) for d in obu.received)
        assert (spat["Type"], spat["PSID"], spat["Priority"], spat["TxChannel"]) == ("SPAT", "0x8002", "5", "183")
        assert (bsm["Type"], bsm["PSID"]) == ("MSG20", "0x20")
    finally:
        ctx.shutdown()
    ctx, obu, _driver, radio = _rig(tx_format="raw")
    try:
        ctx.spin_for(0.5)
        radio.send(BSM, 0x20)
        ctx.spin_for(0.1)
        assert obu.received == [BSM]
    finally:
        ctx.shutdown()


def test_receive_raw_and_enveloped_with_psids() -> None:
    ctx, _obu, driver, radio = _rig()
    try:
        ctx.spin_for(1.0)
        assert len(radio.inbound) >= 18
        by_psid = {f.psid: bytes(f.payload) for f in radio.inbound}
        assert by_psid == {0x20: BSM, 0xBFEE: MOBILITY}
        assert all(f.channel == "dsrc" for f in radio.inbound)
        assert driver.health.state.name == "OPERATIONAL"
    finally:
        ctx.shutdown()


def test_garbage_udp_is_counted_logged_once_and_never_crashes() -> None:
    ctx, obu, driver, radio = _rig()
    warnings: list[str] = []
    driver.errors._log = warnings.append
    try:
        ctx.spin_for(0.5)
        for _ in range(50):
            obu.send(b"Type=BSM\nPSID=0x20\n")      # an envelope without a payload
            obu.send(b"Payload=not-hex\n")
            obu.send(b"\x01")                        # too short for a MessageFrame
        obu.send(os.urandom(3000))                   # overlong
        ctx.spin_for(0.5)
        assert driver.errors.totals == {"bad_envelopes": 100, "short_frames": 50, "overlong_frames": 1}
        assert len(warnings) == 3
        assert ctx.callback_errors == [] and driver.is_active
        n = len(radio.inbound)
        ctx.spin_for(0.5)
        assert len(radio.inbound) > n  # still forwarding good frames
    finally:
        ctx.shutdown()


def test_an_obu_that_may_be_silent_is_operational_without_traffic() -> None:
    from carma.drivers.registry import load_driver

    ctx = Context.simulated(seed=2)
    try:
        driver = ctx.add_node(load_driver("hw_dsrc_obu"), "dsrc", "/veh1/drivers",
                              {**OBU_PARAMS, "listen_port": free_udp_port(), "require_rx": False,
                               "post_timeout_s": 1.0})
        ctx.spin_for(3.0)
        assert driver.health.state.name == "OPERATIONAL" and driver.rx_frames == 0
    finally:
        ctx.shutdown()
