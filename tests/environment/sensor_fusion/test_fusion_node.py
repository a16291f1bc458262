"""SensorFusionNode end to end on the simulated context (inproc transport)."""


import numpy as np
import pytest

from carma import msgs
from carma.core import Context, Node
from carma.environment.geometry.geodesy import GeoPoint, LocalFrame
from carma.environment.sensor_fusion import testing as synth
from carma.environment.sensor_fusion.errors import FusionInputError
from carma.environment.sensor_fusion.node import (
    SensorFusionNode,
    bsm_report_from_msg,
    bsm_state_time_s,
)
from carma.msgs import carma_msgs

ORIGIN = GeoPoint(38.9548, -77.1498, 100.0)
FRAME = LocalFrame(ORIGIN)
HOST_SPEED_MPS = 20.0
LEAD = synth.TruthTarget("lead", 40.0, 0.0, 20.0, 0.0, bsm_id="a1b2c3d4")


class Feeder(Node):
    """Plays the drivers: GNSS (mi/h) and radar at 10 Hz, CAN (ft/s) at 20 Hz."""

    def on_configure(self) -> None:
        self.noise_rng = np.random.default_rng(3)
        self.gnss = self.create_publisher(carma_msgs.GnssFix, "/veh1/drivers/gnss/fix")
        self.can = self.create_publisher(carma_msgs.CanVehicleData, "/veh1/drivers/can/vehicle_data")
        self.radar = self.create_publisher(carma_msgs.RadarObjectList, "/veh1/drivers/radar/objects")
        self.bsm = self.create_publisher(carma_msgs.BSM, "/veh1/environment/bsm_inbound")
        self.bad_can_unit = ""
        self.create_timer(0.05, self.tick)

    def tick(self) -> None:
        t = self.now()
        east = HOST_SPEED_MPS * t
        can_unit = self.bad_can_unit or "ft/s"
        self.can.publish(carma_msgs.CanVehicleData(
            header=msgs.header(t), wheel_speed=HOST_SPEED_MPS / 0.3048, wheel_speed_unit=can_unit,
            wheel_speed_variance=0.05, accel=0.0, accel_unit="m/s^2"))
        if round(t * 20) % 2:
            return
        lat, lon, alt = FRAME.to_geodetic(east, 0.0, 0.0)
        self.gnss.publish(carma_msgs.GnssFix(
            header=msgs.header(t), status=carma_msgs.GnssFix.STATUS_FIX,
            latitude_deg=float(lat), longitude_deg=float(lon), altitude_m=float(alt),
            position_covariance=np.array([0.04, 0, 0, 0, 0.04, 0, 0, 0, 0.1]),
            heading_deg=90.0, heading_variance_deg2=0.25, speed=HOST_SPEED_MPS / 0.44704,
            speed_unit="mi/h", speed_variance=0.1))
        host = synth.host_pose(t, speed_mps=HOST_SPEED_MPS)
        scan = synth.radar_scan(t, [LEAD], host, self.noise_rng)
        self.radar.publish(carma_msgs.RadarObjectList(
            header=msgs.header(t), max_range_m=scan.max_range_m, fov_rad=scan.fov_rad,
            objects=[carma_msgs.RadarObject(
                id=d.device_id, range_m=d.range_m, azimuth_rad=d.azimuth_rad,
                range_rate_mps=d.range_rate_mps, range_variance=d.range_variance,
                azimuth_variance=d.azimuth_variance, range_rate_variance=d.range_rate_variance,
                object_class=d.object_class) for d in scan.detections]))
        if t > 0.0:
            self.bsm.publish(bsm_msg(synth.bsm(t - 0.03, LEAD, FRAME, self.noise_rng), t))


def bsm_msg(report, received_s):
    """A decoded BSM as the Message node publishes it, received at ``received_s``."""
    return carma_msgs.BSM(
        header=msgs.header(received_s), temporary_id=report.bsm_id.upper(),
        sec_mark_ms=int(round(report.stamp_s * 1000.0)) % 60000, sec_mark_known=True,
        latitude_deg=report.latitude_deg, longitude_deg=report.longitude_deg,
        position_known=True, elevation_m=report.elevation_m, elevation_known=True,
        semi_major_m=1.0, semi_major_known=True, semi_minor_m=1.0, semi_minor_known=True,
        orientation_deg=0.0, orientation_known=True, speed_mps=report.speed_mps,
        speed_known=True, heading_deg=report.heading_deg, heading_known=True,
        length_m=report.length_m, width_m=report.width_m, size_known=True)


class Recorder(Node):
    def on_configure(self) -> None:
        self.host_states = []
        self.object_lists = []
        self.create_subscription(carma_msgs.HostState, "/veh1/environment/host_state",
                                 self.host_states.append)
        self.create_subscription(carma_msgs.ExternalObjectList,
                                 "/veh1/environment/tracked_objects", self.object_lists.append)


@pytest.fixture
def system():
    ctx = Context.simulated(seed=1)
    recorder = ctx.add_node(Recorder, "recorder", namespace="/test")
    fusion = ctx.add_node(SensorFusionNode, "sensor_fusion", namespace="/veh1/environment",
                          params={"map_origin_latitude_deg": ORIGIN.latitude_deg,
                                  "map_origin_longitude_deg": ORIGIN.longitude_deg,
                                  "map_origin_altitude_m": ORIGIN.altitude_m})
    feeder = ctx.add_node(Feeder, "feeder", namespace="/test")
    yield ctx, fusion, feeder, recorder
    ctx.shutdown()


def test_host_state_is_published_at_10_hz_and_on_each_fix(system):
    ctx, fusion, _, recorder = system
    ctx.spin_for(2.0)
    timer_msgs = [m for m in recorder.host_states]
    assert len(timer_msgs) >= 2 * 20 - 2   # 20 timer ticks + 20 fixes in 2 s
    assert ctx.callback_errors == []


def test_host_state_is_fused_forward_speed_in_m_s(system):
    ctx, _, _, recorder = system
    ctx.spin_for(2.0)
    last = recorder.host_states[-1]
    assert last.speed_valid and last.position_valid
    assert last.speed_mps == pytest.approx(HOST_SPEED_MPS, abs=0.05)
    assert last.x_m == pytest.approx(HOST_SPEED_MPS * msgs.to_seconds(last.header.stamp), abs=0.5)
    assert last.header.frame_id == "map"


def test_tracked_objects_hold_one_fused_vehicle_with_a_stable_id(system):
    ctx, _, _, recorder = system
    ctx.spin_for(3.0)
    lists = [m for m in recorder.object_lists if msgs.to_seconds(m.header.stamp) >= 1.0]
    assert lists
    ids = {o.id for m in lists for o in m.objects}
    assert len(ids) == 1
    last = recorder.object_lists[-1]
    [obj] = last.objects
    t = msgs.to_seconds(last.header.stamp)
    assert obj.bsm_id == LEAD.bsm_id.lower()
    assert obj.sources == carma_msgs.ExternalObject.SOURCE_RADAR | carma_msgs.ExternalObject.SOURCE_V2X
    assert obj.x_m == pytest.approx(LEAD.position(t)[0], abs=1.0)
    assert obj.speed_mps == pytest.approx(20.0, abs=0.5)
    assert len(obj.covariance) == 16


def test_a_malformed_message_is_dropped_and_the_node_keeps_running(system):
    ctx, fusion, feeder, recorder = system
    ctx.spin_for(0.5)
    feeder.bad_can_unit = "parsecs/s"
    ctx.spin_for(0.5)
    assert fusion.dropped.get("can", 0) >= 9
    assert fusion.state == "active"
    assert ctx.callback_errors == []
    assert recorder.host_states[-1].speed_valid   # GNSS speed still arrives


def test_radar_before_any_host_position_is_dropped():
    ctx = Context.simulated(seed=1)
    fusion = ctx.add_node(SensorFusionNode, "sensor_fusion", namespace="/veh1/environment")
    fusion.on_radar(carma_msgs.RadarObjectList(header=msgs.header(0.0), max_range_m=100.0,
                                               fov_rad=0.5))
    assert fusion.dropped == {"radar": 1}
    ctx.shutdown()


def test_bad_parameter_is_rejected_naming_the_key():
    from carma.core.errors import ConfigError
    ctx = Context.simulated(seed=1)
    with pytest.raises(ConfigError, match="confirm_hits"):
        ctx.add_node(SensorFusionNode, "sensor_fusion", namespace="/veh1/environment",
                     params={"tracker": {"confirm_hits": 0}})
    ctx.shutdown()


@pytest.mark.parametrize(("received_s", "sec_mark_ms", "expected_s"), [
    (12.345, 12300, 12.300),        # 45 ms latency
    (60.020, 59990, 59.990),        # across the minute boundary
    (125.0, 10000, 125.0),          # 55 s "latency": clocks disagree, use reception
])
def test_bsm_state_time_comes_from_sec_mark(received_s, sec_mark_ms, expected_s):
    assert bsm_state_time_s(received_s, sec_mark_ms) == pytest.approx(expected_s)


def test_bsm_unknown_fields_become_none():
    msg = carma_msgs.BSM(header=msgs.header(5.0), temporary_id="0A0B0C0D", latitude_deg=38.9,
                         longitude_deg=-77.1, position_known=True, speed_mps=0.0,
                         speed_known=False, heading_known=True, heading_deg=45.0)
    report = bsm_report_from_msg(msg)
    assert report.stamp_s == 5.0
    assert report.speed_mps is None
    assert report.heading_deg == 45.0
    assert report.length_m is None and report.position_semi_major_m is None


def test_bsm_without_position_is_dropped():
    ctx = Context.simulated(seed=1)
    fusion = ctx.add_node(SensorFusionNode, "sensor_fusion", namespace="/veh1/environment",
                          params={"map_origin_latitude_deg": ORIGIN.latitude_deg,
                                  "map_origin_longitude_deg": ORIGIN.longitude_deg})
    with pytest.raises(FusionInputError, match=r"BSM\[0A0B0C0D\]: position unknown"):
        bsm_report_from_msg(carma_msgs.BSM(temporary_id="0A0B0C0D"))
    fusion.on_bsm(carma_msgs.BSM(temporary_id="0A0B0C0D"))
    assert fusion.dropped == {"bsm": 1}
    ctx.shutdown()


def test_bsms_from_beyond_the_track_range_are_dropped_before_any_filter_work(system):
    """A sender 400 m ahead (range 300 m) is never tracked, one 250 m ahead is."""
    ctx, fusion, _, _ = system
    ctx.spin_for(1.0)                   # host position known: the range reference is set
    rng = np.random.default_rng(4)
    far = synth.TruthTarget("far", 20.0 + 400.0, 3.7, 20.0, 0.0, bsm_id="0000f4f4")
    near = synth.TruthTarget("near", 20.0 + 250.0, 3.7, 20.0, 0.0, bsm_id="0000e1e1")
    reports_before = fusion.tracker.stats.v2x_reports
    for k in range(10):
        t = fusion.now()
        fusion.on_bsm_report(synth.bsm(t, far, FRAME, rng, position_std_m=0.1))
        fusion.on_bsm_report(synth.bsm(t, near, FRAME, rng, position_std_m=0.1))
        ctx.spin_for(0.1)
    assert fusion.tracker.track_for_bsm("0000f4f4") is None
    assert fusion.tracker.track_for_bsm("0000e1e1") is not None
    assert fusion.out_of_range_bsms == 10
    # the far sender's BSMs never reached the tracker (the lead's and the near one's did)
    assert fusion.tracker.stats.v2x_reports - reports_before >= 10
    assert fusion.dropped.get("bsm", 0) == 0


def test_an_unlimited_track_range_tracks_every_sender():
    ctx = Context.simulated(seed=1)
    fusion = ctx.add_node(SensorFusionNode, "sensor_fusion", namespace="/veh1/environment",
                          params={"map_origin_latitude_deg": ORIGIN.latitude_deg,
                                  "map_origin_longitude_deg": ORIGIN.longitude_deg,
                                  "v2x_track_range_m": float("inf")})
    ctx.add_node(Feeder, "feeder", namespace="/test")
    ctx.spin_for(1.0)
    far = synth.TruthTarget("far", 5000.0, 0.0, 20.0, 0.0, bsm_id="0000f4f4")
    fusion.on_bsm_report(synth.bsm(fusion.now(), far, FRAME, np.random.default_rng(1)))
    assert fusion.tracker.track_for_bsm("0000f4f4") is not None
    assert fusion.out_of_range_bsms == 0
    ctx.shutdown()


@pytest.mark.parametrize("value", [0.0, -300.0, float("nan"), "far"])
def test_a_bad_track_range_is_rejected_in_one_line_naming_the_key(value):
    from carma.core.errors import ConfigError
    ctx = Context.simulated(seed=1)
    with pytest.raises(ConfigError, match="v2x_track_range_m") as info:
        ctx.add_node(SensorFusionNode, "sensor_fusion", namespace="/veh1/environment",
                     params={"v2x_track_range_m": value})
    assert "\n" not in str(info.value)
    ctx.shutdown()


def test_metres_per_degree_match_the_map_frame_within_millimetres_at_the_track_range():
    from carma.environment.sensor_fusion.measurement import metres_per_degree
    k_north, k_east = metres_per_degree(ORIGIN.latitude_deg)
    for east, north in ((300.0, 0.0), (0.0, 300.0), (-212.0, 212.0), (150.0, -260.0)):
        lat, lon, _ = FRAME.to_geodetic(east, north, 0.0)
        d_north = (float(lat) - ORIGIN.latitude_deg) * k_north
        d_east = (float(lon) - ORIGIN.longitude_deg) * k_east
        assert abs(np.hypot(d_east, d_north) - np.hypot(east, north)) < 0.01


# ------------------------------------------------------------- BSM contents shared between receivers
def _fusion_nodes(ctx, names):
    params = {"map_origin_latitude_deg": ORIGIN.latitude_deg, "map_origin_longitude_deg": ORIGIN.longitude_deg,
              "map_origin_altitude_m": ORIGIN.altitude_m}
    return [ctx.add_node(SensorFusionNode, "sensor_fusion", namespace=f"/{n}/environment", params=params)
            for n in names]


def _bsm_stream():
    """Forty BSMs of one sender, then one whose id is not hex."""
    rng = np.random.default_rng(8)
    out = [(t, synth.bsm(t - 0.03, LEAD, FRAME, rng)) for t in np.arange(1, 41) * 0.1]
    bad = synth.bsm(4.07, LEAD, FRAME, rng)
    bad.bsm_id = "zz00zz00"
    return out + [(4.1, bad)]


def _received(report, received_s, k):
    """Receiver's copy; every other one without secMark (its state time is then the
    reception time, which differs per receiver)."""
    msg = bsm_msg(report, received_s)
    msg.sec_mark_known = bool(k % 2)
    return msg


def _track_bits(node):
    return [(o.id, o.bsm_id, o.x_m, o.y_m, o.vx_mps, o.vy_mps, o.covariance.tobytes(), o.heading_deg)
            for o in node.tracker.objects(4.2, include_tentative=True)]


def test_a_bsm_content_placed_by_one_receiver_gives_another_the_same_track(monkeypatch):
    from carma.environment.sensor_fusion import node as fusion_node
    fusion_node.PLACED_BSMS.clear()
    ctx = Context.simulated(seed=1)
    first, second = _fusion_nodes(ctx, ["veh1", "veh2"])
    hits = fusion_node.PLACED_BSMS.hits
    for k, (received_s, report) in enumerate(_bsm_stream()):
        # each receiver its own message (its own reception time), the same content
        first.on_bsm(_received(report, received_s, k))
        second.on_bsm(_received(report, received_s + 0.002, k))
    assert fusion_node.PLACED_BSMS.hits - hits == 40          # the second took every valid one
    assert first.dropped == second.dropped == {"bsm": 1}      # the bad one: dropped by each
    ctx.shutdown()

    # the same stream without sharing: bit for bit the same tracks
    monkeypatch.setattr(fusion_node, "PLACED_BSMS", fusion_node._PlacedBsms(limit=0))
    ctx = Context.simulated(seed=1)
    [alone] = _fusion_nodes(ctx, ["veh3"])
    for k, (received_s, report) in enumerate(_bsm_stream()):
        alone.on_bsm(_received(report, received_s + 0.002, k))
    assert _track_bits(alone) == _track_bits(second)
    assert alone.dropped == {"bsm": 1}
    ctx.shutdown()


def test_the_shared_placements_are_bounded_oldest_out_first():
    from carma.environment.sensor_fusion.node import _PlacedBsms
    placed = _PlacedBsms(limit=2)
    for k in range(3):
        placed.put((k,), ("entry", k))
    assert placed.get((0,)) is None and placed.get((1,)) == ("entry", 1) and placed.get((2,)) == ("entry", 2)
    assert (placed.hits, placed.misses) == (2, 1)
    off = _PlacedBsms(limit=0)
    off.put((0,), ("entry", 0))
    assert off.get((0,)) is None
