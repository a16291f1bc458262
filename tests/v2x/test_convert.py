"""Raw J2735 <-> SI conversions: units, unavailable codes as explicit unknowns."""

from __future__ import annotations

import math
from typing import Any

import pytest

from carma.environment.v2x import J2735Codec, convert, spat_map
from carma.environment.v2x.errors import ConversionError
from carma.msgs import carma_msgs

BSM_HEX = "001425067C0EB5842562E66E8A2B9EA6C96408B97FFFFFFF900027D9637D07D0007FFF8000640FA0"
MOBILITY_REQUEST_FIELDS = {"strategy": "Carma/Platooning", "plan_type": 4, "urgency": 50}


@pytest.fixture()
def bsm_value(codec: J2735Codec) -> dict[str, Any]:
    return codec.decode(bytes.fromhex(BSM_HEX))["value"]


def test_bsm_vector_converts_to_si(bsm_value: dict[str, Any]) -> None:
    msg = convert.bsm_from_raw(bsm_value, 12.5)
    assert msg.temporary_id == "F03AD610"
    assert msg.latitude_deg == pytest.approx(38.9557079)
    assert msg.longitude_deg == pytest.approx(-77.1505975)
    assert msg.elevation_m == pytest.approx(37.0)
    assert msg.heading_deg == pytest.approx(127.5125)
    assert msg.steering_wheel_angle_deg == pytest.approx(-40.5)
    assert msg.speed_known and msg.speed_mps == 0.0
    assert msg.transmission == carma_msgs.BSM.TRANSMISSION_PARK
    assert msg.header.stamp.sec == 12 and msg.header.stamp.nanosec == 500_000_000


@pytest.mark.parametrize(
    ("path", "raw", "known_field", "value_field"),
    [
        (("speed",), 8191, "speed_known", "speed_mps"),
        (("heading",), 28800, "heading_known", "heading_deg"),
        (("elev",), -4096, "elevation_known", "elevation_m"),
        (("lat",), 900000001, "position_known", "latitude_deg"),
        (("angle",), 127, "steering_wheel_angle_known", "steering_wheel_angle_deg"),
        (("accelSet", "long"), 2001, "accel_long_known", "accel_long_mps2"),
        (("accelSet", "vert"), -127, "accel_vert_known", "accel_vert_mps2"),
        (("accuracy", "semiMajor"), 255, "semi_major_known", "semi_major_m"),
        (("accuracy", "orientation"), 65535, "orientation_known", "orientation_deg"),
        (("secMark",), 65535, "sec_mark_known", "sec_mark_ms"),
    ],
)
def test_unavailable_codes_become_unknown(
    bsm_value: dict[str, Any], path: tuple[str, ...], raw: int, known_field: str, value_field: str
) -> None:
    node = bsm_value["coreData"]
    for step in path[:-1]:
        node = node[step]
    node[path[-1]] = raw
    msg = convert.bsm_from_raw(bsm_value, 0.0)
    assert getattr(msg, known_field) is False
    assert getattr(msg, value_field) == 0


@pytest.mark.parametrize(
    ("field", "value", "raw_path", "raw"),
    [
        ("speed_mps", 200.0, ("speed",), 8190),
        ("accel_long_mps2", 35.0, ("accelSet", "long"), 2000),
        ("accel_long_mps2", -35.0, ("accelSet", "long"), -2000),
        ("steering_wheel_angle_deg", 400.0, ("angle",), 126),
        ("heading_deg", 360.0, ("heading",), 0),
        ("elevation_m", 9000.0, ("elev",), 61439),
    ],
)
def test_si_to_raw_saturates_at_j2735_limits(
    bsm_value: dict[str, Any], field: str, value: float, raw_path: tuple[str, ...], raw: int
) -> None:
    msg = convert.bsm_from_raw(bsm_value, 0.0)
    setattr(msg, field, value)
    core = convert.bsm_core_to_raw(msg)
    for step in raw_path:
        core = core[step]
    assert core == raw


def test_bsm_si_round_trip_reproduces_the_core(bsm_value: dict[str, Any]) -> None:
    msg = convert.bsm_from_raw(bsm_value, 0.0)
    core = convert.bsm_core_to_raw(msg)
    original = bsm_value["coreData"]
    for key in ("msgCnt", "id", "secMark", "lat", "long", "elev", "accuracy", "transmission", "speed", "heading", "angle", "size"):
        assert core[key] == original[key], key
    assert core["accelSet"] == original["accelSet"]


def test_unknown_values_encode_as_unavailable_codes() -> None:
    msg = carma_msgs.BSM(temporary_id="0A0B0C0D")
    core = convert.bsm_core_to_raw(msg)
    assert (core["lat"], core["long"], core["speed"], core["heading"], core["elev"]) == (
        900000001, 1800000001, 8191, 28800, -4096,
    )


def test_bad_temporary_id_is_rejected() -> None:
    with pytest.raises(ConversionError, match="temporary_id"):
        convert.bsm_core_to_raw(carma_msgs.BSM(temporary_id="XYZ"))


def test_yaw_rate_sign_follows_ros_convention(bsm_value: dict[str, Any]) -> None:
    bsm_value["coreData"]["accelSet"]["yaw"] = 1000  # 10 deg/s clockwise
    assert convert.bsm_from_raw(bsm_value, 0.0).yaw_rate_rps == pytest.approx(-math.radians(10.0))


@pytest.mark.parametrize(
    ("cov", "expected"),
    [
        ((0.25, 0.09, 0.0), (0.5, 0.3, 90.0)),
        ((0.09, 0.25, 0.0), (0.5, 0.3, 0.0)),
        ((0.17, 0.17, 0.08), (0.5, 0.3, 45.0)),
    ],
)
def test_accuracy_ellipse_from_covariance(cov: tuple[float, float, float], expected: tuple[float, float, float]) -> None:
    major, minor, bearing = convert.accuracy_from_covariance(cov)  # type: ignore[misc]
    assert (major, minor) == pytest.approx(expected[:2])
    assert bearing == pytest.approx(expected[2])


def test_mobility_request_vector_converts_and_back(codec: J2735Codec) -> None:
    from .conftest import load_vectors

    vectors = {v["type"]: v for v in load_vectors()}
    if "MobilityRequest" not in vectors:
        pytest.skip("shared vectors not present")
    value = codec.decode(bytes.fromhex(vectors["MobilityRequest"]["hex"]))["value"]
    msg = convert.request_from_raw(value, 1.0)
    assert (msg.strategy, msg.plan_type, msg.urgency) == tuple(MOBILITY_REQUEST_FIELDS.values())
    assert msg.m_header.sender_id == "USDOT-45100"
    assert msg.m_header.timestamp_ms == 9223372036854775807
    assert msg.location.known and msg.location.ecef_y_m == pytest.approx(0.01)
    assert msg.trajectory_start.ecef_x_m == pytest.approx(0.05)
    assert msg.has_expiration and msg.expiration_ms == 1523372036854775807
    assert convert.request_to_raw(msg) == value


def test_trajectory_points_are_absolute_ecef_metres() -> None:
    start = carma_msgs.MobilityLocation(ecef_x_m=1000.0, ecef_y_m=2000.0, ecef_z_m=3000.0, known=True, timestamp_ms=5000)
    offsets = [{"offsetX": 100, "offsetY": -50, "offsetZ": 0}, {"offsetX": 501, "offsetY": 0, "offsetZ": 0}]
    points = convert.trajectory_from_raw(start, offsets)
    assert (points[0].ecef_x_m, points[0].ecef_y_m, points[0].known) == (pytest.approx(1001.0), pytest.approx(1999.5), True)
    assert points[0].timestamp_ms == 5100
    assert points[1].known is False
    assert convert.trajectory_to_raw(start, points) == [offsets[0], {"offsetX": 501, "offsetY": 501, "offsetZ": 501}]


def test_trajectory_step_over_5_m_is_rejected() -> None:
    start = carma_msgs.MobilityLocation(ecef_x_m=1000.0, ecef_y_m=2000.0, ecef_z_m=3000.0, known=True)
    far = carma_msgs.MobilityLocation(ecef_x_m=1006.0, ecef_y_m=2000.0, ecef_z_m=3000.0, known=True)
    with pytest.raises(ConversionError, match="more than 5 m"):
        convert.trajectory_to_raw(start, [far])


def test_header_rules_fill_broadcast_and_pad_timestamp() -> None:
    header = carma_msgs.MobilityHeader(sender_id="veh1", plan_id="11111111-2222-3333-AAAA-111111111111", timestamp_ms=42)
    raw = convert.header_to_raw(header)
    assert raw["targetStaticId"] == "UNSET"
    assert raw["timestamp"] == "0000000000000000042"
    assert raw["hostBSMId"] == "00000000"


def test_spat_vector_converts(codec: J2735Codec) -> None:
    from .conftest import load_vectors

    vectors = {v["type"]: v for v in load_vectors()}
    if "SPAT" not in vectors:
        pytest.skip("shared vectors not present")
    spat = spat_map.spat_from_raw(codec.decode(bytes.fromhex(vectors["SPAT"]["hex"]))["value"], 0.0)
    signal = spat.intersections[0].signals[0]
    assert spat.intersections[0].intersection_id == 5813
    assert (signal.signal_group, signal.event_state) == (7, "permissive-clearance")
    assert signal.min_end_known and signal.min_end_s == pytest.approx(4.0)


def test_map_vector_converts_lanes_to_metres(codec: J2735Codec) -> None:
    from .conftest import load_vectors

    vectors = {v["type"]: v for v in load_vectors()}
    if "MAP" not in vectors:
        pytest.skip("shared vectors not present")
    value = codec.decode(bytes.fromhex(vectors["MAP"]["hex"]))["value"]
    msg = spat_map.map_from_raw(value, 0.0)
    inter = msg.intersections[0]
    assert inter.intersection_id == 9709
    assert inter.ref_latitude_deg == pytest.approx(38.9549844)
    assert len(inter.lanes) == 12
    first = value["intersections"][0]["laneSet"][0]["nodeList"]["nodes"][0]["delta"]
    (_, delta), = first.items()
    assert inter.lanes[0].x_m[0] == pytest.approx(delta["x"] * 0.01)


def test_tim_becomes_an_advisory_override(codec: J2735Codec) -> None:
    from .conftest import load_vectors

    vectors = {v["type"]: v for v in load_vectors()}
    if "TIM" not in vectors:
        pytest.skip("shared vectors not present")
    value = codec.decode(bytes.fromhex(vectors["TIM"]["hex"]))["value"]
    overrides = convert.tim_to_overrides(value, 100.0)
    assert len(overrides) == 1
    assert overrides[0].type == carma_msgs.RouteOverride.ADVISORY
    assert overrides[0].message.startswith("advisory: ")
    assert overrides[0].expiry_s > 100.0


def _header() -> Any:
    return carma_msgs.MobilityHeader(sender_id="veh1", recipient_id="veh2", sender_bsm_id="0A0B0C0D",
                                     plan_id="11111111-2222-4333-8AAA-111111111111", timestamp_ms=1_700_000_000_000)


def test_request_without_path_or_expiration_still_carries_every_optional_field(codec: J2735Codec) -> None:
    # CARMA's decoder reads trajectoryStart, trajectory and expiration without checking presence.
    location = carma_msgs.MobilityLocation(ecef_x_m=1000.0, ecef_y_m=2000.0, ecef_z_m=3000.0, known=True,
                                           timestamp_ms=1_700_000_000_000)
    msg = carma_msgs.MobilityRequest(m_header=_header(), strategy="Carma/LaneChange", plan_type=1, urgency=50,
                                     location=location, strategy_params="x:1")
    raw = convert.request_to_raw(msg)
    body = raw["body"]
    assert body["trajectoryStart"] == body["location"] and body["trajectory"] == []
    assert body["expiration"] == "9223372036854775807"
    assert body["planType"] == "changingLanesToTheLeft"
    decoded = codec.decode(codec.encode({"messageId": 240, "value": raw}))["value"]
    back = convert.request_from_raw(decoded, 1.0)
    assert not back.has_trajectory and not back.has_expiration
    assert back.plan_type == carma_msgs.MobilityRequest.PLAN_CHANGE_LANE_LEFT


def test_response_without_reason_or_repeat_still_carries_both(codec: J2735Codec) -> None:
    msg = carma_msgs.MobilityResponse(m_header=_header(), urgency=10, is_accepted=False, plan_type=2,
                                      reason=carma_msgs.MobilityResponse.REASON_NONE,
                                      repeat=carma_msgs.MobilityResponse.REPEAT_NONE)
    raw = convert.response_to_raw(msg)
    assert (raw["body"]["reason"], raw["body"]["repeat"], raw["body"]["planType"]) == (
        "unknown", "unknown", "changingLanesToTheRight")
    codec.encode({"messageId": 241, "value": raw})


@pytest.mark.parametrize(("plan_type", "name"), [(1, "changingLanesToTheLeft"), (2, "changingLanesToTheRight")])
def test_plan_types_use_carma_asn1_names_on_the_wire(codec: J2735Codec, plan_type: int, name: str) -> None:
    msg = carma_msgs.MobilityResponse(m_header=_header(), urgency=0, is_accepted=True, plan_type=plan_type,
                                      reason=1, repeat=0)
    data = codec.encode({"messageId": 241, "value": convert.response_to_raw(msg)})
    assert codec.decode(data)["value"]["body"]["planType"] == name
    legacy = convert.response_to_raw(msg)
    legacy["body"]["planType"] = "changeLaneLeft"
    with pytest.raises(Exception, match="changingLanesToTheLeft"):
        codec.encode({"messageId": 241, "value": legacy})
