"""Simulated radios: bytes in, bytes out, through the world's radio topics."""

from __future__ import annotations

import numpy as np
import pytest

from carma.core import Context
from carma.core.node import Node
from carma.drivers.sim.comms import SimCellularDriver, SimDsrcDriver
from carma.msgs import carma_msgs, header

RF = carma_msgs.SimRadioFrame


class Air(Node):
    def on_configure(self) -> None:
        self.tx: list = []
        self.inbound: list = []
        self.out = self.create_publisher(carma_msgs.V2xFrame, "/veh1/drivers/comms/outbound")
        self.rx = self.create_publisher(RF, "/veh1/sim/radio/rx")
        truth = self.create_publisher(carma_msgs.SimVehicleTruth, "/veh1/sim/truth")
        self.create_subscription(RF, "/sim/radio/tx", self.tx.append)
        self.create_subscription(carma_msgs.V2xFrame, "/veh1/drivers/comms/inbound", self.inbound.append)
        self.create_timer(0.1, lambda: truth.publish(carma_msgs.SimVehicleTruth(vehicle_id="veh1")))


@pytest.fixture()
def rig():
    ctx = Context.simulated(seed=1)
    air = ctx.add_node(Air, "air", "/test")
    dsrc = ctx.add_node(SimDsrcDriver, "dsrc", "/veh1/drivers")
    cell = ctx.add_node(SimCellularDriver, "cellular", "/veh1/drivers")
    ctx.spin_for(0.5)
    return ctx, air, dsrc, cell


def send(ctx, air, channel: str, payload: bytes, peer: str = "", psid: int = 0x20) -> None:
    air.out.publish(carma_msgs.V2xFrame(header=header(ctx.now()), psid=psid, channel=channel, peer_id=peer,
                                        payload=np.frombuffer(payload, dtype=np.uint8)))
    ctx.spin_for(0.05)


def test_dsrc_broadcasts_bytes_unchanged(rig) -> None:
    ctx, air, *_ = rig
    send(ctx, air, "dsrc", b"\x00\x14\x25\xff")
    assert len(air.tx) == 1
    f = air.tx[0]
    assert (f.channel, f.sender_id, f.target_id, f.psid) == (RF.CHANNEL_DSRC, "veh1", "", 0x20)
    assert bytes(f.payload) == b"\x00\x14\x25\xff"


def test_cellular_sends_point_to_point(rig) -> None:
    ctx, air, *_ = rig
    send(ctx, air, "cellular", b"hello", peer="speed_harm_server")
    assert [(f.channel, f.target_id, bytes(f.payload)) for f in air.tx] == \
        [(RF.CHANNEL_CELLULAR, "speed_harm_server", b"hello")]


def test_cellular_without_peer_is_dropped(rig) -> None:
    ctx, air, _, cell = rig
    send(ctx, air, "cellular", b"hello")
    assert air.tx == [] and cell.dropped_frames == 1


def test_oversize_dsrc_frame_is_dropped(rig) -> None:
    ctx, air, dsrc, _ = rig
    send(ctx, air, "dsrc", bytes(1401))
    assert air.tx == [] and dsrc.dropped_frames == 1


def test_unknown_channel_is_sent_by_no_radio(rig) -> None:
    ctx, air, *_ = rig
    send(ctx, air, "satellite", b"x")
    assert air.tx == []


@pytest.mark.parametrize("channel,name", [(RF.CHANNEL_DSRC, "dsrc"), (RF.CHANNEL_CELLULAR, "cellular")])
def test_received_frames_go_inbound(rig, channel: int, name: str) -> None:
    ctx, air, *_ = rig
    air.rx.publish(RF(header=header(ctx.now()), channel=channel, sender_id="veh2", target_id="veh1", psid=0x8002,
                      payload=np.frombuffer(b"\x01\x02", dtype=np.uint8)))
    ctx.spin_for(0.05)
    assert [(f.channel, f.peer_id, f.psid, bytes(f.payload)) for f in air.inbound] == [(name, "veh2", 0x8002, b"\x01\x02")]


def test_own_frames_are_not_received(rig) -> None:
    ctx, air, *_ = rig
    air.rx.publish(RF(channel=RF.CHANNEL_DSRC, sender_id="veh1", payload=np.zeros(3, dtype=np.uint8)))
    ctx.spin_for(0.05)
    assert air.inbound == []


def test_injected_dropout_silences_the_radio(rig) -> None:
    ctx, air, dsrc, _ = rig
    dsrc.inject_fault("dropout", 1.0)
    send(ctx, air, "dsrc", b"x")
    air.rx.publish(RF(channel=RF.CHANNEL_DSRC, sender_id="veh2", payload=np.zeros(3, dtype=np.uint8)))
    ctx.spin_for(0.05)
    assert air.tx == [] and air.inbound == []
    ctx.spin_for(1.0)
    send(ctx, air, "dsrc", b"x")
    assert len(air.tx) == 1
