"""Conversions between raw J2735 values (the JSON form) and the platform's SI messages.

Raw -> SI maps every "unavailable" code to an explicit ``*_known = False`` (or an absent
optional), never to a number.  SI -> raw clamps to the J2735 saturation codes where the
standard defines them (e.g. speed 8190 = 163.8 m/s or more) and rejects what cannot be
represented with :class:`ConversionError`.  SPAT and MAP are :mod:`.spat_map`.

Raw units: lat/long 1e-7 deg, elevation 0.1 m, speed 0.02 m/s, heading 0.0125 deg,
steering 1.5 deg, acceleration 0.01 m/s^2, vertical acceleration 0.02 G, yaw rate
0.01 deg/s, size 1 cm, accuracy 0.05 m and 360/65535 deg, ECEF 1 cm, TimeMark 0.1 s.
"""

from __future__ import annotations

import math
from typing import Any

from carma.environment.v2x.errors import ConversionError
from carma.msgs import carma_msgs, stamp

STANDARD_GRAVITY_MPS2 = 9.80665

LAT_UNAVAILABLE = 900000001
LONG_UNAVAILABLE = 1800000001
ELEVATION_UNAVAILABLE = -4096
SPEED_UNAVAILABLE = 8191
HEADING_UNAVAILABLE = 28800
STEERING_UNAVAILABLE = 127
ACCEL_UNAVAILABLE = 2001
VERT_ACCEL_UNAVAILABLE = -127
SEC_MARK_UNAVAILABLE = 65535
AXIS_ACCURACY_UNAVAILABLE = 255
ORIENTATION_UNAVAILABLE = 65535
TIME_MARK_UNAVAILABLE = 36001
MINUTE_OF_YEAR_INVALID = 527040
RADIUS_STRAIGHT = 32767
ECEF_OFFSET_UNAVAILABLE = 501
ECEF_LIMIT_CM = 638363700

TRANSMISSION_NAMES = ["neutral", "park", "forwardGears", "reverseGears", "reserved1", "reserved2", "reserved3", "unavailable"]
PLAN_TYPES = [
    "unknown", "changingLanesToTheLeft", "changingLanesToTheRight", "joinPlatoonAtRear", "platoonFollowerJoin",
    "joinPlatoonFromFront", "platoonFrontJoin", "cutInFromSide", "platoonCutInJoin", "stopCreateGap",
    "cutInFrontDone", "cutInMidOrRearDone", "platoonDeparture", "deleteMember",
]
REASONS = [
    "unknown", "accepted", "safetyViolation", "insufficientTime", "planConflict", "otherwiseEngaged",
    "insufficientUrgency", "planUnclear", "other",
]
REPEATS = ["unknown", "requestAgain", "neverRequestAgain"]
#: The expiration sent for a request that states none: the largest 64-bit ms value (never).
#: CARMA's decoder reads trajectoryStart, trajectory and expiration of every request, and
#: reason and repeat of every response, without checking that they are present, so
#: outgoing messages always carry them.
NO_EXPIRATION_MS = 2**63 - 1


def clamp_code(value: float, lo: int, hi: int) -> int:
    """``value`` rounded to the nearest raw code and clamped to ``[lo, hi]`` (J2735's
    saturation codes sit at the ends of the ranges)."""
    return int(max(lo, min(hi, round(value))))


def require_finite(value: float, what: str) -> float:
    """``value`` itself, or :class:`ConversionError` naming ``what`` when it is NaN or
    infinite (nothing to encode)."""
    if not math.isfinite(value):
        raise ConversionError(f"{what} is not a finite number: {value!r}")
    return value


# ------------------------------------------------------------------ BSM


def bsm_from_raw(value: dict[str, Any], stamp_s: float) -> Any:
    """A decoded BasicSafetyMessage value -> ``carma_msgs.BSM`` (stamped ``stamp_s``)."""
    try:
        core = value["coreData"]
        msg = carma_msgs.BSM()
        msg.header.stamp = stamp(stamp_s)
        msg.temporary_id = core["id"].upper()
        msg.msg_count = core["msgCnt"]
        msg.sec_mark_known = core["secMark"] != SEC_MARK_UNAVAILABLE and core["secMark"] < 60000
        msg.sec_mark_ms = core["secMark"] if msg.sec_mark_known else 0
        lat, lon = core["lat"], core["long"]
        msg.position_known = lat != LAT_UNAVAILABLE and lon != LONG_UNAVAILABLE
        if msg.position_known:
            msg.latitude_deg = lat * 1e-7
            msg.longitude_deg = lon * 1e-7
        msg.elevation_known = core["elev"] != ELEVATION_UNAVAILABLE
        msg.elevation_m = core["elev"] * 0.1 if msg.elevation_known else 0.0
        acc = core["accuracy"]
        msg.semi_major_known = acc["semiMajor"] != AXIS_ACCURACY_UNAVAILABLE
        msg.semi_major_m = acc["semiMajor"] * 0.05 if msg.semi_major_known else 0.0
        msg.semi_minor_known = acc["semiMinor"] != AXIS_ACCURACY_UNAVAILABLE
        msg.semi_minor_m = acc["semiMinor"] * 0.05 if msg.semi_minor_known else 0.0
        msg.orientation_known = acc["orientation"] != ORIENTATION_UNAVAILABLE
        msg.orientation_deg = acc["orientation"] * 360.0 / 65535.0 if msg.orientation_known else 0.0
        msg.transmission = TRANSMISSION_NAMES.index(core["transmission"])
        msg.speed_known = core["speed"] != SPEED_UNAVAILABLE
        msg.speed_mps = core["speed"] * 0.02 if msg.speed_known else 0.0
        msg.heading_known = core["heading"] != HEADING_UNAVAILABLE
        msg.heading_deg = core["heading"] * 0.0125 if msg.heading_known else 0.0
        msg.steering_wheel_angle_known = core["angle"] != STEERING_UNAVAILABLE
        msg.steering_wheel_angle_deg = core["angle"] * 1.5 if msg.steering_wheel_angle_known else 0.0
        accel = core["accelSet"]
        msg.accel_long_known = accel["long"] != ACCEL_UNAVAILABLE
        msg.accel_long_mps2 = accel["long"] * 0.01 if msg.accel_long_known else 0.0
        msg.accel_lat_known = accel["lat"] != ACCEL_UNAVAILABLE
        msg.accel_lat_mps2 = accel["lat"] * 0.01 if msg.accel_lat_known else 0.0
        msg.accel_vert_known = accel["vert"] != VERT_ACCEL_UNAVAILABLE
        msg.accel_vert_mps2 = accel["vert"] * 0.02 * STANDARD_GRAVITY_MPS2 if msg.accel_vert_known else 0.0
        msg.yaw_rate_rps = -math.radians(accel["yaw"] * 0.01)
        brakes = core["brakes"]["wheelBrakes"]
        bits = int(brakes["value"], 16) >> 3 if brakes["value"] else 0
        msg.wheel_brakes = bits & 0x1F
        msg.brakes_applied = not bits & 0x10 and bool(bits & 0x0F)
        size = core["size"]
        msg.size_known = size["width"] > 0 and size["length"] > 0
        if msg.size_known:
            msg.width_m = size["width"] * 0.01
            msg.length_m = size["length"] * 0.01
        for part in value.get("partII", []):
            content = part.get("partII-Value")
            if part.get("partII-Id") == 0 and isinstance(content, dict) and "pathPrediction" in content:
                prediction = content["pathPrediction"]
                msg.path_prediction_known = True
                msg.path_straight = abs(prediction["radiusOfCurve"]) == RADIUS_STRAIGHT
                msg.radius_of_curvature_m = 0.0 if msg.path_straight else prediction["radiusOfCurve"] * 0.1
                msg.path_confidence = prediction["confidence"] * 0.005
    except (KeyError, TypeError, ValueError) as exc:
        raise ConversionError(f"BSM value lacks or mangles a field: {exc}") from exc
    return msg


def brake_bits(unavailable: bool, lf: bool = False, lr: bool = False, rf: bool = False, rr: bool = False) -> dict[str, Any]:
    """A BrakeAppliedStatus BIT STRING in the JSON form."""
    bits = (unavailable << 4) | (lf << 3) | (lr << 2) | (rf << 1) | rr
    return {"value": f"{bits << 3:02X}", "length": 5}


def bsm_core_to_raw(msg: Any) -> dict[str, Any]:
    """``carma_msgs.BSM`` -> BSMcoreData value (unknown fields get J2735's unavailable codes)."""
    temp_id = msg.temporary_id.upper()
    if len(temp_id) != 8 or any(c not in "0123456789ABCDEF" for c in temp_id):
        raise ConversionError(f"temporary_id must be 8 hex characters, got {msg.temporary_id!r}")
    if msg.position_known:
        lat = clamp_code(require_finite(msg.latitude_deg, "latitude_deg") * 1e7, -900000000, 900000000)
        lon = clamp_code(require_finite(msg.longitude_deg, "longitude_deg") * 1e7, -1799999999, 1800000000)
    else:
        lat, lon = LAT_UNAVAILABLE, LONG_UNAVAILABLE
    core = {
        "msgCnt": int(msg.msg_count) % 128,
        "id": temp_id,
        "secMark": int(msg.sec_mark_ms) if msg.sec_mark_known else SEC_MARK_UNAVAILABLE,
        "lat": lat,
        "long": lon,
        "elev": clamp_code(msg.elevation_m * 10, -4095, 61439) if msg.elevation_known else ELEVATION_UNAVAILABLE,
        "accuracy": {
            "semiMajor": clamp_code(msg.semi_major_m / 0.05, 0, 254) if msg.semi_major_known else AXIS_ACCURACY_UNAVAILABLE,
            "semiMinor": clamp_code(msg.semi_minor_m / 0.05, 0, 254) if msg.semi_minor_known else AXIS_ACCURACY_UNAVAILABLE,
            "orientation": clamp_code((msg.orientation_deg % 360.0) * 65535.0 / 360.0, 0, 65534)
            if msg.orientation_known else ORIENTATION_UNAVAILABLE,
        },
        "transmission": TRANSMISSION_NAMES[msg.transmission] if msg.transmission < 8 else "unavailable",
        "speed": clamp_code(msg.speed_mps / 0.02, 0, 8190) if msg.speed_known else SPEED_UNAVAILABLE,
        "heading": clamp_code((msg.heading_deg % 360.0) / 0.0125, 0, 28799) if msg.heading_known else HEADING_UNAVAILABLE,
        "angle": clamp_code(msg.steering_wheel_angle_deg / 1.5, -126, 126) if msg.steering_wheel_angle_known else STEERING_UNAVAILABLE,
        "accelSet": {
            "long": clamp_code(msg.accel_long_mps2 / 0.01, -2000, 2000) if msg.accel_long_known else ACCEL_UNAVAILABLE,
            "lat": clamp_code(msg.accel_lat_mps2 / 0.01, -2000, 2000) if msg.accel_lat_known else ACCEL_UNAVAILABLE,
            "vert": clamp_code(msg.accel_vert_mps2 / (0.02 * STANDARD_GRAVITY_MPS2), -126, 127)
            if msg.accel_vert_known else VERT_ACCEL_UNAVAILABLE,
            "yaw": clamp_code(-math.degrees(require_finite(msg.yaw_rate_rps, "yaw_rate_rps")) / 0.01, -32767, 32767),
        },
        "brakes": {
            "wheelBrakes": {"value": f"{(int(msg.wheel_brakes) & 0x1F) << 3:02X}", "length": 5},
            "traction": "unavailable",
            "abs": "unavailable",
            "scs": "unavailable",
            "brakeBoost": "unavailable",
            "auxBrakes": "unavailable",
        },
        "size": {
            "width": clamp_code(msg.width_m / 0.01, 0, 1023) if msg.size_known else 0,
            "length": clamp_code(msg.length_m / 0.01, 0, 4095) if msg.size_known else 0,
        },
    }
    return core


def accuracy_from_covariance(cov_en_m2: tuple[float, float, float]) -> tuple[float, float, float] | None:
    """(semi-major m, semi-minor m, orientation deg clockwise from north) of a 1-sigma ellipse.

    ``cov_en_m2`` is (var_east, var_north, cov_east_north).  None when not positive
    semi-definite or not finite.
    """
    var_e, var_n, cov_en = cov_en_m2
    if not all(math.isfinite(v) for v in cov_en_m2) or var_e < 0 or var_n < 0:
        return None
    mean = 0.5 * (var_e + var_n)
    diff = math.hypot(0.5 * (var_e - var_n), cov_en)
    major, minor = mean + diff, mean - diff
    if minor < -1e-12:
        return None
    # Angle of the major axis from east (counter-clockwise), then as a compass bearing.
    theta_from_east = 0.5 * math.atan2(2.0 * cov_en, var_e - var_n)
    bearing = (90.0 - math.degrees(theta_from_east)) % 180.0
    return math.sqrt(max(major, 0.0)), math.sqrt(max(minor, 0.0)), bearing


# ------------------------------------------------------------------ mobility messages


def parse_timestamp_ms(text: str, what: str = "timestamp") -> int:
    """The 19-digit decimal ms timestamp of a mobility message -> int."""
    if not isinstance(text, str) or not text.isdigit():
        raise ConversionError(f"{what} must be a string of decimal digits, got {text!r}")
    return int(text)


def format_timestamp_ms(timestamp_ms: int) -> str:
    """ms since the epoch -> the 19-character, zero-padded decimal string."""
    if timestamp_ms < 0 or timestamp_ms >= 10**19:
        raise ConversionError(f"timestamp {timestamp_ms} ms does not fit 19 digits")
    return f"{int(timestamp_ms):019d}"


def header_from_raw(raw: dict[str, Any], stamp_s: float) -> Any:
    header = carma_msgs.MobilityHeader()
    header.header.stamp = stamp(stamp_s)
    header.sender_id = raw["hostStaticId"]
    header.recipient_id = raw["targetStaticId"]
    header.sender_bsm_id = raw["hostBSMId"]
    header.plan_id = raw["planId"]
    header.timestamp_ms = parse_timestamp_ms(raw["timestamp"], "header.timestamp")
    return header


def header_to_raw(header: Any) -> dict[str, Any]:
    """MobilityHeader -> raw, applying the header rules (lengths checked by the codec)."""
    recipient = header.recipient_id or carma_msgs.MobilityHeader.BROADCAST
    bsm_id = (header.sender_bsm_id or "00000000").upper()
    plan_id = header.plan_id or "00000000-0000-0000-0000-000000000000"
    if len(plan_id) != 36:
        raise ConversionError(f"plan_id must be a 36-character UUID, got {plan_id!r}")
    if len(bsm_id) != 8:
        raise ConversionError(f"sender_bsm_id must be 8 hex characters, got {bsm_id!r}")
    return {
        "hostStaticId": header.sender_id,
        "targetStaticId": recipient,
        "hostBSMId": bsm_id,
        "planId": plan_id,
        "timestamp": format_timestamp_ms(int(header.timestamp_ms)),
    }


def location_from_raw(raw: dict[str, Any]) -> Any:
    loc = carma_msgs.MobilityLocation()
    x, y, z = raw["ecefX"], raw["ecefY"], raw["ecefZ"]
    loc.known = not (x == 0 and y == 0 and z == 0)  # the Earth's centre: all axes unavailable
    loc.ecef_x_m, loc.ecef_y_m, loc.ecef_z_m = x * 0.01, y * 0.01, z * 0.01
    loc.timestamp_ms = parse_timestamp_ms(raw["timestamp"], "location.timestamp")
    return loc


def location_to_raw(loc: Any) -> dict[str, Any]:
    if not loc.known:
        x = y = z = 0
    else:
        x, y, z = (_ecef_cm(v, axis) for v, axis in ((loc.ecef_x_m, "x"), (loc.ecef_y_m, "y"), (loc.ecef_z_m, "z")))
    return {"ecefX": x, "ecefY": y, "ecefZ": z, "timestamp": format_timestamp_ms(int(loc.timestamp_ms))}


def _ecef_cm(value_m: float, axis: str) -> int:
    cm = round(require_finite(value_m, f"ecef_{axis}_m") * 100.0)
    if abs(cm) > ECEF_LIMIT_CM:
        raise ConversionError(f"ecef_{axis}_m {value_m} is outside +-{ECEF_LIMIT_CM / 100} m")
    return cm


def trajectory_from_raw(start: Any, offsets: list[dict[str, Any]], step_ms: int = 100) -> list[Any]:
    """Offsets (cm, relative to the previous point, 0.1 s apart) -> absolute locations."""
    points = []
    x, y, z = start.ecef_x_m, start.ecef_y_m, start.ecef_z_m
    t = start.timestamp_ms
    for off in offsets:
        t += step_ms
        point = carma_msgs.MobilityLocation()
        point.timestamp_ms = t
        dx, dy, dz = off["offsetX"], off["offsetY"], off["offsetZ"]
        if ECEF_OFFSET_UNAVAILABLE in (dx, dy, dz) or not start.known:
            point.known = False
        else:
            x, y, z = x + dx * 0.01, y + dy * 0.01, z + dz * 0.01
            point.ecef_x_m, point.ecef_y_m, point.ecef_z_m, point.known = x, y, z, True
        points.append(point)
    return points


def trajectory_to_raw(start: Any, points: list[Any]) -> list[dict[str, int]]:
    """Absolute locations -> cm offsets from the previous point (501 for unknown points)."""
    if len(points) > 60:
        raise ConversionError(f"a trajectory holds at most 60 points, got {len(points)}")
    out = []
    base = [_ecef_cm(start.ecef_x_m, "x"), _ecef_cm(start.ecef_y_m, "y"), _ecef_cm(start.ecef_z_m, "z")] if start.known else None
    for i, point in enumerate(points):
        if not point.known or base is None:
            out.append({"offsetX": ECEF_OFFSET_UNAVAILABLE, "offsetY": ECEF_OFFSET_UNAVAILABLE, "offsetZ": ECEF_OFFSET_UNAVAILABLE})
            continue
        cm = [_ecef_cm(point.ecef_x_m, "x"), _ecef_cm(point.ecef_y_m, "y"), _ecef_cm(point.ecef_z_m, "z")]
        delta = [c - b for c, b in zip(cm, base)]
        if any(abs(d) > 500 for d in delta):
            raise ConversionError(f"trajectory point {i} is more than 5 m from the previous one")
        out.append({"offsetX": delta[0], "offsetY": delta[1], "offsetZ": delta[2]})
        base = cm
    return out


def request_from_raw(value: dict[str, Any], stamp_s: float) -> Any:
    """TestMessage00 value -> ``carma_msgs.MobilityRequest``."""
    try:
        body = value["body"]
        msg = carma_msgs.MobilityRequest()
        msg.m_header = header_from_raw(value["header"], stamp_s)
        msg.strategy = body["strategy"]
        msg.plan_type = _index(PLAN_TYPES, body["planType"])
        msg.urgency = body["urgency"]
        msg.location = location_from_raw(body["location"])
        msg.strategy_params = body["strategyParams"]
        if "trajectoryStart" in body:
            start = location_from_raw(body["trajectoryStart"])
            points = trajectory_from_raw(start, body.get("trajectory", []))
            # A start at the location with no points is how a request without a path reads.
            if points or body["trajectoryStart"] != body["location"]:
                msg.has_trajectory = True
                msg.trajectory_start = start
                msg.trajectory = points
        if "expiration" in body:
            expiration_ms = parse_timestamp_ms(body["expiration"], "expiration")
            if expiration_ms != NO_EXPIRATION_MS:
                msg.has_expiration = True
                msg.expiration_ms = expiration_ms
    except (KeyError, TypeError) as exc:
        raise ConversionError(f"MobilityRequest value lacks a field: {exc}") from exc
    return msg


def request_to_raw(msg: Any) -> dict[str, Any]:
    body: dict[str, Any] = {
        "strategy": msg.strategy,
        "planType": PLAN_TYPES[msg.plan_type] if msg.plan_type < len(PLAN_TYPES) else "unknown",
        "urgency": int(msg.urgency),
        "location": location_to_raw(msg.location),
        "strategyParams": msg.strategy_params,
    }
    # Every OPTIONAL field is sent (see NO_EXPIRATION_MS): no path is a start at the location
    # with no points, no expiration is NO_EXPIRATION_MS.
    if msg.has_trajectory:
        body["trajectoryStart"] = location_to_raw(msg.trajectory_start)
        body["trajectory"] = trajectory_to_raw(msg.trajectory_start, list(msg.trajectory))
    else:
        body["trajectoryStart"] = dict(body["location"])
        body["trajectory"] = []
    body["expiration"] = format_timestamp_ms(int(msg.expiration_ms) if msg.has_expiration else NO_EXPIRATION_MS)
    return {"header": header_to_raw(msg.m_header), "body": body}


def response_from_raw(value: dict[str, Any], stamp_s: float) -> Any:
    """TestMessage01 value -> ``carma_msgs.MobilityResponse``."""
    try:
        body = value["body"]
        msg = carma_msgs.MobilityResponse()
        msg.m_header = header_from_raw(value["header"], stamp_s)
        msg.urgency = body["urgency"]
        msg.is_accepted = body["isAccepted"]
        msg.plan_type = _index(PLAN_TYPES, body["planType"])
        msg.reason = _index(REASONS, body["reason"]) if "reason" in body else carma_msgs.MobilityResponse.REASON_NONE
        msg.repeat = _index(REPEATS, body["repeat"]) if "repeat" in body else carma_msgs.MobilityResponse.REPEAT_NONE
    except (KeyError, TypeError) as exc:
        raise ConversionError(f"MobilityResponse value lacks a field: {exc}") from exc
    return msg


def response_to_raw(msg: Any) -> dict[str, Any]:
    body: dict[str, Any] = {
        "urgency": int(msg.urgency),
        "isAccepted": bool(msg.is_accepted),
        "planType": PLAN_TYPES[msg.plan_type] if msg.plan_type < len(PLAN_TYPES) else "unknown",
    }
    # Always sent (see NO_EXPIRATION_MS); a message that states none says "unknown".
    body["reason"] = REASONS[msg.reason] if msg.reason < len(REASONS) else "unknown"
    body["repeat"] = REPEATS[msg.repeat] if msg.repeat < len(REPEATS) else "unknown"
    return {"header": header_to_raw(msg.m_header), "body": body}


def path_from_raw(value: dict[str, Any], stamp_s: float) -> Any:
    """TestMessage02 value -> ``carma_msgs.MobilityPath``."""
    try:
        msg = carma_msgs.MobilityPath()
        msg.m_header = header_from_raw(value["header"], stamp_s)
        msg.location = location_from_raw(value["body"]["location"])
        msg.trajectory = trajectory_from_raw(msg.location, value["body"]["trajectory"])
    except (KeyError, TypeError) as exc:
        raise ConversionError(f"MobilityPath value lacks a field: {exc}") from exc
    return msg


def path_to_raw(msg: Any) -> dict[str, Any]:
    return {
        "header": header_to_raw(msg.m_header),
        "body": {"location": location_to_raw(msg.location), "trajectory": trajectory_to_raw(msg.location, list(msg.trajectory))},
    }


def operation_from_raw(value: dict[str, Any], stamp_s: float) -> Any:
    """TestMessage03 value -> ``carma_msgs.MobilityOperation``."""
    try:
        msg = carma_msgs.MobilityOperation()
        msg.m_header = header_from_raw(value["header"], stamp_s)
        msg.strategy = value["body"]["strategy"]
        msg.operation_params = value["body"]["operationParams"]
    except (KeyError, TypeError) as exc:
        raise ConversionError(f"MobilityOperation value lacks a field: {exc}") from exc
    return msg


def operation_to_raw(msg: Any) -> dict[str, Any]:
    return {
        "header": header_to_raw(msg.m_header),
        "body": {"strategy": msg.strategy, "operationParams": msg.operation_params},
    }


def _index(names: list[str], name: str) -> int:
    return names.index(name) if name in names else 0


# ------------------------------------------------------------------ TIM


def tim_to_overrides(value: dict[str, Any], now_s: float, source: str = "TIM") -> list[Any]:
    """A TravelerInformation value -> route overrides (ADVISORY with the ITIS content).

    Each data frame becomes one override in force for its duration from now; the text is
    the ITIS text phrases and codes of the content.  Position along the route is left to
    the route node (the whole route: 0..inf downtrack).
    """
    overrides = []
    packet = value.get("packetID", "")
    for i, frame in enumerate(value.get("dataFrames", [])):
        override = carma_msgs.RouteOverride()
        override.header.stamp = stamp(now_s)
        override.id = f"tim-{packet or value.get('msgCnt', 0)}-{i}"
        override.type = carma_msgs.RouteOverride.ADVISORY
        override.start_downtrack_m = 0.0
        override.end_downtrack_m = math.inf
        duration_min = frame.get("duratonTime", frame.get("durationTime", 0))
        override.expiry_s = now_s + 60.0 * (duration_min if duration_min < 32000 else 1e6)
        override.source = source
        (kind, items), = frame["content"].items()
        words = []
        for item in items:
            (choice, content), = item["item"].items()
            words.append(str(content) if choice == "text" else f"ITIS {content}")
        override.message = f"{kind}: " + "; ".join(words)
        overrides.append(override)
    return overrides
