"""The RSU ramp meter application: meters one merging vehicle at a time into a gap.

:class:`RampMeterNode` (``/<rsu>/ramp_meter``) runs :class:`~.meter.RampMeter` (states,
approach, hold, release: see there) and talks only through the RSU's radios
(``/<rsu>/drivers/comms/{outbound,inbound}``, J2735 MessageFrames in UPER from the
project's codec, DSRC, PSID 0xBFEE for mobility messages):

* broadcasts the INFO MobilityRequest every ``1 / info_rate_hz`` (2 Hz): strategy
  ``Carma/CooperativeMerge``, the meter's position as the request location, params
  ``INFO|RADIUS:..,MERGE_DIST:..,MERGE_LENGTH:..``;
* answers a vehicle's ``MERGE|MAX_ACCEL:..,LAG:..,DIST:..`` request (addressed to the RSU)
  with a MobilityResponse: ACK when it opens the session, else NACK (reason
  otherwiseEngaged when metering another vehicle, insufficientTime when out of range);
* while metering, sends ``COMMAND|SPEED:..,ACCEL:..,STEERING_ANGLE:..`` MobilityOperations to
  that vehicle every ``1 / command_rate_hz`` (10 Hz) and reads its ``STATUS|..`` ones;
* learns the mainline: from the BSMs it hears (placed on ``mainline_route``: within half a
  lane of its line, they are in the lane the ramp merges into), from the platooning INFO
  broadcasts it hears (``Carma/Platooning``, ``INFO|REAR:..,LENGTH:..,SPEED:..,SIZE:..,DTD:..``:
  the platoon's rear is ``DTD - LENGTH`` on the mainline route) and, unless
  ``roadside_detector`` is off, from its roadside detector.

Header fields are filled as the platform's other mobility users fill them: sender = the
RSU id, recipient = the vehicle's static id (``UNSET`` for the broadcast), BSM id
``00000000`` (an RSU sends no BSM), plan id = the session's (the vehicle's request plan
id; the INFO carries the RSU's own), timestamp = the clock in ms.

The roadside detector.  A real meter has loops or a camera on the mainline.  The simulation
has no roadside sensor driver, so the detector reads the world's observer topic
``/sim/world_state`` and keeps only what such a sensor would see: vehicles in the mainline
lane (within half a lane of ``mainline_route``'s line) from ``detector_upstream_m`` before the
merge point to ``detector_downstream_m`` after it, with their speed and length.
"""

from __future__ import annotations

import math
import uuid
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from carma.core import Node
from carma.environment.geometry import geodetic_to_ecef
from carma.environment.v2x import convert, tables
from carma.environment.v2x.codec import default_codec
from carma.environment.v2x.errors import CodecError, ConversionError
from carma.infrastructure.app import comms_topics
from carma.infrastructure.ramp_meter.meter import (
    MainlineVehicle,
    MeterConfig,
    PlatoonRear,
    RampMeter,
)
from carma.msgs.cooperative_merge import (
    STRATEGY,
    MergeProtocolError,
    format_command,
    format_info,
    parse_merge,
    parse_status,
)
from carma.infrastructure.speed_harmonization.corridor import Corridor, load_corridor
from carma.infrastructure.speed_harmonization.errors import SpeedHarmonizationError
from carma.msgs import carma_msgs, header

__all__ = ["RampMeterNode", "RampMeterParams", "add_ramp_meter"]

APP_NAME = "ramp_meter"
PLATOONING_STRATEGY = "Carma/Platooning"
_REASON_ACCEPTED = 1
_REASON_INSUFFICIENT_TIME = 3
_REASON_OTHERWISE_ENGAGED = 5
_REPEAT_REQUEST_AGAIN = 1
_POSITIVE = 1e-9


@dataclass(frozen=True)
class RampMeterParams:
    """The ``ramp_meter`` app's parameters (``infrastructure[].apps[]``).  The meter stands on the
    ramp at ``meter_downtrack_m`` (default: at the RSU, the infrastructure node's ``downtrack_m``);
    an RSU placed nearer the merge point keeps the merging vehicle in DSRC range throughout."""

    ramp_route: str = field(metadata={"help": "route file of the ramp lane (places the meter)"})
    mainline_route: str = field(metadata={"help": "route file of the lane the ramp merges into"})
    merge_downtrack_m: float = field(metadata={"min": 0.0, "unit": "m", "help": "merge point, along the mainline"})
    merge_length_m: float = field(metadata={"min": 1.0, "unit": "m", "help": "merge point to the lane end"})
    meter_downtrack_m: float | None = field(default=None, metadata={"min": 0.0, "unit": "m",
                                            "help": "the meter, along the ramp (default: at the RSU)"})
    radius_m: float = field(default=5.0, metadata={"min": 0.1, "unit": "m"})
    accept_range_m: float = field(default=150.0, metadata={"min": 1.0, "unit": "m"})
    hold_speed_mps: float = field(default=2.2, metadata={"min": 0.0, "unit": "m/s"})
    approach_decel_mps2: float = field(default=1.5, metadata={"min": 0.1, "unit": "m/s^2"})
    release_accel_mps2: float = field(default=2.0, metadata={"min": 0.1, "unit": "m/s^2"})
    max_merge_speed_mps: float = field(default=29.0, metadata={"min": 1.0, "unit": "m/s"})
    ramp_speed_limit_mps: float = field(default=100.0, metadata={"min": 1.0, "unit": "m/s"})
    ramp_limit_end_downtrack_m: float = field(default=0.0, metadata={"min": 0.0, "unit": "m",
                                              "help": "where the ramp's speed limit ends (along the ramp)"})
    driver_lag_s: float = field(default=1.3, metadata={"min": 0.0, "unit": "s"})
    comms_lag_s: float = field(default=0.5, metadata={"min": 0.0, "unit": "s"})
    response_lag_s: float = field(default=0.8, metadata={"min": 0.0, "unit": "s",
                                  "help": "the vehicle's speed-control lag after a release"})
    arrival_window_s: float = field(default=1.0, metadata={"min": 0.1, "unit": "s"})
    lane_change_s: float = field(default=4.0, metadata={"min": 0.5, "unit": "s"})
    min_gap_m: float = field(default=5.0, metadata={"min": 0.0, "unit": "m"})
    time_gap_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s"})
    join_time_gap_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s"})
    vehicle_length_m: float = field(default=4.8, metadata={"min": 1.0, "unit": "m"})
    timeout_s: float = field(default=10.0, metadata={"min": _POSITIVE, "unit": "s"})
    max_platoon_wait_s: float = field(default=60.0, metadata={"min": 0.0, "unit": "s"})
    info_rate_hz: float = field(default=2.0, metadata={"min": 0.1, "max": 50.0, "unit": "Hz"})
    command_rate_hz: float = field(default=10.0, metadata={"min": 1.0, "max": 50.0, "unit": "Hz"})
    lane_width_m: float = field(default=3.7, metadata={"min": 1.0, "unit": "m"})
    roadside_detector: bool = True
    detector_upstream_m: float = field(default=500.0, metadata={"min": 0.0, "unit": "m"})
    detector_downstream_m: float = field(default=200.0, metadata={"min": 0.0, "unit": "m"})
    stale_track_s: float = field(default=1.0, metadata={"min": 0.1, "unit": "s"})
    arrival_slack_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s",
                                   "help": "a gap must also suit an arrival this much later..."})
    arrival_slack_mps: float = field(default=2.0, metadata={"min": 0.0, "unit": "m/s",
                                     "help": "... and this much slower"})
    follower_time_gap_s: float = field(default=1.5, metadata={"min": 0.0, "unit": "s",
                                       "help": "the RSU's IDM model of a human follower"})
    follower_accel_mps2: float = field(default=1.0, metadata={"min": 0.1, "unit": "m/s^2"})
    follower_decel_mps2: float = field(default=1.67, metadata={"min": 0.1, "unit": "m/s^2"})
    follower_safe_decel_mps2: float = field(default=2.0, metadata={"min": 0.1, "unit": "m/s^2",
                                            "help": "the most braking a merge may ask of the new follower"})


def _point_at(corridor: Corridor, downtrack_m: float) -> tuple[float, float]:
    """WGS-84 (lat, lon) at ``downtrack_m`` along a corridor (linear between its waypoints:
    centimetres off over the few hundred metres of a segment)."""
    lat0, lon0 = corridor.lat0_deg, corridor.lon0_deg
    phi = math.radians(lat0)
    e2 = 6.694_379_990_14e-3
    w2 = 1.0 - e2 * math.sin(phi) ** 2
    meridian = 6_378_137.0 * (1.0 - e2) / w2**1.5
    prime = 6_378_137.0 / math.sqrt(w2)
    east = float(np.interp(downtrack_m, corridor.cum_m, corridor.east_m))
    north = float(np.interp(downtrack_m, corridor.cum_m, corridor.north_m))
    return lat0 + math.degrees(north / meridian), lon0 + math.degrees(east / (prime * math.cos(phi)))


def _offsets_m(corridor: Corridor, lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """Distance [m] of each WGS-84 point from the corridor's line (the projection
    :meth:`Corridor.locate` uses, for many points at once)."""
    phi = math.radians(corridor.lat0_deg)
    e2 = 6.694_379_990_14e-3
    w2 = 1.0 - e2 * math.sin(phi) ** 2
    x = np.radians(lon_deg - corridor.lon0_deg) * (6_378_137.0 / math.sqrt(w2)) * math.cos(phi)
    y = np.radians(lat_deg - corridor.lat0_deg) * (6_378_137.0 * (1.0 - e2) / w2**1.5)
    e0, n0 = corridor.east_m[:-1], corridor.north_m[:-1]
    de, dn = np.diff(corridor.east_m), np.diff(corridor.north_m)
    seg2 = de * de + dn * dn
    t = np.clip(((x[:, None] - e0) * de + (y[:, None] - n0) * dn) / seg2, 0.0, 1.0)
    return np.min(np.hypot(e0 + t * de - x[:, None], n0 + t * dn - y[:, None]), axis=1)


class RampMeterNode(Node):
    """See the module docstring."""

    Params = RampMeterParams

    def __init__(self, context: Any, name: str, namespace: str = "/", params: Any = None, *,
                 meter_downtrack_m: float = 0.0, **kwargs: Any) -> None:
        super().__init__(context, name, namespace, params, **kwargs)
        #: Where the meter (the RSU) stands along the ramp [m].
        self.meter_downtrack_m = float(meter_downtrack_m)

    def on_configure(self) -> None:
        p: RampMeterParams = self.params
        self.infra_id = self.namespace.strip("/").split("/")[0]
        if p.meter_downtrack_m is not None:
            self.meter_downtrack_m = float(p.meter_downtrack_m)
        meter_m = self.meter_downtrack_m
        try:
            ramp = load_corridor(p.ramp_route)
            self.mainline = load_corridor(p.mainline_route)
        except SpeedHarmonizationError as exc:
            raise ValueError(f"ramp_meter: {exc}") from None
        merge_dist = p.merge_downtrack_m - meter_m
        if merge_dist <= p.radius_m:
            raise ValueError(f"ramp_meter: merge_downtrack_m {p.merge_downtrack_m} must be more than radius_m "
                             f"after the meter at {meter_m} m")
        self.config = MeterConfig(
            merge_dist_m=merge_dist, merge_length_m=p.merge_length_m, radius_m=p.radius_m,
            accept_range_m=p.accept_range_m, hold_speed_mps=p.hold_speed_mps,
            approach_decel_mps2=p.approach_decel_mps2, release_accel_mps2=p.release_accel_mps2,
            max_merge_speed_mps=p.max_merge_speed_mps, ramp_speed_limit_mps=p.ramp_speed_limit_mps,
            ramp_limit_end_m=max(p.ramp_limit_end_downtrack_m - meter_m, 0.0), driver_lag_s=p.driver_lag_s,
            comms_lag_s=p.comms_lag_s, response_lag_s=p.response_lag_s, arrival_window_s=p.arrival_window_s, lane_change_s=p.lane_change_s,
            min_gap_m=p.min_gap_m, time_gap_s=p.time_gap_s, join_time_gap_s=p.join_time_gap_s,
            vehicle_length_m=p.vehicle_length_m, timeout_s=p.timeout_s, max_platoon_wait_s=p.max_platoon_wait_s,
            stale_track_s=p.stale_track_s, arrival_slack_s=p.arrival_slack_s, arrival_slack_mps=p.arrival_slack_mps,
            follower_time_gap_s=p.follower_time_gap_s,
            follower_accel_mps2=p.follower_accel_mps2, follower_decel_mps2=p.follower_decel_mps2,
            follower_safe_decel_mps2=p.follower_safe_decel_mps2)
        self.meter = RampMeter(self.config, p.merge_downtrack_m)
        lat, lon = _point_at(ramp, meter_m)
        self.meter_latlon = (lat, lon)
        x, y, z = geodetic_to_ecef(lat, lon, 0.0)
        self._meter_ecef = (float(x), float(y), float(z))
        self.codec = default_codec()
        self._info_plan_id = str(uuid.UUID(bytes=self.rng.bytes(16), version=4))
        self._bsm: dict[str, MainlineVehicle] = {}
        self._detected: list[MainlineVehicle] = []
        self._platoons: dict[str, PlatoonRear] = {}
        self._rear_ids: dict[str, str] = {}  # platoon id -> the BSM id of its rear vehicle
        self.stats = {"info_sent": 0, "commands_sent": 0, "responses_sent": 0, "status_heard": 0,
                      "bsm_heard": 0, "platoon_info_heard": 0, "bad_frames": 0}
        outbound, inbound = comms_topics(self.infra_id)
        self._out = self.create_publisher(carma_msgs.V2xFrame, outbound)
        self.create_subscription(carma_msgs.V2xFrame, inbound, self._on_frame)
        if p.roadside_detector:
            self.create_subscription(carma_msgs.SimWorldState, "/sim/world_state", self._on_world_state)
        self.create_timer(1.0 / p.info_rate_hz, self._send_info)
        self.create_timer(1.0 / p.command_rate_hz, self._tick)

    # ------------------------------------------------------------------ outgoing
    def _mheader(self, recipient: str, plan_id: str, now: float) -> Any:
        return carma_msgs.MobilityHeader(header=header(now), sender_id=self.infra_id, recipient_id=recipient,
                                         sender_bsm_id="00000000", plan_id=plan_id,
                                         timestamp_ms=round(now * 1000.0))

    def _send(self, message_id: int, value: dict[str, Any]) -> None:
        try:
            payload = self.codec.encode({"messageId": message_id, "value": value})
        except (CodecError, ConversionError) as exc:
            self.log.error(f"cannot encode a mobility message: {exc}")
            return
        self._out.publish(carma_msgs.V2xFrame(header=header(self.now()), psid=tables.PSID_MOBILITY, channel="dsrc",
                                              payload=np.frombuffer(payload, dtype=np.uint8)))

    def _send_info(self) -> None:
        now = self.now()
        cfg = self.config
        ms = round(now * 1000.0)
        x, y, z = self._meter_ecef
        loc = carma_msgs.MobilityLocation(ecef_x_m=x, ecef_y_m=y, ecef_z_m=z, known=True, timestamp_ms=ms)
        msg = carma_msgs.MobilityRequest(
            m_header=self._mheader(carma_msgs.MobilityHeader.BROADCAST, self._info_plan_id, now), strategy=STRATEGY,
            plan_type=carma_msgs.MobilityRequest.PLAN_UNKNOWN, urgency=0, location=loc,
            strategy_params=format_info(cfg.radius_m, cfg.merge_dist_m, cfg.merge_length_m),
            has_trajectory=False, has_expiration=True,
            expiration_ms=ms + round(1000.0 / self.params.info_rate_hz))
        self._send(tables.MOBILITY_REQUEST, convert.request_to_raw(msg))
        self.stats["info_sent"] += 1

    def _respond(self, request: Any, accepted: bool, reason: int, now: float) -> None:
        msg = carma_msgs.MobilityResponse(
            m_header=self._mheader(request.m_header.sender_id, request.m_header.plan_id, now),
            urgency=0, is_accepted=accepted, plan_type=int(request.plan_type), reason=reason,
            repeat=_REPEAT_REQUEST_AGAIN)
        self._send(tables.MOBILITY_RESPONSE, convert.response_to_raw(msg))
        self.stats["responses_sent"] += 1

    def _tick(self) -> None:
        now = self.now()
        mainline = list(self._bsm.values()) + self._detected
        platoons = [self._rear_from_bsm(p, now) for p in self._platoons.values()]
        session = self.meter.session
        command = self.meter.step(now, mainline, platoons)
        if command is None or session is None or self.meter.session is not session:
            return
        msg = carma_msgs.MobilityOperation(
            m_header=self._mheader(session.vehicle_id, session.plan_id, now), strategy=STRATEGY,
            operation_params=format_command(command.speed_mps, command.accel_mps2, command.steering_angle_deg))
        self._send(tables.MOBILITY_OPERATION, convert.operation_to_raw(msg))
        self.stats["commands_sent"] += 1

    def _rear_from_bsm(self, platoon: PlatoonRear, now: float) -> PlatoonRear:
        """The platoon's rear from the rear vehicle's own BSM when the RSU hears it (the INFO's
        ``DTD - LENGTH`` is the leader's estimate, metres off on another vehicle's route axis)."""
        v = self._bsm.get(self._rear_ids.get(platoon.platoon_id, ""))
        if v is None or now - v.stamp_s > self.params.stale_track_s:
            return platoon
        return PlatoonRear(platoon.platoon_id, v.downtrack_m - v.length_m, v.speed_mps, platoon.size, v.stamp_s)

    # ------------------------------------------------------------------ incoming
    def _for_us(self, recipient: str) -> bool:
        return recipient in (self.infra_id, carma_msgs.MobilityHeader.BROADCAST, "")

    def _on_frame(self, frame: Any) -> None:
        psid = int(frame.psid)
        if psid not in (tables.PSID_MOBILITY, tables.PSID_BSM):
            return
        now = self.now()
        try:
            decoded = self.codec.decode(bytes(np.asarray(frame.payload, dtype=np.uint8)))
            mid = decoded.get("messageId")
            if mid == tables.BASIC_SAFETY_MESSAGE:
                self._on_bsm(convert.bsm_from_raw(decoded["value"], now), now)
            elif mid == tables.MOBILITY_REQUEST:
                self._on_request(convert.request_from_raw(decoded["value"], now), now)
            elif mid == tables.MOBILITY_RESPONSE:
                self._on_response(convert.response_from_raw(decoded["value"], now), now)
            elif mid == tables.MOBILITY_OPERATION:
                self._on_operation(convert.operation_from_raw(decoded["value"], now), now)
        except (CodecError, ConversionError, KeyError, ValueError) as exc:
            self.stats["bad_frames"] += 1
            self.log.debug(f"undecodable frame from {frame.peer_id!r}: {exc}")

    def _on_request(self, request: Any, now: float) -> None:
        if request.strategy != STRATEGY or request.m_header.sender_id == self.infra_id:
            return
        if request.m_header.recipient_id != self.infra_id:
            return  # another RSU's session (or a broadcast INFO of another meter)
        try:
            merge = parse_merge(request.strategy_params)
        except MergeProtocolError as exc:
            self.stats["bad_frames"] += 1
            self.log.warning(f"MERGE request from {request.m_header.sender_id}: {exc}")
            return
        accepted, why = self.meter.on_merge_request(request.m_header.sender_id, request.m_header.plan_id, merge, now)
        if accepted:
            reason = _REASON_ACCEPTED
            self.log.info(f"metering {request.m_header.sender_id} ({merge.dist_m:.1f} m from the meter)")
        else:
            reason = _REASON_OTHERWISE_ENGAGED if why.startswith("metering") else _REASON_INSUFFICIENT_TIME
            self.log.info(f"refused {request.m_header.sender_id}: {why}")
        self._respond(request, accepted, reason, now)

    def _on_response(self, response: Any, now: float) -> None:
        s = self.meter.session
        if (s is not None and self._for_us(response.m_header.recipient_id) and not response.is_accepted
                and response.m_header.sender_id == s.vehicle_id and response.m_header.plan_id == s.plan_id):
            self.meter.on_nack(s.vehicle_id, now)

    def _on_operation(self, op: Any, now: float) -> None:
        if op.strategy == STRATEGY:
            if op.m_header.recipient_id != self.infra_id:
                return
            try:
                status = parse_status(op.operation_params)
            except MergeProtocolError as exc:
                self.stats["bad_frames"] += 1
                self.log.debug(f"STATUS from {op.m_header.sender_id}: {exc}")
                return
            self.stats["status_heard"] += 1
            self.meter.on_status(op.m_header.sender_id, status, now)
        elif op.strategy == PLATOONING_STRATEGY and op.operation_params.startswith("INFO|"):
            rear = _platoon_rear(op.m_header.plan_id, op.operation_params, now)
            if rear is not None:
                self.stats["platoon_info_heard"] += 1
                self._platoons[rear.platoon_id] = rear
                self._rear_ids[rear.platoon_id] = _rear_bsm_id(op.operation_params) or op.m_header.sender_bsm_id

    def _on_bsm(self, bsm: Any, now: float) -> None:
        self.stats["bsm_heard"] += 1
        if not bsm.position_known:
            return
        along, off = self.mainline.locate(bsm.latitude_deg, bsm.longitude_deg)
        if off > 0.5 * self.params.lane_width_m:
            self._bsm.pop(bsm.temporary_id, None)
            return
        length = self.params.vehicle_length_m
        speed = bsm.speed_mps if bsm.speed_known else 0.0
        # The BSM reports the vehicle's reference point (its middle): the front is half a length on.
        self._bsm[bsm.temporary_id] = MainlineVehicle(f"bsm:{bsm.temporary_id}", along + 0.5 * length, speed,
                                                      length, now)
        for key in [k for k, v in self._bsm.items() if now - v.stamp_s > self.params.stale_track_s]:
            del self._bsm[key]

    def _on_world_state(self, msg: Any) -> None:
        p: RampMeterParams = self.params
        now = self.now()
        lo = p.merge_downtrack_m - p.detector_upstream_m
        hi = p.merge_downtrack_m + p.detector_downstream_m
        s = np.asarray(msg.downtrack_m, dtype=float)
        vehicles = msg.vehicles
        rows = [k for k in range(min(len(s), len(vehicles))) if lo <= s[k] <= hi]
        if not rows:
            self._detected = []
            return
        # In the mainline lane: within half a lane of its line (the lane index a vehicle
        # reports counts from the rightmost lane present, which a ramp changes).
        off = _offsets_m(self.mainline, np.array([vehicles[k].latitude_deg for k in rows]),
                         np.array([vehicles[k].longitude_deg for k in rows]))
        self._detected = [MainlineVehicle(vehicles[k].vehicle_id, float(s[k]), float(vehicles[k].speed_mps),
                                          float(vehicles[k].length_m), now)
                          for k, d in zip(rows, off) if d <= 0.5 * p.lane_width_m]

    def report(self) -> dict[str, Any]:
        """Counters and session events (for the scenario report)."""
        out = self.meter.report()
        out["radio"] = dict(self.stats)
        return out


def _platoon_rear(platoon_id: str, text: str, now: float) -> PlatoonRear | None:
    """The rear of the platoon an ``INFO|REAR:..,LENGTH:..,SPEED:..,SIZE:..,DTD:..`` describes."""
    try:
        fields = dict(item.split(":", 1) for item in text[len("INFO|"):].split(","))
        length, speed = float(fields["LENGTH"]), float(fields["SPEED"])
        size, dtd = int(fields["SIZE"]), float(fields["DTD"])
    except (KeyError, ValueError):
        return None
    if not all(math.isfinite(x) for x in (length, speed, dtd)):
        return None
    return PlatoonRear(platoon_id, dtd - length, speed, size, now)


def _rear_bsm_id(text: str) -> str:
    """The ``REAR:<bsm id>`` of a platooning INFO (upper case), "" when absent."""
    for item in text[len("INFO|"):].split(","):
        key, _, value = item.partition(":")
        if key == "REAR":
            return value.strip().upper()
    return ""


def add_ramp_meter(ctx: Any, spec: Any, params: dict) -> None:
    """Infrastructure app ``ramp_meter``: a :class:`RampMeterNode` in ``/<spec.id>``, the meter at
    the node's ``downtrack_m``."""
    node = ctx.add_node(RampMeterNode, APP_NAME, f"/{spec.id}", dict(params),
                        params_source=f"infrastructure {spec.id!r} app {APP_NAME}",
                        meter_downtrack_m=float(spec.downtrack_m))
    return node


add_ramp_meter.Params = RampMeterParams  # validated at scenario load
