"""The frame tree: composition, interpolation, latest time and every error path."""

import math

import numpy as np
import pytest

from carma.environment.geometry import GeoPoint, LocalFrame
from carma.environment.transform import (
    COULD_NOT_EXTRAPOLATE,
    NO_ERROR,
    NO_TRANSFORM_EXISTS,
    CouldNotExtrapolate,
    InvalidTransform,
    NoTransformExists,
    StampedTransform,
    Transform,
    TransformBuffer,
    quaternion_from_matrix,
    quaternion_to_matrix,
)
from carma.environment.transform.conversions import deferred_from_msg, from_msg, to_msg


def planar(x, y, yaw_deg, z=0.0):
    return Transform.from_planar(x, y, math.radians(yaw_deg), z)


@pytest.fixture
def tree():
    """earth -> map (static), map -> odom (static), odom -> base_link (t = 1, 2), base_link -> radar."""
    b = TransformBuffer(cache_time_s=10.0)
    b.set_static("map", "odom", planar(100.0, 50.0, 0.0))
    b.set_transform(StampedTransform("odom", "base_link", 1.0, planar(0.0, 0.0, 0.0)))
    b.set_transform(StampedTransform("odom", "base_link", 2.0, planar(10.0, 0.0, 90.0)))
    b.set_static("base_link", "radar", Transform((2.0, 0.0, 0.5)))
    b.set_static("base_link", "gnss", Transform((0.0, 0.0, 1.5)))
    return b


def test_chain_composes_upwards(tree):
    t = tree.lookup("map", "radar", 1.0)
    assert t.translation == pytest.approx((102.0, 50.0, 0.5))


def test_lookup_interpolates_translation_and_rotation(tree):
    t = tree.lookup("odom", "base_link", 1.5)
    assert t.translation == pytest.approx((5.0, 0.0, 0.0))
    assert math.degrees(t.yaw_rad()) == pytest.approx(45.0)


def test_sibling_frames_through_common_parent(tree):
    t = tree.lookup("radar", "gnss", 2.0)
    assert t.translation == pytest.approx((-2.0, 0.0, 1.0))


def test_inverse_direction_is_the_inverse(tree):
    forward = tree.lookup("map", "radar", 1.25)
    backward = tree.lookup("radar", "map", 1.25)
    assert (forward * backward).almost_equal(Transform.identity(), 1e-9, 1e-9)


def test_points_map_into_the_target_frame(tree):
    # A point 10 m ahead of the radar at t=2 (vehicle facing north at odom (10, 0)).
    p = tree.transform_points("odom", "radar", [10.0, 0.0, 0.0], 2.0)
    assert p == pytest.approx((10.0, 12.0, 0.5))


def test_same_frame_is_identity(tree):
    assert tree.lookup("radar", "radar", 123.0).almost_equal(Transform.identity())


def test_leading_slash_is_ignored(tree):
    assert tree.lookup("/map", "/radar", 1.0).almost_equal(tree.lookup("map", "radar", 1.0))


def test_latest_common_time_when_time_not_given(tree):
    result = tree.lookup_result("map", "radar")
    assert result.code == NO_ERROR
    assert result.time_s == 2.0
    assert result.transform.translation == pytest.approx((110.0, 52.0, 0.5))


def test_static_only_chain_works_at_any_time(tree):
    assert tree.can_transform("map", "odom", -1e6)
    assert tree.can_transform("radar", "gnss", 1e6)


@pytest.mark.parametrize("target,source", [("map", "lidar"), ("nowhere", "radar"), ("", "map")])
def test_unknown_frame_is_no_transform_exists(tree, target, source):
    with pytest.raises(NoTransformExists, match="does not exist"):
        tree.lookup(target, source, 1.0)
    assert tree.lookup_result(target, source, 1.0).code == NO_TRANSFORM_EXISTS


def test_disconnected_trees_are_no_transform_exists(tree):
    tree.set_static("other_root", "other_child", Transform())
    with pytest.raises(NoTransformExists, match="not connected"):
        tree.lookup("map", "other_child", 1.0)
    assert tree.lookup_result("other_child", "radar", 1.0).code == NO_TRANSFORM_EXISTS


@pytest.mark.parametrize("time_s", [0.5, 2.5, 1e9])
def test_outside_buffer_could_not_extrapolate(tree, time_s):
    with pytest.raises(CouldNotExtrapolate, match="outside the buffered range"):
        tree.lookup("map", "radar", time_s)
    result = tree.lookup_result("map", "radar", time_s)
    assert result.code == COULD_NOT_EXTRAPOLATE
    assert result.transform is None
    assert "odom -> base_link" in result.message


def test_single_sample_is_valid_only_at_its_stamp():
    b = TransformBuffer()
    b.set_transform(StampedTransform("odom", "base_link", 5.0, planar(1.0, 2.0, 0.0)))
    assert b.lookup("odom", "base_link", 5.0).translation == pytest.approx((1.0, 2.0, 0.0))
    assert b.lookup("odom", "base_link").translation == pytest.approx((1.0, 2.0, 0.0))
    assert b.lookup_result("odom", "base_link", 5.1).code == COULD_NOT_EXTRAPOLATE


def test_links_without_common_time_could_not_extrapolate():
    b = TransformBuffer()
    b.set_transform(StampedTransform("map", "odom", 1.0, Transform()))
    b.set_transform(StampedTransform("odom", "base_link", 3.0, Transform()))
    b.set_transform(StampedTransform("odom", "base_link", 4.0, Transform()))
    assert b.lookup_result("map", "base_link").code == COULD_NOT_EXTRAPOLATE


def test_non_finite_time_could_not_extrapolate(tree):
    assert tree.lookup_result("map", "radar", math.nan).code == COULD_NOT_EXTRAPOLATE


def test_history_older_than_cache_is_dropped():
    b = TransformBuffer(cache_time_s=1.0)
    for k in range(30):
        b.set_transform(StampedTransform("odom", "base_link", 0.1 * k, planar(k, 0.0, 0.0)))
    assert b.lookup_result("odom", "base_link", 1.0).code == COULD_NOT_EXTRAPOLATE
    assert b.lookup("odom", "base_link", 2.0).translation[0] == pytest.approx(20.0)


def test_out_of_order_samples_are_sorted():
    b = TransformBuffer()
    b.set_transform(StampedTransform("odom", "base_link", 2.0, planar(2.0, 0.0, 0.0)))
    b.set_transform(StampedTransform("odom", "base_link", 1.0, planar(1.0, 0.0, 0.0)))
    assert b.lookup("odom", "base_link", 1.5).translation[0] == pytest.approx(1.5)


def test_cycle_is_rejected(tree):
    with pytest.raises(InvalidTransform, match="cycle"):
        tree.set_static("radar", "map", Transform())


def test_reparenting_moves_the_frame(tree):
    tree.set_static("map", "radar", Transform((1.0, 1.0, 0.0)))
    assert tree.parent_of("radar") == "map"
    assert tree.lookup("map", "radar", 1.0).translation == pytest.approx((1.0, 1.0, 0.0))


@pytest.mark.parametrize("kwargs,message", [
    (dict(rotation=(0.0, 0.0, 0.0, 0.0)), "unit length"),
    (dict(rotation=(0.0, 0.0, 0.0, 2.0)), "unit length"),
    (dict(translation=(0.0, math.nan, 0.0)), "finite"),
    (dict(translation=(0.0, 0.0)), "3 finite numbers"),
])
def test_malformed_transform_is_rejected(kwargs, message):
    with pytest.raises(InvalidTransform, match=message):
        Transform(**kwargs)


@pytest.mark.parametrize("parent,child", [("map", "map"), ("", "base_link"), ("map", "/")])
def test_bad_frame_names_are_rejected(parent, child):
    with pytest.raises(InvalidTransform):
        StampedTransform(parent, child, 0.0, Transform())


def test_earth_to_map_transform_reproduces_geodesy():
    frame = LocalFrame(GeoPoint(38.9558, -77.1497, 85.0))
    b = TransformBuffer()
    b.set_static("earth", "map", Transform.from_matrix(frame.enu_rotation_to_ecef(), frame.enu_to_ecef(0, 0, 0)))
    enu = (1234.5, -678.9, 3.0)
    ecef = b.transform_points("earth", "map", enu)
    assert np.max(np.abs(ecef - np.array(frame.enu_to_ecef(*enu)))) < 1e-3


@pytest.mark.parametrize("yaw_deg", [0.0, 45.0, 179.0, -179.0, 270.0])
def test_quaternion_matrix_round_trip(yaw_deg):
    q = planar(0, 0, yaw_deg).rotation
    q2 = quaternion_from_matrix(quaternion_to_matrix(q))
    assert abs(float(np.dot(q, q2))) == pytest.approx(1.0)


def test_message_round_trip():
    st = StampedTransform("odom", "base_link", 12.25, planar(3.0, 4.0, 30.0, 0.5))
    back = from_msg(to_msg(st))
    assert (back.parent_frame, back.child_frame, back.stamp_s) == ("odom", "base_link", 12.25)
    assert back.transform.almost_equal(st.transform)


def test_message_with_zero_quaternion_is_rejected():
    msg = to_msg(StampedTransform("odom", "base_link", 1.0, Transform()))
    msg.transform.rotation.w = 0.0
    with pytest.raises(InvalidTransform):
        from_msg(msg)


# ------------------------------------------------------------- deferred conversion

def _eager_and_deferred(samples):
    eager, deferred = TransformBuffer(), TransformBuffer()
    made = []
    for stamped in samples:
        msg = to_msg(stamped)
        eager.set_transform(from_msg(msg))
        parent, child, stamp_s, make = deferred_from_msg(msg)

        def counted(make=make):
            made.append(1)
            return make()
        deferred.set_transform_deferred(parent, child, stamp_s, counted)
    return eager, deferred, made


def test_deferred_transforms_give_the_same_bits_and_are_made_only_when_read():
    rng = np.random.default_rng(4)
    samples = [StampedTransform("odom", "base_link", 0.05 * k,
                                planar(*rng.normal(0.0, 100.0, 2), rng.uniform(-180.0, 180.0), rng.normal()))
               for k in range(40)]
    eager, deferred, made = _eager_and_deferred(samples)
    assert made == []                                     # nothing built while storing
    for t_s in (0.05 * 7, 0.05 * 7 + 0.013, 1.234, 0.05 * 39):
        a, b = eager.lookup("odom", "base_link", t_s), deferred.lookup("odom", "base_link", t_s)
        assert a.translation.tobytes() == b.translation.tobytes()
        assert a.rotation.tobytes() == b.rotation.tobytes()
    assert 0 < len(made) <= 8                             # only the samples the lookups read
    before = len(made)
    deferred.lookup("odom", "base_link", 0.05 * 7)
    assert len(made) == before                            # made once, then kept


def test_deferred_conversion_leaves_doubtful_messages_to_from_msg():
    good = to_msg(StampedTransform("odom", "base_link", 1.0, planar(1.0, 2.0, 30.0)))
    assert deferred_from_msg(good) is not None
    for field, value in (("x", math.nan), ("w", 1.0 + 1e-3), ("w", 1.0 + 1e-3 - 1e-12), ("w", 1)):
        msg = to_msg(StampedTransform("odom", "base_link", 1.0, Transform()))
        target = msg.transform.rotation if field == "w" else msg.transform.translation
        setattr(target, field, value)
        assert deferred_from_msg(msg) is None, (field, value)
    # frames and stamps are checked at once, with StampedTransform's words
    buffer = TransformBuffer()
    with pytest.raises(InvalidTransform, match="cannot be its own parent"):
        buffer.set_transform_deferred("odom", "/odom", 1.0, Transform)
    with pytest.raises(InvalidTransform, match="not finite"):
        buffer.set_transform_deferred("odom", "base_link", math.inf, Transform)
