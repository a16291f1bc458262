"""The Message node (seed: Vehicle Environment.Message) and its runtime-free logic.

* :class:`BsmGenerator` builds the host's BSM (J2945/1 conventions) from fused host state.
* :class:`~carma.environment.v2x.inbound.InboundParser` decodes received frames into internal
  messages, once per distinct payload in the process (re-exported here).
* :class:`MessageNode` wires both to topics: name ``message`` in ``/<vehicle>/environment``.

Topics (``<v>`` = the vehicle id, the first namespace component)::

    in   /<v>/environment/host_state                 carma_msgs/HostState
    in   /<v>/drivers/comms/inbound                  carma_msgs/V2xFrame
    out  /<v>/drivers/comms/outbound                 carma_msgs/V2xFrame (BSM at 10 Hz, mobility)
    out  /<v>/environment/bsm_inbound                carma_msgs/BSM
    out  /<v>/environment/spat_inbound, map_inbound  carma_msgs/Spat, carma_msgs/Map
    out  /<v>/environment/route_overrides            carma_msgs/RouteOverride (from TIMs)
    out  /<v>/environment/mobility_{request,response,path,operation}_inbound
    in   /<v>/environment/mobility_{request,response,path,operation}_outbound
"""

from __future__ import annotations

import dataclasses
import math
import uuid
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from carma.core import Node
from carma.environment.v2x import convert, tables
from carma.environment.v2x.codec import J2735Codec, default_codec
from carma.environment.v2x.errors import CodecError, ConversionError
from carma.environment.v2x.http_link import PSID_HTTP
from carma.environment.v2x.inbound import InboundParser, Parsed  # noqa: F401 (Parsed: re-exported, it lived here)
from carma.msgs import carma_msgs, stamp, topics

MSG_COUNT_MODULO = 128
PATH_HISTORY_POINTS = 15
PATH_HISTORY_SPACING_S = 1.0
OFFSET_LL_B18_LIMIT = 131071


@dataclass
class BsmConfig:
    """What the BSM generator needs besides host state."""

    vehicle_width_m: float = 1.9
    vehicle_length_m: float = 4.9
    id_rotation_s: float = 300.0
    include_part_ii: bool = True


class BsmGenerator:
    """Builds the host BSM frames.

    J2945/1 conventions: ``secMark`` is the ms within the UTC minute of the state time,
    ``msgCnt`` counts 0..127 and rolls over, the 4-octet temporary id is random and
    changes every ``id_rotation_s`` (and ``msgCnt`` restarts from a random value then),
    accuracy comes from the position covariance, size from the configuration.  Part II
    carries VehicleSafetyExtensions with path history and path prediction.
    """

    def __init__(self, config: BsmConfig, rng: np.random.Generator, codec: J2735Codec | None = None) -> None:
        self.config = config
        self.rng = rng
        self.codec = codec or default_codec()
        self.temporary_id = ""
        self._id_since_s = -math.inf
        self.msg_count = 0
        self._history: deque[tuple[float, float, float, float]] = deque(maxlen=PATH_HISTORY_POINTS)

    def _rotate_if_due(self, now_s: float) -> None:
        if now_s - self._id_since_s >= self.config.id_rotation_s or not self.temporary_id:
            self.temporary_id = self.rng.bytes(4).hex().upper()
            self.msg_count = int(self.rng.integers(0, MSG_COUNT_MODULO))
            self._id_since_s = now_s
            self._history.clear()

    def bsm_msg(self, host: Any, now_s: float) -> Any:
        """The SI BSM for host state ``host`` at ``now_s`` (advances msgCnt)."""
        self._rotate_if_due(now_s)
        msg = carma_msgs.BSM()
        msg.header.stamp = stamp(now_s)
        msg.temporary_id = self.temporary_id
        msg.msg_count = self.msg_count
        self.msg_count = (self.msg_count + 1) % MSG_COUNT_MODULO
        # secMark is the state's time (J2945/1), not the send time: the host state may be a
        # step older than this tick, and a receiver that dates the position by the send time
        # places the sender speed x age behind where it is (2.5 m at 25 m/s, 0.1 s).
        header = getattr(host, "header", None)
        state_s = float(header.stamp.sec) + float(header.stamp.nanosec) * 1e-9 if header is not None else 0.0
        if not (0.0 < state_s <= now_s + 1e-9):
            state_s = now_s
        msg.sec_mark_ms = int(round((state_s % 60.0) * 1000.0)) % 60000
        msg.sec_mark_known = True
        msg.position_known = bool(host.position_valid)
        msg.latitude_deg, msg.longitude_deg = host.latitude_deg, host.longitude_deg
        msg.elevation_known = bool(host.position_valid) and math.isfinite(host.altitude_m)
        msg.elevation_m = host.altitude_m if msg.elevation_known else 0.0
        cov = np.asarray(host.position_covariance, dtype=float).reshape(3, 3)
        ellipse = convert.accuracy_from_covariance((cov[0, 0], cov[1, 1], cov[0, 1]))
        if ellipse is not None and (cov[0, 0] > 0 or cov[1, 1] > 0):
            msg.semi_major_m, msg.semi_minor_m, msg.orientation_deg = ellipse
            msg.semi_major_known = msg.semi_minor_known = msg.orientation_known = True
        msg.transmission = carma_msgs.BSM.TRANSMISSION_UNAVAILABLE
        msg.speed_known = bool(host.speed_valid) and math.isfinite(host.speed_mps)
        msg.speed_mps = max(0.0, host.speed_mps) if msg.speed_known else 0.0
        msg.heading_known = bool(host.position_valid) and math.isfinite(host.heading_deg)
        msg.heading_deg = host.heading_deg % 360.0 if msg.heading_known else 0.0
        msg.accel_long_known = math.isfinite(host.accel_mps2)
        msg.accel_long_mps2 = host.accel_mps2 if msg.accel_long_known else 0.0
        msg.yaw_rate_rps = host.yaw_rate_rps if math.isfinite(host.yaw_rate_rps) else 0.0
        msg.wheel_brakes = 0x10
        msg.size_known = True
        msg.width_m, msg.length_m = self.config.vehicle_width_m, self.config.vehicle_length_m
        return msg

    def frame_value(self, host: Any, now_s: float) -> dict[str, Any]:
        """The BasicSafetyMessage value (raw J2735 form) for the host state."""
        msg = self.bsm_msg(host, now_s)
        value: dict[str, Any] = {"coreData": convert.bsm_core_to_raw(msg)}
        if self.config.include_part_ii:
            value["partII"] = [{"partII-Id": 0, "partII-Value": self._safety_extensions(host, msg, now_s)}]
        return value

    def encode(self, host: Any, now_s: float) -> bytes:
        """The UPER MessageFrame of the host BSM."""
        return self.codec.encode({"messageId": tables.BASIC_SAFETY_MESSAGE, "value": self.frame_value(host, now_s)})

    def _safety_extensions(self, host: Any, msg: Any, now_s: float) -> dict[str, Any]:
        ext: dict[str, Any] = {}
        speed = msg.speed_mps if msg.speed_known else 0.0
        yaw = msg.yaw_rate_rps
        if abs(yaw) > 1e-4 and speed > 0.1:
            radius_dm = speed / yaw * 10.0
            radius = convert.RADIUS_STRAIGHT if abs(radius_dm) >= convert.RADIUS_STRAIGHT else int(round(radius_dm))
        else:
            radius = convert.RADIUS_STRAIGHT
        ext["pathPrediction"] = {"radiusOfCurve": radius, "confidence": 200 if msg.speed_known else 0}
        if msg.position_known:
            crumbs = []
            lat0, lon0 = msg.latitude_deg, msg.longitude_deg
            elev0 = msg.elevation_m
            for t, lat, lon, elev in reversed(self._history):
                d_lat = round((lat - lat0) * 1e7)
                d_lon = round((lon - lon0) * 1e7)
                dt = round((now_s - t) * 100)
                if max(abs(d_lat), abs(d_lon)) > OFFSET_LL_B18_LIMIT or not 1 <= dt <= 65534:
                    break
                crumbs.append({
                    "latOffset": d_lat,
                    "lonOffset": d_lon,
                    "elevationOffset": max(-2047, min(2047, round((elev - elev0) * 10))),
                    "timeOffset": dt,
                })
            if crumbs:
                ext["pathHistory"] = {"crumbData": crumbs}
            if not self._history or now_s - self._history[-1][0] >= PATH_HISTORY_SPACING_S:
                self._history.append((now_s, lat0, lon0, elev0))
        return ext


@dataclass
class MessageParams:
    """Parameters of the Message node."""

    static_id: str = field(default="", metadata={"help": "hostStaticId; empty = the vehicle id"})
    bsm_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "unit": "Hz"})
    bsm_id_rotation_s: float = field(default=300.0, metadata={"min": 1.0, "unit": "s",
                                     "help": "period of the BSM temporary id change"})
    vehicle_width_m: float = field(default=1.9, metadata={"min": 0.0, "unit": "m"})
    vehicle_length_m: float = field(default=4.9, metadata={"min": 0.0, "unit": "m"})
    include_part_ii: bool = True
    host_state_timeout_s: float = field(default=0.5, metadata={"min": 0.0, "unit": "s",
                                        "help": "no BSM is sent from host state older than this"})
    error_log_interval_s: float = field(default=5.0, metadata={"min": 0.0, "unit": "s"})
    mobility_channel: str = field(default="dsrc", metadata={"help": "dsrc or cellular"})

    def __post_init__(self) -> None:
        # the vehicle's one V2X identity (guidance is given the same one by the platform)
        if self.static_id and not 2 <= len(self.static_id) <= 16:
            raise ValueError(f"static_id must have 2..16 characters (J2735 hostStaticId), got {self.static_id!r}")


_MOBILITY = {
    "request": (carma_msgs.MobilityRequest, tables.MOBILITY_REQUEST, convert.request_to_raw),
    "response": (carma_msgs.MobilityResponse, tables.MOBILITY_RESPONSE, convert.response_to_raw),
    "path": (carma_msgs.MobilityPath, tables.MOBILITY_PATH, convert.path_to_raw),
    "operation": (carma_msgs.MobilityOperation, tables.MOBILITY_OPERATION, convert.operation_to_raw),
}


class MessageNode(Node):
    """Composes and parses V2X traffic (seed: Vehicle Environment.Message)."""

    Params = MessageParams

    def on_configure(self) -> None:
        p = self.params
        self.static_id = p.static_id or self.require_vehicle()
        self.codec = default_codec()
        self.generator = BsmGenerator(
            BsmConfig(p.vehicle_width_m, p.vehicle_length_m, p.bsm_id_rotation_s, p.include_part_ii),
            self.rng,
            self.codec,
        )
        self.parser = InboundParser(self.codec)
        self._cached = self.parser.cached
        self.host: Any = None
        self.host_time_s = -math.inf
        self.counts = {"sent_bsm": 0, "sent_mobility": 0, "received": 0, "decode_errors": 0, "ignored": 0}
        self._last_error_log_s = -math.inf
        self._suppressed = 0
        ns = self.vehicle_ns
        self.outbound = self.create_publisher(carma_msgs.V2xFrame, topics.COMMS_OUTBOUND.under(ns))
        self.outputs = {
            "bsm": self.create_publisher(carma_msgs.BSM, topics.BSM_INBOUND.under(ns)),
            "spat": self.create_publisher(carma_msgs.Spat, topics.SPAT_INBOUND.under(ns)),
            "map": self.create_publisher(carma_msgs.Map, topics.MAP_INBOUND.under(ns)),
            "tim": self.create_publisher(carma_msgs.RouteOverride, topics.ROUTE_OVERRIDES.under(ns)),
        }
        for kind, (msg_type, message_id, to_raw) in _MOBILITY.items():
            self.outputs[kind] = self.create_publisher(msg_type, topics.MOBILITY_INBOUND[kind].under(ns))
            self.create_subscription(msg_type, topics.MOBILITY_OUTBOUND[kind].under(ns),
                                     self._outgoing(message_id, to_raw))
        self.create_subscription(carma_msgs.HostState, topics.HOST_STATE.under(ns), self.on_host_state)
        self.create_subscription(carma_msgs.V2xFrame, topics.COMMS_INBOUND.under(ns), self.on_frame)
        self.create_timer(1.0 / p.bsm_rate_hz, self.tick)

    def on_host_state(self, msg: Any) -> None:
        self.host = msg
        self.host_time_s = self.now()

    def tick(self) -> None:
        """Send the host BSM if the host state is fresh and has a position (a BSM without
        a position tells neighbours nothing they can use)."""
        now = self.now()
        if self.host is None or now - self.host_time_s > self.params.host_state_timeout_s:
            return
        if not getattr(self.host, "position_valid", True):
            return
        try:
            payload = self.generator.encode(self.host, now)
        except (CodecError, ConversionError) as exc:
            self._rate_limited_error(now, f"cannot build the BSM: {exc}")
            return
        self._send(payload, tables.PSID_BSM, "dsrc", "", now)
        self.counts["sent_bsm"] += 1

    def on_frame(self, frame: Any) -> None:
        """Parse one received frame; a bad frame is counted and logged, never raised.

        The payload is decoded once per process (:class:`InboundParser` shares what each
        payload became between receivers); mobility messages addressed to someone else
        are dropped before this node builds its copy of them.
        """
        now = self.now()
        self.counts["received"] += 1
        if frame.psid == PSID_HTTP:  # HTTP on the cellular link (http_link): a plug-in's, not J2735
            self.counts["ignored"] += 1
            return
        payload = bytes(frame.payload)
        decoded = self._cached(payload) or self.parser.decode(payload)
        if decoded.recipient is not None and not self._recipient_is_us(decoded.recipient):
            self.counts["ignored"] += 1
            return
        recipe = decoded.recipe
        if recipe is not None:  # one message (all but TIMs and failures): build it here
            self.outputs[decoded.kind].publish(recipe.build(now))
            return
        try:
            messages = decoded.messages(now)
        except (CodecError, ConversionError) as exc:
            self.counts["decode_errors"] += 1
            self._rate_limited_error(now, f"dropped a frame from {frame.peer_id or 'unknown'}: {exc}")
            return
        if decoded.kind is None:
            self.counts["ignored"] += 1
            return
        publish = self.outputs[decoded.kind].publish
        for msg in messages:
            publish(msg)

    def _recipient_is_us(self, recipient_id: str) -> bool:
        return recipient_id in (self.static_id, carma_msgs.MobilityHeader.BROADCAST, "")

    def _outgoing(self, message_id: int, to_raw: Callable[[Any], dict[str, Any]]) -> Callable[[Any], None]:
        def send(msg: Any) -> None:
            # The header is completed on a copy: in-process delivery hands every subscriber
            # of the outbound topic the same object, so editing it in place would let the
            # others see either version depending on subscription order.
            now = self.now()
            received = msg.m_header
            header = dataclasses.replace(
                received,
                sender_id=received.sender_id or self.static_id,
                sender_bsm_id=received.sender_bsm_id or self.generator.temporary_id or "00000000",
                timestamp_ms=received.timestamp_ms if received.timestamp_ms != 0 else int(round(now * 1000.0)),
                plan_id=received.plan_id or str(uuid.UUID(bytes=self.rng.bytes(16), version=4)),
            )
            try:
                payload = self.codec.encode({"messageId": message_id,
                                             "value": to_raw(dataclasses.replace(msg, m_header=header))})
            except (CodecError, ConversionError) as exc:
                self._rate_limited_error(now, f"cannot encode an outgoing mobility message: {exc}")
                return
            peer = "" if header.recipient_id in ("", carma_msgs.MobilityHeader.BROADCAST) else header.recipient_id
            channel = self.params.mobility_channel if peer else "dsrc"
            self._send(payload, tables.PSID_MOBILITY, channel, peer if channel == "cellular" else "", now)
            self.counts["sent_mobility"] += 1

        return send

    def _send(self, payload: bytes, psid: int, channel: str, peer: str, now: float) -> None:
        out = carma_msgs.V2xFrame()
        out.header.stamp = stamp(now)
        out.psid = psid
        out.channel = channel
        out.peer_id = peer
        out.payload = np.frombuffer(payload, dtype=np.uint8).copy()
        self.outbound.publish(out)

    def _rate_limited_error(self, now: float, text: str) -> None:
        if now - self._last_error_log_s >= self.params.error_log_interval_s:
            suffix = f" ({self._suppressed} similar suppressed)" if self._suppressed else ""
            self.log.warn(text + suffix)
            self._last_error_log_s = now
            self._suppressed = 0
        else:
            self._suppressed += 1
