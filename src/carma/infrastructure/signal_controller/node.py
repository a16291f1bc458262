"""The RSU signal controller application: drives one intersection, broadcasts SPAT and MAP.

:class:`SignalControllerNode` (``/<rsu>/signal_controller``) runs the intersection's
:class:`~carma.infrastructure.signal_controller.timing.SignalTiming` (fixed time or
actuated) every ``control_period_s`` and

* commands the signal heads on its device bus, ``/<rsu>/sim/signal_heads``
  (``carma_msgs/SimSignalState``; the simulated world shows and enforces what it says,
  so the controller is the one owner of the signal state);
* broadcasts a SPAT every ``1 / spat_rate_hz`` (10 Hz) and a MAP every ``1 / map_rate_hz``
  (1 Hz), J2735 MessageFrames in UPER from the project's codec, as ``carma_msgs/V2xFrame``
  on ``/<rsu>/drivers/comms/outbound`` (DSRC, PSID 0x8002 / 0xE0000017);
* in actuated mode, detects vehicles from the **BSMs it hears** on
  ``/<rsu>/drivers/comms/inbound``: a BSM positioned on an ingress lane of the MAP,
  between the stop line and ``detection_zone_m`` upstream, calls its signal group's
  phase, or extends its green until the vehicle's arrival (distance / reported speed)
  plus ``passage_s``.  So only connected vehicles actuate the signal (no loop detectors
  are simulated); a phase with ``recall`` is served every cycle regardless.

SPAT times are J2735 TimeMarks (tenths of a second in the current hour of the context
clock): the earliest (``minEndTime``), latest (``maxEndTime``, omitted when unknown) and
likely end of each group's current state.  A fixed-time plan's three are equal; for an
actuated green the earliest end is a promise the controller keeps.

MAP geometry (one ingress lane per entry of ``lanes``: the stop-line point and an upstream
point, WGS-84) is given in the parameters, as an RSU is configured by its operator; the
nodes go out in centimetres east/north of the reference point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from carma.core import Node
from carma.environment.geometry import GeoPoint, LocalFrame
from carma.environment.v2x import convert, spat_map, tables
from carma.environment.v2x.codec import default_codec
from carma.environment.v2x.errors import CodecError, ConversionError
from carma.infrastructure.app import comms_topics
from carma.infrastructure.signal_controller.timing import PhaseSpec, SignalTiming
from carma.msgs import carma_msgs, header

__all__ = ["LaneSpec", "SignalControllerNode", "add_signal_controller"]


@dataclass(frozen=True)
class LaneSpec:
    """One ingress lane of the MAP: its id, signal group and two points (WGS-84 degrees)."""

    lane_id: int = field(metadata={"min": 1, "max": 255})
    signal_group: int = field(metadata={"min": 1, "max": 255})
    stop_latitude_deg: float = field(metadata={"min": -90.0, "max": 90.0})
    stop_longitude_deg: float = field(metadata={"min": -180.0, "max": 180.0})
    upstream_latitude_deg: float = field(metadata={"min": -90.0, "max": 90.0})
    upstream_longitude_deg: float = field(metadata={"min": -180.0, "max": 180.0})
    ingress_approach: int = field(default=1, metadata={"min": 1, "max": 15})
    connecting_lane: int = field(default=100, metadata={"min": 1, "max": 255,
                                 "help": "egress lane id the movement connects to"})


class SignalControllerNode(Node):
    """See the module docstring."""

    @dataclass(frozen=True)
    class Params:
        intersection_id: int = field(metadata={"min": 0, "max": 65535})
        ref_latitude_deg: float = field(metadata={"min": -90.0, "max": 90.0})
        ref_longitude_deg: float = field(metadata={"min": -180.0, "max": 180.0})
        phases: list[PhaseSpec] = field(default_factory=list)
        lanes: list[LaneSpec] = field(default_factory=list)
        mode: Literal["fixed_time", "actuated"] = "fixed_time"
        ref_elevation_m: float = field(default=0.0, metadata={"unit": "m"})
        lane_width_m: float = field(default=3.5, metadata={"min": 0.5, "unit": "m"})
        offset_s: float = field(default=0.0, metadata={"min": 0.0, "unit": "s",
                                "help": "fixed time: where the cycle starts, from the controller's start"})
        passage_s: float = field(default=3.0, metadata={"min": 0.0, "unit": "s"})
        detection_zone_m: float = field(default=150.0, metadata={"min": 1.0, "unit": "m"})
        control_period_s: float = field(default=0.1, metadata={"min": 0.01, "max": 1.0, "unit": "s"})
        spat_rate_hz: float = field(default=10.0, metadata={"min": 0.1, "unit": "Hz"})
        map_rate_hz: float = field(default=1.0, metadata={"min": 0.01, "unit": "Hz"})

        def __post_init__(self) -> None:
            if not self.phases:
                raise ValueError("phases: the signal plan needs at least one phase")
            groups = {g for p in self.phases for g in p.groups}
            for lane in self.lanes:
                if lane.signal_group not in groups:
                    raise ValueError(f"lanes: lane {lane.lane_id}'s signal group {lane.signal_group} "
                                     "is in no phase")

    def on_configure(self) -> None:
        p = self.params
        self.infra_id = self.namespace.strip("/").split("/")[0]
        # Only the MAP's ingress lanes are watched: a phase without one is never extended.
        self.timing = SignalTiming(list(p.phases), p.mode, p.passage_s, start_s=self.now(), offset_s=p.offset_s,
                                   detected_groups={lane.signal_group for lane in p.lanes})
        self.codec = default_codec()
        self.frame = LocalFrame(GeoPoint(p.ref_latitude_deg, p.ref_longitude_deg, p.ref_elevation_m))
        self._lanes = []
        for lane in p.lanes:
            e0, n0, _ = self.frame.to_enu(lane.stop_latitude_deg, lane.stop_longitude_deg, p.ref_elevation_m)
            e1, n1, _ = self.frame.to_enu(lane.upstream_latitude_deg, lane.upstream_longitude_deg, p.ref_elevation_m)
            length = math.hypot(e1 - e0, n1 - n0)
            if length < 1.0:
                raise ValueError(f"lanes: lane {lane.lane_id}'s upstream point is {length:.2f} m from its stop line")
            self._lanes.append((lane, float(e0), float(n0), float(e1 - e0) / length, float(n1 - n0) / length, length))
        outbound, inbound = comms_topics(self.infra_id)
        self._out = self.create_publisher(carma_msgs.V2xFrame, outbound)
        self._heads = self.create_publisher(carma_msgs.SimSignalState, f"/{self.infra_id}/sim/signal_heads")
        if p.mode == "actuated":
            self.create_subscription(carma_msgs.V2xFrame, inbound, self._on_frame)
        self.revision = 0
        self.stats = {"spat_sent": 0, "map_sent": 0, "bsm_heard": 0, "detections": 0, "bad_frames": 0}
        self._spat_every = max(1, round(1.0 / (p.spat_rate_hz * p.control_period_s)))
        self._ticks = 0
        self._map_payload = self._encode_map()
        self.create_timer(p.control_period_s, self._tick)
        self.create_timer(1.0 / p.map_rate_hz, self._send_map)

    def on_activate(self) -> None:
        self._tick()  # the heads follow the controller from its first instant
        self._send_map()

    # ------------------------------------------------------------------ control
    def _tick(self) -> None:
        now = self.now()
        self.timing.step(now)
        prediction = self.timing.predict(now)
        self._heads.publish(carma_msgs.SimSignalState(
            header=header(now), intersection_id=self.params.intersection_id, name=self.fqn,
            groups=[carma_msgs.SimSignalGroup(group_id=g.group_id, state=g.state,
                                              time_to_change_s=max(g.likely_end_s - now, 0.0)
                                              if math.isfinite(g.likely_end_s) else math.inf)
                    for g in prediction]))
        if self._ticks % self._spat_every == 0:
            self._send_spat(now, prediction)
        self._ticks += 1

    def _send_spat(self, now: float, prediction: list) -> None:
        inter = carma_msgs.SpatIntersection(
            intersection_id=self.params.intersection_id, revision=self.revision % 128,
            minute_of_year=int(now // 60.0) % 527040, minute_of_year_known=True,
            timestamp_ms=int((now % 60.0) * 1000.0) % 60000, timestamp_known=True)
        hour0 = now - (now % 3600.0)
        for g in prediction:
            signal = carma_msgs.SpatSignal(signal_group=g.group_id,
                                           event_state=spat_map.MOVEMENT_PHASE_STATES[g.state])
            # TimeMarks reach one hour ahead at most; beyond is "unknown"
            signal.min_end_s, signal.min_end_known = _mark(g.min_end_s, hour0, now)
            signal.max_end_s, signal.max_end_known = _mark(g.max_end_s, hour0, now)
            signal.likely_end_s, signal.likely_end_known = _mark(g.likely_end_s, hour0, now)
            inter.signals.append(signal)
        spat = carma_msgs.Spat(header=header(now), intersections=[inter])
        payload = self.codec.encode({"messageId": tables.SPAT, "value": spat_map.spat_to_raw(spat)})
        self._broadcast(tables.PSID_SPAT, payload)
        self.stats["spat_sent"] += 1

    def _encode_map(self) -> bytes:
        p = self.params
        inter = carma_msgs.MapIntersection(
            intersection_id=p.intersection_id, revision=self.revision % 128, ref_latitude_deg=p.ref_latitude_deg,
            ref_longitude_deg=p.ref_longitude_deg, ref_elevation_m=p.ref_elevation_m, ref_elevation_known=True,
            lane_width_m=p.lane_width_m)
        for lane, e0, n0, ue, un, length in self._lanes:
            inter.lanes.append(carma_msgs.MapLane(
                lane_id=lane.lane_id, ingress_approach=lane.ingress_approach, is_vehicle_lane=True,
                x_m=np.array([e0, e0 + ue * length]), y_m=np.array([n0, n0 + un * length]),
                connecting_lanes=np.array([lane.connecting_lane], dtype=np.uint8),
                signal_groups=np.array([lane.signal_group], dtype=np.uint8)))
        value = spat_map.map_to_raw(carma_msgs.Map(intersections=[inter]), self.revision)
        return self.codec.encode({"messageId": tables.MAP_DATA, "value": value})

    def _send_map(self) -> None:
        if self._lanes:
            self._broadcast(tables.PSID_MAP, self._map_payload)
            self.stats["map_sent"] += 1

    def _broadcast(self, psid: int, payload: bytes) -> None:
        self._out.publish(carma_msgs.V2xFrame(header=header(self.now()), psid=psid, channel="dsrc",
                                              payload=np.frombuffer(payload, dtype=np.uint8)))

    # ------------------------------------------------------------------ detection
    def _on_frame(self, frame: Any) -> None:
        if int(frame.psid) != tables.PSID_BSM:
            return
        try:
            decoded = self.codec.decode(bytes(np.asarray(frame.payload, dtype=np.uint8)))
            if decoded.get("messageId") != tables.BASIC_SAFETY_MESSAGE:
                return
            bsm = convert.bsm_from_raw(decoded["value"], self.now())
        except (CodecError, ConversionError, KeyError, ValueError) as exc:
            self.stats["bad_frames"] += 1
            self.log.debug(f"undecodable BSM from {frame.peer_id!r}: {exc}")
            return
        self.stats["bsm_heard"] += 1
        if not bsm.position_known:
            return
        e, n, _ = self.frame.to_enu(bsm.latitude_deg, bsm.longitude_deg, self.params.ref_elevation_m)
        half = self.params.lane_width_m / 2.0
        for lane, e0, n0, ue, un, _length in self._lanes:
            de, dn = float(e) - e0, float(n) - n0
            upstream = de * ue + dn * un  # metres before the stop line along the lane
            lateral = abs(-de * un + dn * ue)
            if 0.0 <= upstream <= self.params.detection_zone_m and lateral <= half:
                speed = bsm.speed_mps if bsm.speed_known else 0.0
                eta = upstream / speed if speed > 0.5 else 0.0
                self.timing.detect(lane.signal_group, self.now(), eta)
                self.stats["detections"] += 1
                return


def _mark(t_s: float, hour0_s: float, now_s: float) -> tuple[float, bool]:
    """``(seconds of the hour, known)`` for an absolute time (unknown: inf or over an hour ahead)."""
    if not math.isfinite(t_s) or t_s - now_s >= 3600.0:
        return 0.0, False
    return (max(t_s, now_s) - hour0_s) % 3600.0, True


def add_signal_controller(ctx: Any, spec: Any, params: dict) -> None:
    """Infrastructure app ``signal_controller``: a :class:`SignalControllerNode` in ``/<spec.id>``."""
    ctx.add_node(SignalControllerNode, "signal_controller", f"/{spec.id}", dict(params),
                 params_source=f"infrastructure {spec.id!r} app signal_controller")


add_signal_controller.Params = SignalControllerNode.Params  # validated at scenario load
