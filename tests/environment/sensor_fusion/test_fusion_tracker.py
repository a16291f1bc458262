"""MultiObjectTracker: gating, track management, crossings, dropouts, order invariance."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from carma.environment.geometry.geodesy import GeoPoint, LocalFrame
from carma.environment.sensor_fusion import testing as synth
from carma.environment.sensor_fusion.errors import FusionConfigError, FusionInputError
from carma.environment.sensor_fusion.inputs import RadarDetection, RadarMount, RadarScan
from carma.environment.sensor_fusion.measurement import (
    V2xNoise,
    center_offset_m,
    footprint_offset,
    nearest_point,
    v2x_observation,
)
from carma.environment.sensor_fusion.tracker import (
    SOURCE_RADAR,
    SOURCE_V2X,
    MultiObjectTracker,
    TrackerConfig,
)

FRAME = LocalFrame(GeoPoint(38.9548, -77.1498, 100.0))
DT = 0.1


def run(tracker, targets, t_start, t_end, rng, *, radar=True, v2x=True, radar_targets=None,
        host_speed_mps=20.0):
    """Feed radar scans at 10 Hz and BSMs at 10 Hz (offset 50 ms) for [t_start, t_end)."""
    steps = int(round((t_end - t_start) / DT))
    for k in range(steps):
        t = t_start + k * DT
        host = synth.host_pose(t, speed_mps=host_speed_mps)
        if radar:
            seen = targets if radar_targets is None else radar_targets
            tracker.update_radar(synth.radar_scan(t, seen, host, rng), host)
        if v2x:
            for target in targets:
                if target.bsm_id is not None:
                    report = synth.bsm(t + 0.05, target, FRAME, rng)
                    tracker.update_v2x(v2x_observation(report, FRAME, V2xNoise()))


def nearest_track(objects, target, t):
    pos = target.position(t)
    return min(objects, key=lambda o: math.hypot(o.x_m - pos[0], o.y_m - pos[1]))


def one_scan(t, *detections, max_range_m=150.0, fov_rad=math.radians(40.0)):
    return RadarScan(stamp_s=t, detections=tuple(detections), max_range_m=max_range_m,
                     fov_rad=fov_rad)


def det(range_m, azimuth_rad=0.0, range_rate_mps=0.0, **kw):
    base = dict(range_variance=0.25 ** 2, azimuth_variance=math.radians(0.5) ** 2,
                range_rate_variance=0.15 ** 2)
    base.update(kw)
    return RadarDetection(range_m=range_m, azimuth_rad=azimuth_rad,
                          range_rate_mps=range_rate_mps, **base)


STATIC_HOST = synth.host_pose(0.0, speed_mps=0.0)


def static_host(t):
    return synth.host_pose(t, speed_mps=0.0)


# ---------------------------------------------------------------- gating

def test_detection_inside_the_gate_updates_the_track():
    tracker = MultiObjectTracker()
    tracker.update_radar(one_scan(0.0, det(30.0)), static_host(0.0))
    tracker.update_radar(one_scan(0.1, det(30.2)), static_host(0.1))
    assert tracker.track_ids == [1]
    assert tracker.stats.radar_associations == 1


def test_detection_outside_the_gate_starts_a_new_track():
    tracker = MultiObjectTracker()
    tracker.update_radar(one_scan(0.0, det(30.0)), static_host(0.0))
    tracker.update_radar(one_scan(0.1, det(45.0)), static_host(0.1))
    assert tracker.track_ids == [1, 2]
    assert tracker.stats.radar_associations == 0


def test_gate_threshold_follows_the_chi_square_quantile():
    tracker = MultiObjectTracker(TrackerConfig(gate_probability=0.99))
    assert tracker.gate_threshold(2) == pytest.approx(9.2103, abs=1e-3)
    assert tracker.gate_threshold(3) == pytest.approx(11.3449, abs=1e-3)


def test_assignment_is_global_not_greedy():
    # Two tracks 2.0 m apart in range; detections at 30.9 and 32.9.  Greedy nearest-first
    # would give the 30.9 detection to the 32 m track; the optimum pairs 31->30.9, 33->32.9.
    config = TrackerConfig(confirm_hits=1, confirm_window=1)
    tracker = MultiObjectTracker(config)
    tracker.update_radar(one_scan(0.0, det(31.0), det(33.0)), static_host(0.0))
    tracker.update_radar(one_scan(0.1, det(30.9), det(32.9)), static_host(0.1))
    objects = tracker.objects(0.1)
    assert [o.id for o in objects] == [1, 2]
    assert objects[0].x_m < objects[1].x_m


# ---------------------------------------------------------------- track management

def test_track_is_confirmed_after_m_hits():
    tracker = MultiObjectTracker(TrackerConfig(confirm_hits=3, confirm_window=5))
    for k in range(2):
        tracker.update_radar(one_scan(0.1 * k, det(30.0)), static_host(0.1 * k))
    assert tracker.objects(0.1) == []
    assert len(tracker.objects(0.1, include_tentative=True)) == 1
    tracker.update_radar(one_scan(0.2, det(30.0)), static_host(0.2))
    assert [o.id for o in tracker.objects(0.2)] == [1]


def test_tentative_track_missed_in_view_is_deleted_after_n_chances():
    tracker = MultiObjectTracker(TrackerConfig(confirm_hits=3, confirm_window=3))
    tracker.update_radar(one_scan(0.0, det(30.0)), static_host(0.0))
    tracker.update_radar(one_scan(0.1), static_host(0.1))
    assert tracker.track_ids == [1]
    tracker.update_radar(one_scan(0.2), static_host(0.2))
    assert tracker.track_ids == []


def test_tentative_track_outside_the_field_of_view_is_not_charged_a_miss():
    tracker = MultiObjectTracker(TrackerConfig(confirm_hits=3, confirm_window=3,
                                               tentative_timeout_s=1.0))
    tracker.update_radar(one_scan(0.0, det(30.0)), static_host(0.0))
    for k in (1, 2, 3):  # the radar now reports a 20 m range: the track is out of view
        tracker.update_radar(one_scan(0.1 * k, max_range_m=20.0), static_host(0.1 * k))
    assert tracker.track_ids == [1]


def test_silent_tentative_track_is_deleted_after_its_timeout():
    tracker = MultiObjectTracker(TrackerConfig(tentative_timeout_s=0.5))
    tracker.update_radar(one_scan(0.0, det(30.0)), static_host(0.0))
    assert tracker.objects(0.5, include_tentative=True) != []
    assert tracker.objects(0.51, include_tentative=True) == []


def test_confirmed_track_is_deleted_after_delete_after_s_without_updates():
    tracker = MultiObjectTracker(TrackerConfig(confirm_hits=2, delete_after_s=1.5))
    for k in range(3):
        tracker.update_radar(one_scan(0.1 * k, det(30.0)), static_host(0.1 * k))
    assert [o.id for o in tracker.objects(1.7)] == [1]
    assert tracker.objects(1.71) == []
    assert tracker.stats.deletions == 1


def test_confirmed_track_survives_misses_in_view_until_its_timeout():
    tracker = MultiObjectTracker(TrackerConfig(confirm_hits=2, delete_after_s=1.5))
    for k in range(3):
        tracker.update_radar(one_scan(0.1 * k, det(30.0)), static_host(0.1 * k))
    for k in range(3, 12):
        tracker.update_radar(one_scan(0.1 * k), static_host(0.1 * k))
    tracker.update_radar(one_scan(1.2, det(30.0)), static_host(1.2))
    assert [o.id for o in tracker.objects(1.2)] == [1]


def test_static_ids_are_never_reused():
    tracker = MultiObjectTracker(TrackerConfig(confirm_hits=1, confirm_window=1,
                                               delete_after_s=0.2))
    tracker.update_radar(one_scan(0.0, det(30.0)), static_host(0.0))
    tracker.update_radar(one_scan(1.0, det(30.0)), static_host(1.0))
    assert tracker.track_ids == [2]


# ---------------------------------------------------------------- crossings

def test_ids_hold_through_a_crossing_of_two_radar_only_objects():
    # Two vehicles 40 m ahead cross the road in opposite directions and meet at t = 3 s.
    rng = np.random.default_rng(7)
    a = synth.TruthTarget("A", 40.0, -15.0, 0.0, 5.0)
    b = synth.TruthTarget("B", 40.0, 15.0, 0.0, -5.0)
    tracker = MultiObjectTracker()
    run(tracker, [a, b], 0.0, 2.0, rng, host_speed_mps=0.0)
    before = tracker.objects(1.9)
    id_a, id_b = nearest_track(before, a, 1.9).id, nearest_track(before, b, 1.9).id
    assert id_a != id_b
    run(tracker, [a, b], 2.0, 6.0, rng, host_speed_mps=0.0)
    after = tracker.objects(5.9)
    assert [o.id for o in after] == sorted([id_a, id_b])
    assert nearest_track(after, a, 5.9).id == id_a
    assert nearest_track(after, b, 5.9).id == id_b


def test_ids_hold_when_a_connected_vehicle_overtakes_a_radar_only_one():
    rng = np.random.default_rng(3)
    connected = synth.TruthTarget("CV", 40.0, 0.0, 24.0, 0.0, bsm_id="0a1b2c3d")
    plain = synth.TruthTarget("NCV", 60.0, 3.5, 18.0, 0.0)
    tracker = MultiObjectTracker()
    run(tracker, [connected, plain], 0.0, 1.0, rng)
    before = tracker.objects(0.95)
    id_cv, id_ncv = nearest_track(before, connected, 0.95).id, nearest_track(before, plain, 0.95).id
    run(tracker, [connected, plain], 1.0, 7.0, rng)   # the CV passes the NCV at t ~ 3.3 s
    after = tracker.objects(6.95)
    assert len(after) == 2
    assert nearest_track(after, connected, 6.95).id == id_cv
    assert nearest_track(after, plain, 6.95).id == id_ncv


def test_connected_and_radar_only_vehicles_both_appear_with_their_sources():
    rng = np.random.default_rng(5)
    connected = synth.TruthTarget("CV", 40.0, 0.0, 20.0, 0.0, bsm_id="c0ffee01")
    plain = synth.TruthTarget("NCV", 60.0, 3.5, 20.0, 0.0)
    remote = synth.TruthTarget("FAR", 300.0, 0.0, 20.0, 0.0, bsm_id="0000beef")  # beyond radar
    tracker = MultiObjectTracker()
    run(tracker, [connected, plain, remote], 0.0, 1.0, rng)
    objects = {o.bsm_id: o for o in tracker.objects(0.95)}
    assert set(objects) == {"c0ffee01", "", "0000beef"}
    assert objects["c0ffee01"].sources == SOURCE_RADAR | SOURCE_V2X
    assert objects[""].sources == SOURCE_RADAR
    assert objects["0000beef"].sources == SOURCE_V2X


# ---------------------------------------------------------------- radar dropout

@pytest.mark.parametrize("dropout", ["no_frames", "empty_frames"])
def test_id_holds_through_a_one_second_radar_dropout_while_bsms_continue(dropout):
    rng = np.random.default_rng(11)
    lead = synth.TruthTarget("lead", 40.0, 0.0, 20.0, 0.0, bsm_id="12345678")
    tracker = MultiObjectTracker()
    run(tracker, [lead], 0.0, 2.0, rng)
    [obj] = tracker.objects(1.95)
    assert obj.sources == SOURCE_RADAR | SOURCE_V2X
    if dropout == "no_frames":
        run(tracker, [lead], 2.0, 3.0, rng, radar=False)
    else:
        run(tracker, [lead], 2.0, 3.0, rng, radar_targets=[])
    [during] = tracker.objects(2.95)
    assert during.id == obj.id
    assert during.sources == SOURCE_V2X
    run(tracker, [lead], 3.0, 4.0, rng)
    [after] = tracker.objects(3.95)
    assert after.id == obj.id
    assert after.sources == SOURCE_RADAR | SOURCE_V2X
    assert tracker.stats.births == 1


def test_radar_only_track_is_lost_in_a_long_dropout():
    rng = np.random.default_rng(13)
    lead = synth.TruthTarget("lead", 40.0, 0.0, 20.0, 0.0)
    tracker = MultiObjectTracker(TrackerConfig(delete_after_s=1.5))
    run(tracker, [lead], 0.0, 1.0, rng)
    [obj] = tracker.objects(0.9)
    run(tracker, [lead], 1.0, 3.0, rng, radar_targets=[])
    assert tracker.objects(2.9) == []
    run(tracker, [lead], 3.0, 3.5, rng)
    assert all(o.id != obj.id for o in tracker.objects(3.4, include_tentative=True))


# ---------------------------------------------------------------- V2X binding

def test_a_new_bsm_binds_to_the_existing_radar_track():
    rng = np.random.default_rng(17)
    lead = synth.TruthTarget("lead", 40.0, 0.0, 20.0, 0.0, bsm_id="aabbccdd")
    tracker = MultiObjectTracker()
    run(tracker, [lead], 0.0, 1.0, rng, v2x=False)
    [radar_only] = tracker.objects(0.95)
    assert radar_only.bsm_id == ""
    run(tracker, [lead], 1.0, 1.5, rng)
    [fused] = tracker.objects(1.45)
    assert fused.id == radar_only.id
    assert fused.bsm_id == "aabbccdd"
    assert tracker.track_for_bsm("AABBCCDD") == radar_only.id


def test_a_changed_temporary_id_rebinds_after_the_binding_times_out():
    rng = np.random.default_rng(19)
    first = synth.TruthTarget("lead", 40.0, 0.0, 20.0, 0.0, bsm_id="11111111")
    tracker = MultiObjectTracker(TrackerConfig(v2x_binding_timeout_s=1.0))
    run(tracker, [first], 0.0, 2.0, rng)
    [obj] = tracker.objects(1.95)
    renamed = synth.TruthTarget("lead", 40.0, 0.0, 20.0, 0.0, bsm_id="22222222")
    run(tracker, [renamed], 2.0, 4.0, rng)   # radar keeps the track alive meanwhile
    [after] = tracker.objects(3.95)
    assert after.id == obj.id
    assert after.bsm_id == "22222222"
    assert tracker.track_for_bsm("11111111") is None
    assert tracker.stats.merges == 1


def test_a_bsm_far_from_every_track_starts_its_own_track():
    rng = np.random.default_rng(23)
    lead = synth.TruthTarget("lead", 40.0, 0.0, 20.0, 0.0)
    other = synth.TruthTarget("other", 40.0, 40.0, 20.0, 0.0, bsm_id="0badf00d")
    tracker = MultiObjectTracker()
    run(tracker, [lead], 0.0, 1.0, rng)
    report = synth.bsm(1.0, other, FRAME, rng)
    tracker.update_v2x(v2x_observation(report, FRAME, V2xNoise()))
    assert tracker.track_for_bsm("0badf00d") not in (None, 1)


def test_tracked_position_matches_truth_within_three_sigma():
    rng = np.random.default_rng(29)
    lead = synth.TruthTarget("lead", 40.0, 0.0, 20.0, 0.0, bsm_id="01020304")
    tracker = MultiObjectTracker()
    run(tracker, [lead], 0.0, 3.0, rng)
    [obj] = tracker.objects(2.95)
    err = np.array([obj.x_m, obj.y_m]) - lead.position(2.95)
    nees = float(err @ np.linalg.solve(obj.covariance[:2, :2], err))
    assert nees < 11.8   # chi-square(2) at 99.7 %
    assert obj.speed_mps == pytest.approx(20.0, abs=0.5)
    assert obj.heading_deg == pytest.approx(90.0, abs=3.0)
    assert 0.0 < obj.confidence <= 1.0


# ---------------------------------------------------------------- order invariance

def _scans_for_permutation_test():
    rng = np.random.default_rng(31)
    targets = [synth.TruthTarget("a", 30.0, 0.0, 0.0, 0.0),
               synth.TruthTarget("b", 50.0, 3.5, 2.0, 0.0),
               synth.TruthTarget("c", 70.0, -3.5, -1.0, 0.0),
               synth.TruthTarget("d", 90.0, 0.0, 1.0, 0.0)]
    return [synth.radar_scan(0.1 * k, targets, static_host(0.1 * k), rng) for k in range(8)]


SCANS = _scans_for_permutation_test()


def _track_summary(scans, order):
    tracker = MultiObjectTracker()
    for scan in scans:
        dets = [scan.detections[i] for i in order if i < len(scan.detections)]
        tracker.update_radar(RadarScan(scan.stamp_s, tuple(dets), scan.max_range_m, scan.fov_rad),
                             static_host(scan.stamp_s))
    return [(o.id, round(o.x_m, 9), round(o.y_m, 9)) for o in tracker.objects(0.7)]


REFERENCE = _track_summary(SCANS, [0, 1, 2, 3])


@pytest.mark.parametrize("order", [p for p in itertools.permutations(range(4))][1::5])
def test_ids_do_not_depend_on_detection_order(order):
    assert len(REFERENCE) == 4
    assert _track_summary(SCANS, list(order)) == REFERENCE


@settings(max_examples=20, deadline=None)
@given(st.permutations(range(4)))
def test_ids_do_not_depend_on_detection_order_property(order):
    assert _track_summary(SCANS, list(order)) == REFERENCE


# ---------------------------------------------------------------- geometry and input checks

@pytest.mark.parametrize(("los_yaw", "object_yaw", "expected"), [
    (0.0, 0.0, 2.25),                  # lead car seen from behind: half its length
    (0.0, math.pi / 2, 0.9),           # crossing car seen side-on: half its width
    (0.0, math.pi, 2.25),              # oncoming car: half its length
    (math.pi / 4, 0.0, 0.9 * math.sqrt(2.0)),
])
def test_centre_offset_is_the_distance_to_the_footprint_along_the_line_of_sight(
        los_yaw, object_yaw, expected):
    los = np.array([math.cos(los_yaw), math.sin(los_yaw)])
    assert center_offset_m(los, object_yaw, 4.5, 1.8) == pytest.approx(expected)


@pytest.mark.parametrize(("centre", "yaw", "expected_point"), [
    ((40.0, 0.0), 0.0, (37.75, 0.0)),            # lead car: middle of its rear face
    ((20.0, 3.5), 0.0, (17.75, 2.6)),            # car in the next lane: its rear right corner
    ((40.0, 0.0), math.pi / 2, (39.1, 0.0)),     # crossing car: middle of its side
])
def test_nearest_point_of_a_footprint(centre, yaw, expected_point):
    point = nearest_point(np.zeros(2), np.array(centre), yaw, 4.5, 1.8)
    np.testing.assert_allclose(point, expected_point, atol=1e-12)


@pytest.mark.parametrize(("object_yaw", "expected_offset", "expected_face_half"), [
    (0.0, 2.25, 0.9),          # rear face: half the length deep, half the width wide
    (math.pi / 2, 0.9, 2.25),  # side: half the width deep, half the length wide
])
def test_footprint_offset_names_the_visible_face(object_yaw, expected_offset, expected_face_half):
    fp = footprint_offset(np.array([1.0, 0.0]), object_yaw, 4.5, 1.8)
    assert (fp.offset_m, fp.face_half_m) == pytest.approx((expected_offset, expected_face_half))


def test_radar_range_to_the_rear_face_tracks_the_centre():
    rng = np.random.default_rng(37)
    lead = synth.TruthTarget("lead", 40.0, 0.0, 20.0, 0.0)
    tracker = MultiObjectTracker()
    run(tracker, [lead], 0.0, 2.0, rng)
    [obj] = tracker.objects(1.9)
    assert obj.x_m == pytest.approx(lead.position(1.9)[0], abs=0.5)


def test_bad_detection_is_rejected_naming_the_field():
    tracker = MultiObjectTracker()
    with pytest.raises(FusionInputError, match=r"RadarObjectList.objects\[0\].range_variance"):
        tracker.update_radar(one_scan(0.0, det(30.0, range_variance=-1.0)), STATIC_HOST)


def test_bad_scan_field_of_view_is_rejected():
    tracker = MultiObjectTracker()
    with pytest.raises(FusionInputError, match="RadarObjectList.fov_rad"):
        tracker.update_radar(one_scan(0.0, fov_rad=0.0), STATIC_HOST)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"confirm_hits": 4, "confirm_window": 3}, "confirm_hits"),
    ({"gate_probability": 1.0}, "gate_probability"),
    ({"delete_after_s": 0.0}, "delete_after_s"),
    ({"radar_range_reference": "rear"}, "radar_range_reference"),
    ({"coast_miss_probability": 0.0}, "coast_miss_probability"),
    ({"max_coast_s": 1.0, "delete_after_s": 1.5}, "max_coast_s"),
])
def test_bad_config_is_rejected_naming_the_key(kwargs, message):
    with pytest.raises(FusionConfigError, match=message):
        TrackerConfig(**kwargs)


# ---------------------------------------------------------------- coasting through misses
def drive_low_pd(seed: int, duration_s: float, detection_probability: float = 0.3, vanish_at_s: float = math.inf):
    """A radar-only leader 40 m ahead at the host's speed; returns (times with a confirmed
    track on it, ids seen on it, tracker)."""
    rng = np.random.default_rng(seed)
    lead = synth.TruthTarget("lead", 40.0, 0.0, 25.0, 0.0)
    tracker = MultiObjectTracker()
    present, ids = [], set()
    for k in range(int(round(duration_s / DT))):
        t = k * DT
        host = synth.host_pose(t, speed_mps=25.0)
        seen = [lead] if t < vanish_at_s else []
        tracker.update_radar(synth.radar_scan(t, seen, host, rng, detection_probability=detection_probability),
                             host)
        near = [o for o in tracker.objects(t) if abs(o.x_m - lead.position(t)[0]) < 5.0 and abs(o.y_m) < 2.0]
        if near:
            present.append(t)
        ids.update(o.id for o in near)
    return present, ids, tracker


@pytest.mark.parametrize("seed", [101, 103, 105])
def test_a_leader_seen_with_detection_probability_0_3_does_not_flicker(seed):
    present, ids, _ = drive_low_pd(seed, 60.0)
    first = present[0]
    assert first < 5.0
    gaps = np.diff(present)
    assert float(np.max(gaps)) < 0.15 and present[-1] >= 59.8      # one unbroken confirmed track
    assert len(ids) == 1


def test_with_the_old_fixed_coast_the_same_leader_flickers():
    rng_seed = 105
    present, ids, _ = drive_low_pd(rng_seed, 60.0)
    assert len(ids) == 1
    tracker_old = MultiObjectTracker(TrackerConfig(max_coast_s=1.5))   # coast limited to delete_after_s
    rng = np.random.default_rng(rng_seed)
    lead = synth.TruthTarget("lead", 40.0, 0.0, 25.0, 0.0)
    old_ids = set()
    for k in range(600):
        t = k * DT
        host = synth.host_pose(t, speed_mps=25.0)
        tracker_old.update_radar(synth.radar_scan(t, [lead], host, rng, detection_probability=0.3), host)
        old_ids.update(o.id for o in tracker_old.objects(t))
    assert len(old_ids) > 1


def test_a_low_detection_track_that_vanishes_is_deleted_by_max_coast():
    present, _, tracker = drive_low_pd(101, 20.0, vanish_at_s=10.0)
    assert 10.0 + tracker.config.delete_after_s < present[-1] + DT <= 10.0 + tracker.config.max_coast_s + DT
    assert tracker.objects(19.9) == []


def test_car_in_the_next_lane_is_placed_at_its_centre_not_on_the_line_of_sight():
    # The radar sees the near rear corner; the centre is half a length ahead and half a
    # width further out, not half a width closer to the host's lane.
    rng = np.random.default_rng(11)
    target = synth.TruthTarget("next_lane", 18.0, 3.7, 20.0, 0.0)
    tracker = MultiObjectTracker()
    run(tracker, [target], 0.0, 2.0, rng, v2x=False)
    track = nearest_track(tracker.objects(1.9), target, 1.9)
    truth = target.position(1.9)
    assert abs(track.y_m - truth[1]) < 0.2
    assert abs(track.x_m - truth[0]) < 0.3


def test_track_follows_a_car_moving_across_into_the_host_lane():
    rng = np.random.default_rng(12)
    target = synth.TruthTarget("cutter", 14.0, 3.7, 20.0, -1.5)   # 1.5 m/s toward the host lane
    tracker = MultiObjectTracker()
    run(tracker, [target], 0.0, 1.5, rng, v2x=False)
    track = nearest_track(tracker.objects(1.4), target, 1.4)
    assert abs(track.y_m - target.position(1.4)[1]) < 0.25
    assert track.vy_mps == pytest.approx(-1.5, abs=0.4)


def test_a_scan_covers_the_wide_near_range_beam_too():
    scan = RadarScan(0.0, (), max_range_m=150.0, fov_rad=math.radians(20.0),
                     near_range_m=60.0, near_fov_rad=math.radians(90.0))
    scan.validate()
    assert scan.covers(10.0, math.radians(30.0))          # near beam
    assert not scan.covers(80.0, math.radians(30.0))      # beyond it, outside the far beam
    assert scan.covers(140.0, math.radians(9.0))
    assert not one_scan(0.0).covers(10.0, math.radians(30.0))   # no near mode reported
    with pytest.raises(FusionInputError, match="near_range_m"):
        RadarScan(0.0, (), 150.0, 0.3, near_range_m=-1.0).validate()


def test_the_cheap_gate_bound_never_skips_a_pair_the_gate_would_pass():
    """``_surely_outside_gate`` is a lower bound on the NIS: whenever it skips a pair, the
    full measurement model puts that pair outside the gate, so skipping changes nothing."""
    from carma.environment.sensor_fusion import cv_filter, kalman
    from carma.environment.sensor_fusion.inputs import HostPose, RadarMount
    from carma.environment.sensor_fusion.measurement import radar_geometry
    from carma.environment.sensor_fusion.gating import surely_outside_gate as _surely_outside_gate
    from carma.environment.sensor_fusion.tracks import Track

    rng = np.random.default_rng(21)
    tracker = MultiObjectTracker()
    gate = tracker.gate_threshold(3)
    skipped = 0
    for _ in range(3000):
        host = HostPose(0.0, 0.0, 0.0, float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(0, 30)),
                        position_covariance=np.diag(rng.uniform(0.0, 0.5, size=2)),
                        yaw_variance_rad2=float(rng.uniform(0, 1e-3)))
        known = rng.uniform() < 0.5
        d = det(float(rng.uniform(2.0, 120.0)), float(rng.uniform(-0.6, 0.6)),
                float(rng.normal() * 5.0), length_m=4.5 if known else 0.0,
                width_m=1.8 if known else 0.0)
        geom = radar_geometry(d, host, RadarMount())
        a = rng.normal(size=(4, 4))
        p = a @ a.T * float(rng.uniform(0.01, 4.0)) + 0.01 * np.eye(4)
        x = np.concatenate([np.array(geom.reflection_xy)
                            + rng.normal(scale=float(rng.uniform(0.5, 15.0)), size=2),
                            rng.normal(scale=10.0, size=2)])
        xt = tuple(x.tolist())
        track = Track(id=1, x=xt, p=cv_filter.pack(p), time_s=0.0, last_update_s=0.0, object_class=0)
        size, std = tracker._radar_size(track, geom.detection)
        reach = (*geom.reflection_xy, geom.position_covariance[0][0] + geom.position_covariance[1][1])
        if _surely_outside_gate(float(x[0]), float(x[1]), float(p[0, 0] + p[1, 1]), reach, size,
                                std, gate):
            skipped += 1
            z, r = tracker._radar_model(track, geom, xt, host.yaw_rad)
            h = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, *geom.los_unit]])
            assert kalman.innovation(x, p, np.array(z), h, np.array(r)).nis > gate
    assert skipped > 300      # the bound does skip most far pairs


def test_the_scan_wide_pair_bound_never_skips_a_pair_the_per_pair_bound_keeps():
    """``radar_pairs_maybe_in_gate`` (all pairs at once, footprints as large as any the pair
    could use) only skips pairs that the exact per-pair bound skips too."""
    from carma.environment.sensor_fusion import cv_filter
    from carma.environment.sensor_fusion.gating import (
        position_bound, radar_pairs_maybe_in_gate, surely_outside_gate)
    from carma.environment.sensor_fusion.inputs import HostPose, RadarMount
    from carma.environment.sensor_fusion.measurement import radar_geometry
    from carma.environment.sensor_fusion.tracks import Track

    rng = np.random.default_rng(8)
    tracker = MultiObjectTracker()
    cfg, gate = tracker.config, tracker.gate_threshold(3)
    skipped = 0
    for _ in range(200):
        host = HostPose(0.0, 0.0, 0.0, 0.0, 25.0, position_covariance=np.eye(2) * 0.1)
        geoms = [radar_geometry(det(float(rng.uniform(2.0, 150.0)), float(rng.uniform(-0.3, 0.3)), 0.0,
                                    length_m=float(rng.choice([0.0, 4.5, 12.0])), width_m=2.0),
                                host, RadarMount()) for _ in range(int(rng.integers(1, 6)))]
        tracks = []
        for k in range(int(rng.integers(1, 12))):
            a = rng.normal(size=(4, 4))
            p = a @ a.T * float(rng.uniform(0.01, 4.0)) + 0.01 * np.eye(4)
            x = (float(rng.uniform(-200, 200)), float(rng.uniform(-10, 10)), 25.0, 0.0)
            track = Track(id=k + 1, x=x, p=cv_filter.pack(p), time_s=-0.1, last_update_s=-0.1,
                          object_class=int(rng.integers(0, 5)))
            if rng.uniform() < 0.3:
                track.v2x_size_m = (float(rng.uniform(3.0, 20.0)), 2.5)
            tracks.append(track)
        reach = [(*g.reflection_xy, g.position_covariance[0][0] + g.position_covariance[1][1]) for g in geoms]
        known = [(g.detection.length_m, g.detection.width_m) for g in geoms if g.detection.length_m > 0.0]
        maybe, positions = radar_pairs_maybe_in_gate(tracks, 0.0, cfg, reach, known, gate)
        for i, track in enumerate(tracks):
            x0, y0, bound = position_bound(track, 0.0, cfg)
            assert positions[i] == (x0, y0)
            for j, g in enumerate(geoms):
                if j not in maybe[i]:
                    skipped += 1
                    size, std = tracker._radar_size(track, g.detection)
                    assert surely_outside_gate(x0, y0, bound, reach[j], size, std, gate)
    assert skipped > 500


# ---------------------------------------------------------------- stopped radar-only objects

@pytest.mark.parametrize("host_yaw_rad", [0.0, 0.7, -2.0])
def test_a_stopped_radar_only_object_faces_the_way_its_footprint_was_assumed(host_yaw_rad):
    """The tracker places a radar return's centre half a length behind the nearest face,
    assuming the object aligned with the host; it must report that heading and size too.
    (It reported north and no size: a stopped car ahead on an east-bound road came out
    with its length across the road, its bumper-to-bumper gap 1.45 m too long.)"""
    from carma.environment.geometry.geodesy import heading_deg_to_enu_yaw_rad

    tracker = MultiObjectTracker(TrackerConfig(confirm_hits=1, confirm_window=1))
    host = synth.host_pose(0.0, speed_mps=0.0, yaw_rad=host_yaw_rad)
    tracker.update_radar(one_scan(0.0, det(30.0, length_m=4.8, width_m=1.9), det(50.0, azimuth_rad=0.1)), host)
    sized, unsized = sorted(tracker.objects(0.0), key=lambda o: math.hypot(o.x_m - host.x_m, o.y_m - host.y_m))
    for obj in (sized, unsized):
        yaw = heading_deg_to_enu_yaw_rad(obj.heading_deg)
        assert math.cos(yaw - host_yaw_rad) == pytest.approx(1.0, abs=1e-9)
    assert (sized.length_m, sized.width_m) == (4.8, 1.9)
    assert (unsized.length_m, unsized.width_m) == TrackerConfig().default_sizes_m[0]  # not 0 x 0
    # the reported centre is half the reported length beyond the nearest face (30 m from the
    # radar, which sits RadarMount().x_m ahead of the host's reference point)
    along = (sized.x_m - host.x_m) * math.cos(host_yaw_rad) + (sized.y_m - host.y_m) * math.sin(host_yaw_rad)
    assert along - sized.length_m / 2 == pytest.approx(30.0 + RadarMount().x_m, abs=0.05)
