"""Oriented footprints: separating-axis interference checks."""

import math

import pytest

from carma.environment.geometry import GeometryError, OrientedBox


def box(x, y, yaw_deg=0.0, length=4.0, width=2.0):
    return OrientedBox(x, y, math.radians(yaw_deg), length, width)


@pytest.mark.parametrize("a,b,expected", [
    (box(0, 0), box(0, 0), True),                        # same place
    (box(0, 0), box(3.9, 0), True),                      # overlapping nose to tail
    (box(0, 0), box(4.0, 0), True),                      # touching counts
    (box(0, 0), box(4.01, 0), False),                    # 1 cm apart
    (box(0, 0), box(0, 2.5), False),                     # side by side, adjacent lane
    (box(0, 0), box(0, 1.9), True),                      # side by side, overlapping
    (box(0, 0), box(3.6, 2.6, 45.0), False),             # rotated box near the corner but clear
    (box(0, 0), box(2.8, 1.6, 45.0), True),              # rotated corner inside
    (box(0, 0, 90.0), box(0, 3.0), True),                # crossing: vertical box reaches y=2
    (box(0, 0, 90.0), box(0, 4.1), False),
    (box(0, 0, 30.0, 10, 1), box(0, 0, -60.0, 10, 1), True),   # a cross
])
def test_intersects(a, b, expected):
    assert a.intersects(b) is expected
    assert b.intersects(a) is expected


def test_aabb_test_alone_would_be_wrong():
    # Two thin diagonal boxes whose axis-aligned bounds overlap but which do not touch.
    a = box(0, 0, 45.0, 10.0, 0.5)
    b = box(3.0, -3.0, 45.0, 10.0, 0.5)
    assert not a.intersects(b)


def test_from_heading_uses_compass_convention():
    b = OrientedBox.from_heading(0.0, 0.0, 0.0, 4.0, 2.0)   # heading north: long in y
    assert b.contains_point(0.0, 1.9)
    assert not b.contains_point(1.9, 0.0)


def test_corners_of_rotated_box():
    corners = box(0, 0, 90.0).corners()
    assert corners[0] == pytest.approx((-1.0, 2.0))   # front-left of a north-facing box


def test_inflated_margin():
    assert box(0, 0).inflated(0.1).intersects(box(4.05, 0))
    assert not box(0, 0).intersects(box(4.05, 0))


@pytest.mark.parametrize("kwargs,message", [
    (dict(x_m=math.nan), "x_m"),
    (dict(length_m=-1.0), "non-negative"),
    (dict(yaw_rad=math.inf), "yaw_rad"),
])
def test_bad_boxes_are_rejected(kwargs, message):
    args = dict(x_m=0.0, y_m=0.0, yaw_rad=0.0, length_m=4.0, width_m=2.0)
    args.update(kwargs)
    with pytest.raises(GeometryError, match=message):
        OrientedBox(**args)
