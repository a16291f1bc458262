"""DSRC onboard unit (OBU) driver: J2735 frames to and from an OBU over UDP.

Topics are those of ``sim_dsrc``: ``carma_msgs/V2xFrame`` from
``/<vehicle>/drivers/comms/outbound`` (frames of channel ``dsrc`` or empty) and to
``/<vehicle>/drivers/comms/inbound``.  Payloads are the platform's J2735 UPER
MessageFrames; the driver looks only at the first two bytes (the MessageFrame's
``messageId``, after the extension bit) to pick the message's settings.

Transmit: one UDP datagram to ``obu_host:obu_port`` per frame, in the "immediate forward"
text envelope that V2X Hub and deployed OBUs (Cohda, Savari, Siemens) accept::

    Version=0.7
    Type=BSM
    PSID=0x20
    Priority=7
    TxMode=CONT
    TxChannel=172
    TxInterval=0
    DeliveryStart=
    DeliveryStop=
    Signature=False
    Encryption=False
    Payload=00142500400000000f...

Type, PSID, priority and channel come from the ``messages`` table by messageId (BSM 20 ->
PSID 0x20, SPAT 19 and MAP 18 -> 0x8002, TIM 31 -> 0x8003, CARMA mobility 240-243 ->
0xBFEE); ``tx_format: raw`` sends the bare payload instead (OBUs configured to forward
raw UDP).  A payload whose messageId is not in the table is sent with the frame's own
PSID and ``default_*`` settings.

Receive: datagrams on ``listen_host:listen_port``, each either a raw MessageFrame or an
envelope of the same ``Key=Value`` lines with ``Payload=<hex>`` (``rx_format: auto``
tells them apart).  An envelope without a payload, with bad hex, an empty or overlong
datagram, or a raw frame too short to hold a messageId is counted and dropped, logged at
most once per ``log_interval_s``.

Health: the OBU is expected to send something (forwarded frames, or its own status
datagrams) at ``rx_rate_hz``; with ``require_rx: false`` (an OBU that is silent when
nobody is in range) health is only the socket's.
"""

from __future__ import annotations

import binascii
import socket
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from carma.drivers.base import Driver, DriverParams
from carma.drivers.errors import DeviceError, DriverConfigError
from carma.drivers.hardware.common import InputErrorCounter
from carma.drivers.health import StreamSpec
from carma.msgs import carma_msgs, header

__all__ = ["ObuMessage", "DEFAULT_OBU_MESSAGES", "message_id_of", "encode_envelope", "decode_datagram",
           "ObuFormatError", "DsrcObuParams", "DsrcObuDriver"]


@dataclass(frozen=True)
class ObuMessage:
    """Transmit settings of one J2735 message type."""

    message_id: int = field(metadata={"min": 0, "max": 32767, "help": "J2735 DSRCmsgID"})
    psid: int = field(metadata={"min": 0, "max": 0xEFFFFFFF, "help": "P-encoded PSID, e.g. 0x20"})
    priority: int = field(default=7, metadata={"min": 0, "max": 7})
    channel: int = field(default=172, metadata={"min": 0, "max": 200, "help": "DSRC channel number"})
    tx_mode: str = field(default="CONT", metadata={"choices": ("CONT", "ALT")})


def _defaults() -> dict[str, ObuMessage]:
    mobility = dict(psid=0xBFEE, priority=7, channel=172)
    return {
        "BSM": ObuMessage(20, 0x20, 7, 172),
        "SPAT": ObuMessage(19, 0x8002, 7, 172),
        "MAP": ObuMessage(18, 0x8002, 7, 172),
        "TIM": ObuMessage(31, 0x8003, 7, 172),
        "MobilityRequest": ObuMessage(240, **mobility),
        "MobilityResponse": ObuMessage(241, **mobility),
        "MobilityPath": ObuMessage(242, **mobility),
        "MobilityOperation": ObuMessage(243, **mobility),
    }


#: The message table in CARMA's reference: BSM 0x20, mobility 0xBFEE, SPAT and MAP 0x8002.
DEFAULT_OBU_MESSAGES: dict[str, ObuMessage] = _defaults()


class ObuFormatError(ValueError):
    """A datagram from the OBU that is not a frame; ``kind`` names the counter."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def message_id_of(payload: bytes) -> int:
    """The UPER MessageFrame's messageId: 15 bits after the extension bit."""
    if len(payload) < 2:
        raise ObuFormatError("short_frames", f"{len(payload)} bytes cannot hold a MessageFrame")
    return ((payload[0] << 8) | payload[1]) & 0x7FFF


def encode_envelope(name: str, message: ObuMessage, payload: bytes, version: str = "0.7",
                    tx_interval: int = 0, signature: bool = False, encryption: bool = False) -> bytes:
    """The immediate-forward text for one payload."""
    lines = (f"Version={version}", f"Type={name}", f"PSID=0x{message.psid:X}", f"Priority={message.priority}",
             f"TxMode={message.tx_mode}", f"TxChannel={message.channel}", f"TxInterval={tx_interval}",
             "DeliveryStart=", "DeliveryStop=", f"Signature={signature}", f"Encryption={encryption}",
             f"Payload={payload.hex()}")
    return ("\n".join(lines) + "\n").encode("ascii")


def decode_datagram(datagram: bytes, rx_format: str) -> tuple[bytes, int | None]:
    """(payload, PSID from the envelope or None) of one received datagram."""
    if not datagram:
        raise ObuFormatError("empty_datagrams", "empty datagram")
    looks_enveloped = datagram[:64].lstrip().split(b"=", 1)[0].isalpha() and b"=" in datagram[:64]
    if rx_format == "raw" or (rx_format == "auto" and not looks_enveloped):
        return datagram, None
    try:
        text = datagram.decode("ascii")
    except UnicodeDecodeError:
        raise ObuFormatError("bad_envelopes", f"envelope is not ASCII: {datagram[:24]!r}") from None
    fields: dict[str, str] = {}
    for line in text.replace("\r", "\n").split("\n"):
        key, eq, value = line.partition("=")
        if eq:
            fields[key.strip().lower()] = value.strip()
    if "payload" not in fields:
        raise ObuFormatError("bad_envelopes", f"envelope without Payload= ({', '.join(sorted(fields)) or 'no keys'})")
    try:
        payload = binascii.unhexlify(fields["payload"])
    except (binascii.Error, ValueError):
        raise ObuFormatError("bad_envelopes", f"Payload is not hex: {fields['payload'][:24]!r}") from None
    psid: int | None = None
    if fields.get("psid"):
        try:
            psid = int(fields["psid"], 0)
        except ValueError:
            raise ObuFormatError("bad_envelopes", f"PSID {fields['psid']!r} is not a number") from None
    return payload, psid


@dataclass
class DsrcObuParams(DriverParams):
    obu_host: str = field(default="127.0.0.1", metadata={"help": "the OBU's address"})
    obu_port: int = field(default=1516, metadata={"min": 1, "max": 65535,
                          "help": "the OBU's immediate-forward (transmit) port"})
    listen_host: str = field(default="127.0.0.1", metadata={"help": "0.0.0.0 to hear an OBU on the network"})
    listen_port: int = field(default=26789, metadata={"min": 0, "max": 65535,
                             "help": "where the OBU forwards received frames"})
    tx_format: str = field(default="envelope", metadata={"choices": ("envelope", "raw")})
    rx_format: str = field(default="auto", metadata={"choices": ("auto", "envelope", "raw")})
    envelope_version: str = "0.7"
    messages: dict[str, ObuMessage] = field(default_factory=_defaults)
    default_priority: int = field(default=7, metadata={"min": 0, "max": 7})
    default_channel: int = field(default=172, metadata={"min": 0, "max": 200})
    max_payload_bytes: int = field(default=1400, metadata={"min": 2, "unit": "bytes"})
    rx_rate_hz: float = field(default=1.0, metadata={"min": 0.01, "unit": "Hz",
                              "help": "the OBU sends at least this often (frames or status)"})
    require_rx: bool = True
    poll_period_s: float = field(default=0.005, metadata={"min": 0.0005, "max": 0.1, "unit": "s"})
    log_interval_s: float = field(default=5.0, metadata={"min": 0.1, "unit": "s"})
    outbound_topic: str = "comms/outbound"
    inbound_topic: str = "comms/inbound"


class DsrcObuDriver(Driver):
    """DSRC radio through an OBU (capabilities ``comms`` and ``dsrc``)."""

    Params = DsrcObuParams
    capabilities = ("comms", "dsrc")

    def declared_streams(self) -> tuple[StreamSpec, ...]:
        # an OBU that is silent when nobody is in range: no stream, health is the socket's
        return (StreamSpec("obu", self.params.rx_rate_hz),) if self.params.require_rx else ()

    def setup_device(self) -> None:
        p = self.params
        ids: dict[int, str] = {}
        for name, message in p.messages.items():
            if message.message_id in ids:
                raise DriverConfigError(f"driver {self.name}: key 'messages.{name}.message_id': "
                                        f"{message.message_id} is also {ids[message.message_id]}'s")
            ids[message.message_id] = name
        self._by_id = {m.message_id: (name, m) for name, m in p.messages.items()}
        self._sock: socket.socket | None = None
        self.tx_frames = 0
        self.rx_frames = 0
        self.dropped_frames = 0
        self.errors = InputErrorCounter(f"OBU {p.obu_host}:{p.obu_port}", self.log.warn, p.log_interval_s)
        self._inbound_pub = self.create_api_publisher(carma_msgs.V2xFrame, p.inbound_topic)
        self.create_api_subscription(carma_msgs.V2xFrame, p.outbound_topic, self._on_outbound)
        guarded = self._guarded(lambda _m: self._poll(), f"OBU udp {p.listen_host}:{p.listen_port}")
        self.create_timer(p.poll_period_s, lambda: guarded(None))

    def post_device(self) -> str:
        p = self.params
        if self._sock is None:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                sock.bind((p.listen_host, p.listen_port))
            except OSError as exc:
                sock.close()
                raise DeviceError(f"cannot listen on udp {p.listen_host}:{p.listen_port}: "
                                  f"{exc.strerror or exc}") from exc
            sock.setblocking(False)
            self._sock = sock
        return (f"OBU at udp {p.obu_host}:{p.obu_port} ({p.tx_format}); "
                f"listening on udp {p.listen_host}:{self._sock.getsockname()[1]}")

    def teardown_device(self) -> None:
        sock, self._sock = getattr(self, "_sock", None), None
        if sock is not None:
            sock.close()

    @property
    def listen_address(self) -> tuple[str, int] | None:
        return None if self._sock is None else self._sock.getsockname()

    # ------------------------------------------------------------- transmit
    def _on_outbound(self, frame: Any) -> None:
        if frame.channel not in ("dsrc", ""):
            return
        p = self.params
        payload = np.asarray(frame.payload, dtype=np.uint8).tobytes()
        now = self.now()
        if len(payload) > p.max_payload_bytes or len(payload) < 2:
            self.dropped_frames += 1
            self.errors.count("unsendable_frames", f"psid {frame.psid}: {len(payload)} bytes (allowed 2.."
                              f"{p.max_payload_bytes})", now)
            return
        if self._sock is None:
            self.dropped_frames += 1
            return
        if p.tx_format == "raw":
            datagram = payload
        else:
            known = self._by_id.get(message_id_of(payload))
            if known is None:
                name, message = f"MSG{message_id_of(payload)}", ObuMessage(
                    message_id_of(payload), int(frame.psid), p.default_priority, p.default_channel)
            else:
                name, message = known
            datagram = encode_envelope(name, message, payload, p.envelope_version)
        try:
            self._sock.sendto(datagram, (p.obu_host, p.obu_port))
        except OSError as exc:
            raise DeviceError(f"send to the OBU at {p.obu_host}:{p.obu_port} failed: {exc.strerror or exc}") from exc
        self.tx_frames += 1

    # -------------------------------------------------------------- receive
    def _poll(self) -> None:
        sock = self._sock
        if sock is None:
            return
        p = self.params
        now = self.now()
        heard = False
        for _ in range(1000):
            try:
                datagram = sock.recv(65535)
            except BlockingIOError:
                break
            except ConnectionRefusedError:
                continue  # an ICMP answer to a send: the OBU's port is closed right now
            except OSError as exc:
                raise DeviceError(f"receive from the OBU failed: {exc.strerror or exc}") from exc
            heard = True
            try:
                payload, psid = decode_datagram(datagram, p.rx_format)
                if len(payload) > p.max_payload_bytes:
                    raise ObuFormatError("overlong_frames", f"{len(payload)} bytes")
                message_id = message_id_of(payload)
            except ObuFormatError as exc:
                self.errors.count(exc.kind, str(exc), now)
                continue
            if psid is None:
                known = self._by_id.get(message_id)
                psid = known[1].psid if known is not None else 0
            self.rx_frames += 1
            self._inbound_pub.publish(carma_msgs.V2xFrame(
                header=header(now), psid=psid, channel="dsrc", peer_id="",
                payload=np.frombuffer(payload, dtype=np.uint8).copy()))
        if heard and p.require_rx:
            self.device_data("obu")
