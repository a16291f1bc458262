"""Simulated V2X radios (capability ``comms``, plus ``dsrc`` or ``cellular``): bytes in, bytes out.

Both drivers take ``carma_msgs/V2xFrame`` from ``/<vehicle>/drivers/comms/outbound``
(each handles only frames of its own ``channel``) and put what the radio receives on
``/<vehicle>/drivers/comms/inbound``.  The simulated air is the world's channel model:
frames go out as ``carma_msgs/SimRadioFrame`` on ``/sim/radio/tx`` and arrive on
``/<vehicle>/sim/radio/rx`` after range, loss and latency.  The drivers never look inside
a payload.

* :class:`SimDsrcDriver`: broadcast (``channel "dsrc"``, also frames with an empty
  channel); inbound frames carry the sender in ``peer_id``.
* :class:`SimCellularDriver`: point-to-point (``channel "cellular"``); an outbound frame
  must name its ``peer_id``.

The radio's device-bus heartbeat is the vehicle's truth topic: while the simulated world
runs, the radio is powered and attached.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from carma.drivers.health import StreamSpec
from carma.drivers.sim.base import SimDriver, SimDriverParams
from carma.msgs import carma_msgs, header

__all__ = ["SimRadioParams", "SimCellularParams", "SimDsrcDriver", "SimCellularDriver"]

RADIO_TX_TOPIC = "/sim/radio/tx"


@dataclass
class SimRadioParams(SimDriverParams):
    outbound_topic: str = "comms/outbound"
    inbound_topic: str = "comms/inbound"
    max_payload_bytes: int = field(default=1400, metadata={"min": 1, "unit": "bytes",
                                   "help": "larger frames are dropped (DSRC WSM payload limit)"})
    truth_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "unit": "Hz",
                                 "help": "rate of the device-bus heartbeat (/<vehicle>/sim/truth)"})


class _SimRadioDriver(SimDriver):
    """Shared radio plumbing; subclasses set the channel."""

    Params = SimRadioParams
    capabilities = ("comms",)
    channel_name: ClassVar[str] = ""
    channel_code: ClassVar[int] = 0
    point_to_point: ClassVar[bool] = False

    def declared_streams(self) -> tuple[StreamSpec, ...]:
        return (StreamSpec("bus", self.params.truth_rate_hz),)

    def setup_device(self) -> None:
        p = self.params
        self.tx_frames = 0
        self.rx_frames = 0
        self.dropped_frames = 0
        self._tx_pub = self.create_publisher(carma_msgs.SimRadioFrame, RADIO_TX_TOPIC)
        self._inbound_pub = self.create_api_publisher(carma_msgs.V2xFrame, p.inbound_topic)
        self.create_api_subscription(carma_msgs.V2xFrame, p.outbound_topic, self._on_outbound)
        # Reception is not a health stream: silence only means nobody is in range.
        self.create_subscription(carma_msgs.SimRadioFrame, self.sim_topic("radio/rx"),
                                 self._guarded(self._on_air, self.sim_topic("radio/rx")))
        self.create_device_subscription(carma_msgs.SimVehicleTruth, self.sim_topic("truth"),
                                        lambda _msg: None, stream="bus")

    def post_device(self) -> str:
        return f"{self.channel_name} radio on {RADIO_TX_TOPIC} / {self.sim_topic('radio/rx')}"

    def _handles(self, channel: str) -> bool:
        return channel == self.channel_name

    def _on_outbound(self, frame: Any) -> None:
        if not self._handles(frame.channel):
            return
        payload = np.asarray(frame.payload, dtype=np.uint8)
        if payload.size > self.params.max_payload_bytes:
            self.dropped_frames += 1
            self.log.warn(f"dropped outbound frame psid {frame.psid}: {payload.size} bytes exceed "
                          f"max_payload_bytes {self.params.max_payload_bytes}")
            return
        if self.point_to_point and not frame.peer_id:
            self.dropped_frames += 1
            self.log.warn(f"dropped outbound frame psid {frame.psid}: {self.channel_name} needs a peer_id")
            return
        if not self.device_delivers:
            self.dropped_frames += 1
            return
        self.tx_frames += 1
        self._tx_pub.publish(carma_msgs.SimRadioFrame(
            header=header(self.now()), channel=self.channel_code, sender_id=self.vehicle_id,
            target_id=frame.peer_id if self.point_to_point else "", psid=int(frame.psid), payload=payload,
        ))

    def _on_air(self, frame: Any) -> None:
        if frame.channel != self.channel_code or frame.sender_id == self.vehicle_id:
            return
        if self.point_to_point and frame.target_id and frame.target_id != self.vehicle_id:
            return
        if not self.device_delivers:
            return
        self.rx_frames += 1
        self._inbound_pub.publish(carma_msgs.V2xFrame(
            header=header(self.now()), psid=int(frame.psid), channel=self.channel_name,
            peer_id=frame.sender_id, payload=np.asarray(frame.payload, dtype=np.uint8),
        ))


class SimDsrcDriver(_SimRadioDriver):
    """DSRC-like broadcast radio (the OBU); capabilities ``comms`` and ``dsrc``."""

    capabilities = ("comms", "dsrc")
    channel_name = "dsrc"
    default_device_name = "comms"
    channel_code = carma_msgs.SimRadioFrame.CHANNEL_DSRC

    def _handles(self, channel: str) -> bool:
        return channel in ("dsrc", "")


@dataclass
class SimCellularParams(SimRadioParams):
    max_payload_bytes: int = field(default=65000, metadata={"min": 1, "unit": "bytes"})


class SimCellularDriver(_SimRadioDriver):
    """Cellular point-to-point link (the 4G modem); capabilities ``comms`` and ``cellular``."""

    Params = SimCellularParams
    capabilities = ("comms", "cellular")
    channel_name = "cellular"
    default_device_name = "cellular"
    channel_code = carma_msgs.SimRadioFrame.CHANNEL_CELLULAR
    point_to_point = True
