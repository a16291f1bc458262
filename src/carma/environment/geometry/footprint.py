"""Oriented vehicle footprints and interference checks (separating-axis test)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carma.environment.geometry.errors import GeometryError
from carma.environment.geometry.geodesy import heading_deg_to_enu_yaw_rad

__all__ = ["OrientedBox"]


@dataclass(frozen=True, slots=True)
class OrientedBox:
    """A rectangle in a local plane: centre (x_m, y_m), yaw (rad, CCW from +x), size.

    ``length_m`` is along the yaw direction, ``width_m`` across it.  Touching boxes
    (shared edge or corner) count as intersecting.
    """

    x_m: float
    y_m: float
    yaw_rad: float
    length_m: float
    width_m: float

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "yaw_rad", "length_m", "width_m"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise GeometryError(f"OrientedBox.{name} is not finite: {value}")
        if self.length_m < 0 or self.width_m < 0:
            raise GeometryError(
                f"OrientedBox size must be non-negative, got length {self.length_m} m, width {self.width_m} m"
            )

    @classmethod
    def from_heading(cls, east_m: float, north_m: float, heading_deg: float,
                     length_m: float, width_m: float) -> "OrientedBox":
        """A footprint in an ENU frame from a compass heading (clockwise from north)."""
        return cls(east_m, north_m, heading_deg_to_enu_yaw_rad(heading_deg), length_m, width_m)

    def axes(self) -> np.ndarray:
        """(2, 2) array: unit vectors along the length and along the width."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([[c, s], [-s, c]])

    def corners(self) -> np.ndarray:
        """(4, 2) array of corners: front-left, front-right, rear-right, rear-left."""
        (ax, ay), (bx, by) = self.axes()
        hl, hw = self.length_m / 2.0, self.width_m / 2.0
        signs = ((1, 1), (1, -1), (-1, -1), (-1, 1))
        return np.array([
            (self.x_m + sl * hl * ax + sw * hw * bx, self.y_m + sl * hl * ay + sw * hw * by)
            for sl, sw in signs
        ])

    def inflated(self, margin_m: float) -> "OrientedBox":
        """This box grown by ``margin_m`` on every side (a safety margin)."""
        return OrientedBox(self.x_m, self.y_m, self.yaw_rad,
                           self.length_m + 2 * margin_m, self.width_m + 2 * margin_m)

    def contains_point(self, x_m: float, y_m: float) -> bool:
        (ax, ay), (bx, by) = self.axes()
        dx, dy = x_m - self.x_m, y_m - self.y_m
        return (abs(dx * ax + dy * ay) <= self.length_m / 2.0
                and abs(dx * bx + dy * by) <= self.width_m / 2.0)

    def intersects(self, other: "OrientedBox") -> bool:
        """True if the two footprints overlap or touch (separating-axis theorem)."""
        dx, dy = other.x_m - self.x_m, other.y_m - self.y_m
        mine, theirs = self.axes(), other.axes()
        half_mine = (self.length_m / 2.0, self.width_m / 2.0)
        half_theirs = (other.length_m / 2.0, other.width_m / 2.0)
        for axis in (*mine, *theirs):
            ux, uy = axis
            r_mine = sum(h * abs(ux * a[0] + uy * a[1]) for h, a in zip(half_mine, mine))
            r_theirs = sum(h * abs(ux * a[0] + uy * a[1]) for h, a in zip(half_theirs, theirs))
            # A tiny tolerance makes exactly touching boxes count despite rounding.
            if abs(dx * ux + dy * uy) > r_mine + r_theirs + 1e-9:
                return False
        return True
